"""Regenerate LEADERBOARD.md: every built-in detector (plus any ``--extra module:Class``) on standard-v1.1.

    python scripts/leaderboard.py [--suite standard-v1.1] [--workers 2] [--out DIR] [--extra pkg.mod:Det]

Resumable (rerun the same command after an interruption; ``timing.json`` keeps the wall time of every
part). Writes the run folder and, for the headline suite only, copies its table to LEADERBOARD.md at the
repository root (another suite's table goes into its run folder), with the
command, the timings and the suite's description.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from bdob_gym import benchmark
from bdob_gym.benchmark import report, runner
from bdob_gym.detectors.registry import BUILTIN

ROOT = Path(__file__).resolve().parent.parent


HEADLINE = "standard-v1.1"
"""The suite whose table is the repository's LEADERBOARD.md; any other suite's goes into its run folder."""


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--suite", default=HEADLINE, help="a suite; only the headline suite writes LEADERBOARD.md"
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default=None, help="run folder (default runs/<suite>)")
    parser.add_argument("--extra", action="append", default=[], help="plugin detector, module:Class")
    args = parser.parse_args()
    suite = benchmark.make(args.suite)
    names = list(BUILTIN) + args.extra
    out = Path(args.out or f"runs/{args.suite}")
    episodes_file = out / runner.EPISODES_FILE
    before = len(runner.read_lines(episodes_file)) if episodes_file.exists() else 0
    started = time.perf_counter()
    rows = benchmark.run(suite, names, out, executor=runner.LocalExecutor(args.workers), resume=True)
    elapsed = time.perf_counter() - started
    scored = len(rows) > before  # a rerun on a finished folder only rewrites the tables: not a part
    table = report.write(out)
    ok = [r for r in rows if r["status"] == "ok"]
    record = sum({r["key"]: r["record_s"] for r in ok}.values())  # each episode recorded once
    closed = sum(r.get("closed_loop_s", 0.0) for r in ok)
    at_point = (out / runner.CLOSED_FILE).exists()  # closed loops run after validation, not timed per row
    replay = sum(r["us_per_step"] * r["samples"] for r in ok) / 1e6
    timing_path = out / "timing.json"
    previous = json.loads(timing_path.read_text()) if timing_path.exists() else {}
    parts = [*previous.get("parts", []), *([{"wall_s": elapsed, "workers": args.workers}] if scored else [])]
    wall = sum(p["wall_s"] for p in parts)
    timing = {
        "wall_s": wall,
        "parts": parts,
        "record_s": record,
        "closed_loop_s": closed,
        "replay_s": replay,
        "workers": args.workers,
        "episodes": len(suite.tests),
    }
    timing_path.write_text(json.dumps(timing, indent=1))
    text = report.markdown(table, f"bdob-gym leaderboard: {suite.name} (version {suite.version})")
    text += (
        f"\n{suite.description}.\n\n"
        f"Command: `python scripts/leaderboard.py --suite {suite.name} --workers {args.workers}`. "
        f"This run: {wall / 60:.1f} min wall with {args.workers} workers on a 2-core machine"
        f"{f' in {len(parts)} parts (resumed)' if len(parts) > 1 else ''} (CPU time of the test episodes: "
        f"recording {record / 60:.1f} min, "
        + ("" if at_point else f"closed loop {closed / 60:.1f} min, ")
        + f"replay scoring {replay / 60:.1f} min; calibration"
        + (" and the closed loops at the operating point" if at_point else "")
        + " not counted).\n"
    )
    if suite.name != HEADLINE:  # another suite's table must not replace the committed headline
        (out / "LEADERBOARD.md").write_text(text)
        print(text)
        print(
            f"(suite {suite.name} is not the headline suite {HEADLINE}: written to {out / 'LEADERBOARD.md'})"
        )
        return
    # the real-robot section (scripts/leaderboard_real.py) is kept as it is
    from leaderboard_real import kept_section

    kept = kept_section((ROOT / "LEADERBOARD.md").read_text())
    if kept:
        text += "\n## Real robot: Franka Panda touch logs (real-v0)\n\n" + kept + "\n"
    (ROOT / "LEADERBOARD.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
