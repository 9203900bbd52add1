"""Learned detectors beside ROB and BdDOB on robot types they never saw: the generalisation table of
docs/learned.md.

    python scripts/learned_results.py [--workers 2] [--out runs/learned] [--retrain] [--physical 1] [--val]

1. Datasets (`bdob_gym.learn.dataset`, resumable): standard-v1's ``train`` and ``val`` splits, on the robot
   types the learners may see (planar2, keti7, panda, iiwa), fresh physical robots (plant seeds and episode
   seeds disjoint from every scenario of the suite), 30 s collision-free episodes.
2. Weights: with ``--retrain``, learned_cnn and learned_ae are fitted on them into the package's weights
   folder (these are the shipped weights: the same command gives the same files, byte for byte, on the same
   torch build); without it the shipped weights are scored as they are. Their sha256 goes into the table.
3. The benchmark (`bdob_gym.benchmark.runner`, protocol version 1, resumable) on standard-v1's test
   scenarios of the held-out robots (ur5e, kinova3, jaco): the first ``--physical`` of the 3 test physical
   robots per model error x sensors, each calibrated on 60 s of its own collision-free motion, its contact
   episodes and its 135 s collision-free episode; ROB, BdDOB and both learned detectors on the same
   recordings. ``--val`` adds the validation physical robot of each, on which the threshold scale for 10
   false alarms per hour is chosen (as the leaderboard does).
4. The table, written into docs/learned.md between its markers.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from bdob_gym import benchmark
from bdob_gym.benchmark import runner, stats
from bdob_gym.benchmark.suites import Suite, stable_seed
from bdob_gym.learn import HELDOUT_ROBOTS, models

DETECTORS = ["rob", "bdob", "learned_cnn", "learned_ae"]
BUDGET = 10.0  # false alarms per hour of collision-free motion
ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "learned.md"
BEGIN, END = "<!-- learned_results: begin -->", "<!-- learned_results: end -->"


def heldout_suite(physical: int, val: bool) -> Suite:
    """standard-v1's scenarios of the held-out robots on its first ``physical`` test physical robots (and
    its validation one)."""
    full = benchmark.make("standard-v1")
    seeds = list(range(1, physical + 1)) + ([101] if val else [])
    keep = {stable_seed(r, e, se, k) for r in HELDOUT_ROBOTS for e in benchmark.suites.V1_ERRORS
            for se in benchmark.suites.V1_SENSORS for k in seeds}  # fmt: skip
    tests = tuple(s for s in full.tests if s.robot in HELDOUT_ROBOTS and s.plant_seed in keep)
    return Suite(
        "standard-v1-heldout",
        full.version,
        f"standard-v1 on {', '.join(HELDOUT_ROBOTS)} (robot types no learner saw), {physical} test physical "
        f"robot(s) per model error x sensors{' and the validation one' if val else ''}",
        tests,
        calibration_episodes=full.calibration_episodes,
        calibration_s=full.calibration_s,
        closed_loop=full.closed_loop,
    )


VAL_ROBOTS = ("keti7", "iiwa")
"""The validation dataset (model selection only) holds two of the training robot types, to save time."""


def dataset_commands(out: Path, workers: int) -> list[list[str]]:
    """The ``dataset`` commands of the two training datasets."""
    common = ["--suite", "standard-v1", "--workers", str(workers)]
    return [
        ["dataset", *common, "--split", "train", "--out", str(out / "data" / "train")],
        [
            "dataset",
            *common,
            "--split",
            "val",
            "--robots",
            ",".join(VAL_ROBOTS),
            "--out",
            str(out / "data" / "val"),
        ],
    ]


def fit_commands(out: Path) -> list[list[str]]:
    """The ``fit`` commands that write the shipped weights."""
    data = ["--data", str(out / "data" / "train"), "--val", str(out / "data" / "val")]
    return [
        ["fit", kind, *data, "--out", str(models.shipped_path(kind).relative_to(ROOT))]
        for kind in models.KINDS
    ]


def prepare(out: Path, workers: int) -> dict:
    """The datasets, then the shipped weights fitted on them (both fits at once, one thread each);
    returns the timings."""
    timing = {}
    for args in dataset_commands(out, workers):
        started = time.perf_counter()
        subprocess.run([sys.executable, "-m", "bdob_gym.learn.cli", *args, "--quiet"], check=True, cwd=ROOT)
        timing[f"dataset_{args[args.index('--split') + 1]}_s"] = time.perf_counter() - started
    started = time.perf_counter()
    command = [sys.executable, "-m", "bdob_gym.learn.cli"]
    running = [
        (args[1], subprocess.Popen([*command, *args, "--quiet"], cwd=ROOT, stdout=subprocess.PIPE, text=True))
        for args in fit_commands(out)
    ]
    for kind, process in running:
        printed = process.communicate()[0]
        if process.returncode != 0:
            raise RuntimeError(f"fit {kind} failed")
        print(printed.strip())
        timing[f"fit_{kind}"] = printed.strip()
        timing[f"fit_{kind}_done_after_s"] = time.perf_counter() - started
    return timing


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


# -- the table -----------------------------------------------------------------------------------------------
def _episodes(rows: list[dict], split: str) -> tuple[list[str], dict[str, dict[str, dict]]]:
    """Scenario keys of ``split`` (sorted) and rows by detector and key."""
    by: dict[str, dict[str, dict]] = {}
    for row in rows:
        if row["split"] == split and row["status"] == "ok":
            by.setdefault(row["detector"], {})[row["key"]] = row
    keys = sorted(set.intersection(*(set(v) for v in by.values()))) if by else []
    return keys, by


def _arrays(rows: list[dict], scale_index: int):
    """Per episode: observable collisions, detected ones, false alarms, free hours; per detection: delay and
    its episode."""
    obs, det, fa, free, delays, owner = [], [], [], [], [], []
    for e, row in enumerate(rows):
        sweep = row["sweep"]
        detected = sweep["detected"][scale_index]
        delay = sweep["delay_ms"][scale_index]
        flags = [c["observable"] for c in row["collisions"]]
        obs.append(sum(flags))
        det.append(sum(d for d, o in zip(detected, flags, strict=True) if o))
        for d, o, ms in zip(detected, flags, delay, strict=True):
            if d and o:
                delays.append(ms)
                owner.append(e)
        fa.append(sweep["false_alarms"][scale_index])
        free.append(row["free_time_s"] / 3600.0)
    return (np.array(obs, float), np.array(det, float), np.array(fa, float), np.array(free, float),
            np.array(delays, float), np.array(owner, int))  # fmt: skip


def _scale_on_val(val_rows: list[dict], scales: list[float]) -> tuple[float, bool]:
    """The smallest threshold scale within `BUDGET` false alarms per hour on the validation episodes."""
    false_alarms = [_arrays(val_rows, i)[2].sum() for i in range(len(scales))]
    return stats.scale_for_budget(scales, false_alarms, _arrays(val_rows, 0)[3].sum(), BUDGET)


def _value_ci(point: float, draws: np.ndarray, fmt: str) -> str:
    low, high = stats.interval(draws)
    if not np.isfinite(point):
        return "-"
    if low is None:
        return format(point, fmt)
    return f"{format(point, fmt)} [{format(low, fmt)}, {format(high, fmt)}]"


def table(rows: list[dict]) -> tuple[list[str], dict]:
    keys, by = _episodes(rows, "test")
    if not keys:
        raise ValueError("no scored test episodes")
    first = by[DETECTORS[0]][keys[0]]
    scales = first["sweep"]["scales"]
    robots = [by[DETECTORS[0]][k]["scenario"]["robot"] for k in keys]
    plants = [by[DETECTORS[0]][k]["scenario"]["plant_seed"] for k in keys]
    weights = stats.resample_weights(robots, plants, seed=0)
    val_keys, val_by = _episodes(rows, "val")
    lines = [
        "| detector | detected (observable collisions) | false alarms / h | median delay, ms | "
        + " | ".join(f"detected, {r}" for r in HELDOUT_ROBOTS)
        + (f" | detected at <= {BUDGET:g} FA/h (scale from val) |" if val_keys else " |"),
        "|---|---|---|---|" + "---|" * len(HELDOUT_ROBOTS) + ("---|" if val_keys else ""),
    ]
    summary: dict = {"episodes": len(keys), "physical_robots": len(set(plants)), "detectors": {}}
    one = scales.index(1.0)
    for name in DETECTORS:
        ep = [by[name][k] for k in keys]
        obs, det, fa, free, delays, owner = _arrays(ep, one)
        rate = det.sum() / obs.sum()
        per_h = fa.sum() / free.sum()
        delay = float(np.median(delays)) if len(delays) else float("nan")
        cells = [
            name,
            _value_ci(100 * rate, 100 * stats.ratio(weights, det, obs), ".1f") + f" % of {int(obs.sum())}",
            _value_ci(per_h, stats.ratio(weights, fa, free), ".2f"),
            _value_ci(delay, stats.weighted_median(weights, delays, owner), ".0f"),
        ]
        per_robot = {}
        for robot in HELDOUT_ROBOTS:
            mine = np.array([r == robot for r in robots])
            per_robot[robot] = det[mine].sum() / obs[mine].sum() if obs[mine].sum() else float("nan")
            cells.append(f"{100 * per_robot[robot]:.1f} %" if np.isfinite(per_robot[robot]) else "-")
        entry = {
            "detected": rate,
            "observable": int(obs.sum()),
            "false_alarms_per_hour": per_h,
            "delay_ms_median": delay,
            "by_robot": per_robot,
            "free_hours": float(free.sum()),
        }
        if val_keys:
            scale, met = _scale_on_val([val_by[name][k] for k in val_keys], scales)
            i = scales.index(scale)
            obs_i, det_i, fa_i, free_i, *_ = _arrays(ep, i)
            at = det_i.sum() / obs_i.sum()
            note = "" if met else ", budget not met"
            cells.append(
                _value_ci(100 * at, 100 * stats.ratio(weights, det_i, obs_i), ".1f")
                + f" % (x{scale:.2f}{note}; {fa_i.sum() / free_i.sum():.1f} FA/h on test)"
            )
            entry.update(scale_for_budget=scale, detected_at_budget=at)
        summary["detectors"][name] = entry
        lines.append("| " + " | ".join(cells) + " |")
    return lines, summary


def by_sensors(rows: list[dict]) -> tuple[list[str], dict]:
    """Per sensor preset: each detector at its calibrated thresholds and, with validation episodes, at the
    scale whose false-alarm rate on the preset's validation robots is within `BUDGET` (as the
    leaderboard's operating points within each sensor preset)."""
    keys, by = _episodes(rows, "test")
    val_keys, val_by = _episodes(rows, "val")
    scales = by[DETECTORS[0]][keys[0]]["sweep"]["scales"]
    one = scales.index(1.0)
    lines = [
        "| sensors | detector | calibrated: detected | calibrated: FA/h"
        + (f" | <= {BUDGET:g} FA/h on val: detected | test FA/h | scale |" if val_keys else " |"),
        "|---|---|---|---|" + ("---|---|---|" if val_keys else ""),
    ]
    out: dict = {}
    presets = sorted({by[DETECTORS[0]][k]["scenario"]["sensors"] for k in keys})
    for sensors in presets:
        mine = [k for k in keys if by[DETECTORS[0]][k]["scenario"]["sensors"] == sensors]
        theirs = [k for k in val_keys if val_by[DETECTORS[0]][k]["scenario"]["sensors"] == sensors]
        robots = [by[DETECTORS[0]][k]["scenario"]["robot"] for k in mine]
        plants = [by[DETECTORS[0]][k]["scenario"]["plant_seed"] for k in mine]
        weights = stats.resample_weights(robots, plants, seed=0)
        for name in DETECTORS:
            ep = [by[name][k] for k in mine]
            obs, det, fa, free, *_ = _arrays(ep, one)
            cells = [
                sensors,
                name,
                _value_ci(100 * det.sum() / obs.sum(), 100 * stats.ratio(weights, det, obs), ".1f") + " %",
                f"{fa.sum() / free.sum():.1f}",
            ]
            entry = {"detected": det.sum() / obs.sum(), "false_alarms_per_hour": fa.sum() / free.sum()}
            if theirs:
                scale, met = _scale_on_val([val_by[name][k] for k in theirs], scales)
                obs, det, fa, free, *_ = _arrays(ep, scales.index(scale))
                cells += [
                    _value_ci(100 * det.sum() / obs.sum(), 100 * stats.ratio(weights, det, obs), ".1f")
                    + " %",
                    f"{fa.sum() / free.sum():.1f}",
                    f"x{scale:.2f}" + ("" if met else " (not met)"),
                ]
                entry.update(scale=scale, met=met, detected_at_budget=det.sum() / obs.sum())
            out.setdefault(sensors, {})[name] = entry
            lines.append("| " + " | ".join(cells) + " |")
    return lines, out


