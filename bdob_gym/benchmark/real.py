"""Suites of real robots' logs: every detector, and the robot's own estimate, scored on logs a real arm
wrote, with the commands' own calibration and matching (`bdob_gym.logs`).

``real-v0``: the franka-touch development logs (a real Franka Panda at 200 Hz holding a pose while a
person touches it, 8 files, 120 glove-labelled touches; MIT, shipped in ``bdob_gym/data/franka_touch``).

Protocol (leave one file out, so that no file is scored with thresholds calibrated on it):

1. Each file is scored with thresholds calibrated on the label-free stretches of the seven others (rows
   more than ``GUARD_S`` from any labelled row, the paper's 25 % margin above the peak); the eight folds
   are pooled. (Each file has only 0.6-3 s free of touches: a calibration on fewer files has too little
   data, and its thresholds sit at the noise floor of a few seconds.)
2. ``bdob (U chosen)``: BdDOB's corner at standstill U chosen inside each fold's seven calibration files
   only (nested two-fold: calibrate on every other file, validate on the rest, both ways; the largest
   detection rate with the fewest false alarms, ties to the smallest U), then calibrated on all seven.
   Nothing of the scored file enters the choice.
3. Detection rates carry Clopper-Pearson intervals, false alarms per hour Garwood intervals on the
   collision-free time (which is short: the touches come every 0.85 s, so only the seconds before the
   first and after the last touch of each file are free).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

from bdob_gym.benchmark import stats
from bdob_gym.data import FRANKA_TOUCH as DATA
from bdob_gym.logs.scoring import pool

GUARD_S = 1.0
U_GRID = (2.0, 5.0, 10.0, 20.0, 40.0)
"""BdDOB corners at standstill (rad/s) the nested choice looks at."""


@dataclass(frozen=True)
class RealSuite:
    """A suite of real logs: files in two halves, their format and the arms whose nominal models score
    them."""

    name: str
    version: str
    description: str
    files: tuple[str, ...]
    format: str
    robots: tuple[str, ...]

    def paths(self) -> list[Path]:
        return [DATA / f"{n}.csv.gz" for n in self.files]


FILES = ("a4", "a6", "b8", "c12", "c3", "c6", "d5", "f3")
REAL_V0 = RealSuite(
    "real-v0",
    "0",
    "franka-touch development logs: a real Franka Panda at 200 Hz, standing, 120 glove-labelled touches in "
    "8 files; leave one file out (calibrate on the label-free stretches of seven, score the eighth)",
    FILES,
    "franka",
    ("franka_panda", "panda"),
)
REAL_SUITES = {REAL_V0.name: REAL_V0}
CHOSEN = "bdob (U chosen)"


def _load(suite: RealSuite, robot):
    from bdob_gym import logs

    cmap = logs.column_map(suite.format)
    return [logs.load(p, robot, cmap=cmap) for p in suite.paths()]


def _calibrated(spec, robot, logs_, params=None):
    from bdob_gym.detectors import StopRule
    from bdob_gym.logs import scoring

    cals, summary = scoring.calibrate_logs([spec], robot, logs_, params={spec: params or {}}, guard_s=GUARD_S)
    return StopRule(thresholds=cals[0].thresholds), summary


def _score(spec, robot, rule, logs_, params=None) -> list[dict]:
    from bdob_gym.logs import scoring
    from bdob_gym.logs.vendor import VendorEstimate

    rows = []
    for log in logs_:
        if spec.startswith("vendor_estimate"):
            det = (
                VendorEstimate.franka_defaults(robot.dof) if "@" in spec else VendorEstimate(robot.dof, rule)
            )
        else:
            det = scoring.make_for_log(spec, robot, log.period_s, params)
            det.stop = rule
        rows.append(scoring.score(det, log, name=spec))
    return rows


def _choose_u(robot, calibration) -> float:
    """U by nested validation inside one fold's calibration files (module docstring, step 2)."""
    pairs = ((calibration[::2], calibration[1::2]), (calibration[1::2], calibration[::2]))
    best = None
    for U in U_GRID:
        hits = n = fa = 0
        for cal, val in pairs:
            rule, _ = _calibrated("bdob", robot, cal, {"U": U})
            for row in _score("bdob", robot, rule, val, {"U": U}):
                hits, n, fa = hits + row["detected"], n + row["collisions"], fa + row["false_alarms"]
        key = (hits / n if n else 0.0, -fa, -U)
        if best is None or key > best[0]:
            best = (key, U)
    return best[1]


