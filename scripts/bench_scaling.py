"""Benchmark throughput against the number of workers: episodes per minute of wall time, local processes
and a Ray cluster, with a check that every run gives the same table as one worker.

    python scripts/bench_scaling.py [--suite quick] [--workers 1,2] [--address HOST:PORT] [--out runs/scaling]

With ``--address`` the Ray executor runs on that cluster (started the way a multi-node one is:
``ray start --head --port 6390 --num-cpus N`` on the head, ``ray start --address HEAD:6390`` on the others);
its row uses every CPU of the cluster. Prints a table and writes ``scaling.json`` and ``scaling.png``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

from bdob_gym import benchmark
from bdob_gym.benchmark import report, runner
from bdob_gym.detectors.registry import BUILTIN


def _table(out: Path) -> list[dict]:
    rows = runner.read_lines(out / runner.EPISODES_FILE)
    return [
        report._clean({k: v for k, v in r.items() if k != "us_per_step"}) for r in report.leaderboard(rows)
    ]


def _run(suite, out: Path, executor) -> float:
    shutil.rmtree(out, ignore_errors=True)
    started = time.perf_counter()
    benchmark.run(suite, list(BUILTIN), out, executor=executor, progress=False)
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--suite", default="quick")
    parser.add_argument("--workers", default="1,2", help="comma-separated local worker counts")
    parser.add_argument("--address", default=None, help="a running Ray cluster (ray start --head ...)")
    parser.add_argument("--out", default="runs/scaling")
    args = parser.parse_args()
    try:
        counts = [int(w) for w in args.workers.split(",")]
    except ValueError:
        parser.error(f"--workers must be comma-separated integers, got {args.workers!r}")
    if not counts or min(counts) < 1:
        parser.error("--workers must list positive integers")
    suite = benchmark.make(args.suite)
    out = Path(args.out)
    episodes = len(suite.tests)
    results, reference = [], None
    for w in counts:
        wall = _run(suite, out / f"local{w}", runner.LocalExecutor(w))
        table = _table(out / f"local{w}")
        reference = reference or table
        results.append({"executor": "local", "workers": w, "wall_s": wall, "same_table": table == reference})
    if args.address:
        import ray

        executor = runner.RayExecutor(address=args.address)
        cpus = int(ray.cluster_resources().get("CPU", 0))
        wall = _run(suite, out / "ray", executor)
        ray.shutdown()
        table = _table(out / "ray")
        results.append(
            {
                "executor": f"ray {args.address}",
                "workers": cpus,
                "wall_s": wall,
                "same_table": table == reference,
            }
        )
    for r in results:
        r["episodes"] = episodes
        r["episodes_per_min"] = episodes / r["wall_s"] * 60.0
        print(
            f"{r['executor']:>24s}  workers {r['workers']:2d}  {r['wall_s']:7.1f} s  "
            f"{r['episodes_per_min']:6.1f} episodes/min  same table as 1 worker: {r['same_table']}"
        )
    (out / "scaling.json").write_text(json.dumps({"suite": suite.name, "results": results}, indent=1))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 3.2))
    for kind, marker in (("local", "o"), ("ray", "s")):
        pts = [(r["workers"], r["episodes_per_min"]) for r in results if r["executor"].startswith(kind)]
        if pts:
            ax.plot(*zip(*pts, strict=True), marker=marker, label=kind)
    ax.set(xlabel="workers", ylabel="episodes per minute", title=f"bdob-gym bench --suite {suite.name}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "scaling.png", dpi=110)
    print(f"wrote {out / 'scaling.json'} and {out / 'scaling.png'}")


if __name__ == "__main__":
    main()