def write_doc(lines: list[str], sensor_lines: list[str], summary: dict, context: dict) -> None:
    text = DOC.read_text() if DOC.exists() else f"{BEGIN}\n{END}\n"
    if BEGIN not in text or END not in text:
        raise ValueError(f"{DOC} lacks the markers {BEGIN} ... {END}")
    runs = "; ".join(
        f"`python scripts/learned_results.py {r['args']}` {r['wall_s'] / 60:.1f} min"
        + (f" (datasets {r['datasets_s'] / 60:.1f}, fits {r['fits_s'] / 60:.1f}, benchmark "
           f"{r['benchmark_s'] / 60:.1f})" if "fits_s" in r else f" (benchmark {r['benchmark_s'] / 60:.1f})")
        for r in context["runs"]
    )  # fmt: skip
    block = [
        BEGIN,
        f"Held-out robots {', '.join(HELDOUT_ROBOTS)}: {summary['episodes']} test episodes of "
        f"{summary['physical_robots']} physical robots ({context['free_hours']:.2f} h collision-free). "
        "*Calibrated*: each detector at its calibrated thresholds (1.25 x the collision-free peak of 60 s of "
        "the physical robot's own motion)."
        + (
            f" *<= {BUDGET:g} FA/h*: at the smallest threshold scale (0.5x to 8x) whose false-alarm rate on "
            "the validation physical robots of the same robots is within the budget, as the leaderboard "
            "chooses its operating points."
            if context["val"]
            else ""
        )
        + " Intervals: 95 %, two-stage bootstrap over physical robots within each robot type.",
        "",
        *lines,
        "",
        "By sensor preset (as the leaderboard's operating points within each preset):",
        "",
        *sensor_lines,
        "",
        f"Weights: learned_cnn {context['sha']['learned_cnn']}, learned_ae {context['sha']['learned_ae']} "
        f"(sha256, first 16 hex digits). Runs on this 2-core machine: {runs}.",
        END,
    ]
    start, stop = text.index(BEGIN), text.index(END) + len(END)
    DOC.write_text(text[:start] + "\n".join(block) + text[stop:])


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="runs/learned")
    parser.add_argument("--retrain", action="store_true", help="fit the shipped weights again first")
    parser.add_argument("--physical", type=int, default=1, help="test physical robots per combination (1-3)")
    parser.add_argument("--val", action="store_true", help="also the validation physical robots")
    args = parser.parse_args()
    started = time.perf_counter()
    out = ROOT / args.out
    timing = prepare(out, args.workers) if args.retrain else {}
    suite = heldout_suite(args.physical, args.val)
    bench = out / "bench"
    executor = runner.LocalExecutor(args.workers)
    t0 = time.perf_counter()
    rows = benchmark.run(
        suite, DETECTORS, bench, executor=executor, resume=(bench / "episodes.jsonl").exists()
    )
    timing["benchmark_s"] = time.perf_counter() - t0
    lines, summary = table(rows)
    sensor_lines, sensor_summary = by_sensors(rows)
    # every run that added work to this folder, with its parts' wall times (a rerun with nothing to do
    # is not one)
    history = out / "timing.json"
    runs = json.loads(history.read_text()) if history.exists() else []
    this = {"args": " ".join(sys.argv[1:]), "wall_s": time.perf_counter() - started, **timing}
    if args.retrain:
        this["datasets_s"] = timing["dataset_train_s"] + timing["dataset_val_s"]
        this["fits_s"] = max(timing["fit_learned_cnn_done_after_s"], timing["fit_learned_ae_done_after_s"])
    if args.retrain or timing["benchmark_s"] > 30:
        runs.append(this)
        history.write_text(json.dumps(runs, indent=1))
    context = {
        "sha": {kind: _sha(models.shipped_path(kind)) for kind in models.KINDS},
        "runs": runs,
        "val": args.val,
        "free_hours": summary["detectors"]["rob"]["free_hours"],
    }
    write_doc(lines, sensor_lines, summary, context)
    results = {"summary": summary, "by_sensors": sensor_summary, **context}
    (out / "results.json").write_text(json.dumps(results, indent=1))
    print("\n".join([*lines, "", *sensor_lines]))
    print(json.dumps(this, indent=1), f"cpu count {os.cpu_count()}")
    if re.search(r"\bnan\b", "\n".join(lines)):
        print("note: a detector has no observable collision or no collision-free time in this selection")


if __name__ == "__main__":
    main()