def run(suite: RealSuite, detectors: list[str], out: str | Path, *, progress: bool = True) -> list[dict]:
    """Score ``detectors`` (and the vendor rows, and ``bdob (U chosen)``) on ``suite``; writes
    ``real.json`` and ``real.md`` into ``out`` and returns the pooled rows (one per robot and detector)."""
    from bdob_gym import robots

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    rows, calibration = [], []
    for robot_name in suite.robots:
        robot = robots.resolve(robot_name)
        logs_ = _load(suite, robot)
        specs = [*detectors, "vendor_estimate", "vendor_estimate@franka_defaults", CHOSEN]
        for spec in specs:
            per_log, chosen = [], []
            for fold in range(len(logs_)):
                cal, test = logs_[:fold] + logs_[fold + 1 :], [logs_[fold]]
                params = None
                if spec == CHOSEN:
                    params = {"U": _choose_u(robot, cal)}
                    chosen.append(params["U"])
                base = "bdob" if spec == CHOSEN else spec
                rule, summary = (None, None) if "@" in spec else _calibrated(base, robot, cal, params)
                if summary is not None and spec == detectors[0]:
                    calibration.append({"robot": robot_name, "fold": fold, **summary})
                per_log += _score(base, robot, rule, test, params)
            extra = {"robot": robot_name}
            if chosen:
                extra["U_chosen"] = chosen
            rows.append(pool(per_log, spec) | extra)
            if progress:
                r = rows[-1]
                print(f"{robot_name:>12} {spec:<32} {r['detected']}/{r['collisions']} FA {r['false_alarms']}")
    wall = time.perf_counter() - start
    doc = {
        "suite": suite.name,
        "version": suite.version,
        "description": suite.description,
        "protocol": __doc__,
        "wall_s": wall,
        "calibration": calibration,
        "rows": rows,
    }
    (out / "real.json").write_text(json.dumps(doc, indent=1))
    (out / "real.md").write_text(markdown(doc))
    return rows


def _ci(value, ci, fmt) -> str:
    if value is None:
        return "n/a"
    return f"{format(value, fmt)} [{format(ci[0], fmt)}, {format(ci[1], fmt)}]"


def markdown(doc: dict) -> str:
    """The "Real robot" section: one table per nominal model."""
    rows = doc["rows"]
    free = rows[0]["free_time_s"]
    cal = doc["calibration"]
    lines = [
        f"Suite `{doc['suite']}` (version {doc['version']}): {doc['description']}. `bdob-gym bench --suite "
        f"{doc['suite']} --out runs/real` ({doc['wall_s']:.0f} s here).",
        "",
        f"Collision-free time scored: {free:.1f} s in all ({free / 3600:.4f} h): 0 false alarms there "
        f"bound the rate only below {stats.rate_upper_bound(0, free / 3600):.0f} per hour (95 %), so the "
        "false-alarm column says that none or a few occurred, not that a budget is met. Calibration data "
        "per fold: "
        + ", ".join(f"{c['free_time_s']:.1f} s" for c in cal if c["robot"] == rows[0]["robot"])
        + ".",
        "",
    ]
    for robot in dict.fromkeys(r["robot"] for r in rows):
        lines += [
            f"Nominal model `{robot}`:",
            "",
            "| detector | detected / touches | det. rate [95 % CI] | false alarms | FA/h [95 % CI] | "
            "delay from label ms (median, p95) | on alarm s | fault stops |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in (r for r in rows if r["robot"] == robot):
            name = r["detector"]
            if "U_chosen" in r:
                name = f"bdob (U chosen per fold: {', '.join(f'{u:g}' for u in r['U_chosen'])} rad/s)"
            delay = (
                "n/a"
                if r["delay_ms_median"] is None
                else f"{r['delay_ms_median']:.0f}, {r['delay_ms_p95']:.0f}"
            )
            rate = _ci(r["detection_rate"], r["detection_rate_ci"], ".3f")
            per_hour = _ci(r["false_alarms_per_hour"], r["false_alarms_per_hour_ci"], ".0f")
            lines.append(
                f"| {name} | {r['detected']} / {r['collisions']} | {rate} | {r['false_alarms']} | {per_hour} "
                f"| {delay} | {r['alarm_time_s']:.1f} of {r['duration_s']:.0f} | {r['fault_stops']} |"
            )
        lines.append("")
    return "\n".join(lines)
