"""Leaderboard tables and plots from the rows of ``episodes.jsonl``.

Metrics per detector and suite (names as in ``leaderboard.json``):
``collisions``, ``detected``, ``missed``, ``detection_rate``, ``false_alarms``, ``false_alarms_per_hour``
(on collision-free time), ``delay_ms_median``, ``delay_ms_p95`` (detected collisions, open-loop replay),
``peak_force_n_median`` (closed loop, every collision), ``iso_violation_rate`` (closed loop: collisions whose
peak force exceeded the body region's ISO/TS 15066 limit), ``interaction_stops`` (guiding contacts that
raised the alarm), ``fault_stops``, ``us_per_step`` (offline replay, given the nominal terms),
``roc_auc`` (area under detection rate against false-positive rate, threshold scales 0.5x..4x, with the
end points (0, 0) and (1, 1)), ``episodes``, ``failed``, and 95 % bootstrap intervals over episodes
(``*_ci``).

**Ranking rule**: by ``safety_score = detection_rate * (1 - iso_violation_rate)`` (higher first), ties
broken by fewer ``false_alarms_per_hour``, then by lower ``delay_ms_median``.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from bdob_gym.benchmark.runner import ROC_SCALES, read_lines, write_atomic

COLUMNS = [
    "rank",
    "detector",
    "suite",
    "safety_score",
    "collisions",
    "detected",
    "missed",
    "detection_rate",
    "detection_rate_ci",
    "false_alarms",
    "false_alarms_per_hour",
    "delay_ms_median",
    "delay_ms_median_ci",
    "delay_ms_p95",
    "peak_force_n_median",
    "iso_violation_rate",
    "interaction_stops",
    "fault_stops",
    "roc_auc",
    "us_per_step",
    "episodes",
    "failed",
]
BOOTSTRAP = 1000


def _nan_to_none(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _bootstrap(rows: list[dict], statistic, seed: int = 0) -> list[float | None]:
    """95 % percentile interval of ``statistic(rows)`` over episodes resampled with replacement."""
    if not rows:
        return [None, None]
    rng = np.random.default_rng(seed)
    values = []
    for _ in range(BOOTSTRAP):
        sample = [rows[i] for i in rng.integers(len(rows), size=len(rows))]
        value = statistic(sample)
        if value is not None and math.isfinite(value):
            values.append(value)
    if not values:
        return [None, None]
    low, high = np.percentile(values, [2.5, 97.5])
    return [float(low), float(high)]


def _detection_rate(rows: list[dict]) -> float | None:
    total = sum(len(r["collisions"]) for r in rows)
    return sum(c["detected"] for r in rows for c in r["collisions"]) / total if total else None


def _delay_median(rows: list[dict]) -> float | None:
    delays = [c["delay_ms"] for r in rows for c in r["collisions"] if c["detected"]]
    return float(np.median(delays)) if delays else None


def summarize(rows: list[dict], detector: str, suite: str) -> dict:
    ok = [r for r in rows if r["status"] == "ok"]
    collisions = [c for r in ok for c in r["collisions"]]
    detected = [c for c in collisions if c["detected"]]
    delays = [c["delay_ms"] for c in detected]
    closed = [c for r in ok for c in r["closed"]["collisions"]]
    free_hours = sum(r["free_time_s"] for r in ok) / 3600.0
    false_alarms = sum(r["false_alarms"] for r in ok)
    detection_rate = len(detected) / len(collisions) if collisions else math.nan
    violation = sum(c["violation"] for c in closed) / len(closed) if closed else math.nan
    roc_points = []
    for scale in ROC_SCALES:
        det = sum(r["roc"][str(scale)]["detected"] for r in ok)
        fw = sum(r["roc"][str(scale)]["false_windows"] for r in ok)
        nw = sum(r["roc"][str(scale)]["free_windows"] for r in ok)
        roc_points.append((fw / nw if nw else 0.0, det / len(collisions) if collisions else 0.0))
    xs, ys = zip(*sorted([(0.0, 0.0), *roc_points, (1.0, 1.0)]), strict=True)
    auc = float(np.trapezoid(ys, xs))
    safety = (
        detection_rate * (1 - violation)
        if collisions and closed
        else (detection_rate if collisions else math.nan)
    )
    return {
        "detector": detector,
        "suite": suite,
        "safety_score": safety,
        "collisions": len(collisions),
        "detected": len(detected),
        "missed": len(collisions) - len(detected),
        "detection_rate": detection_rate,
        "detection_rate_ci": _bootstrap(ok, _detection_rate),
        "false_alarms": false_alarms,
        "false_alarms_per_hour": false_alarms / free_hours if free_hours else math.nan,
        "delay_ms_median": float(np.median(delays)) if delays else math.nan,
        "delay_ms_median_ci": _bootstrap(ok, _delay_median),
        "delay_ms_p95": float(np.percentile(delays, 95)) if delays else math.nan,
        "peak_force_n_median": float(np.median([c["peak_force"] for c in closed])) if closed else math.nan,
        "iso_violation_rate": violation,
        "interaction_stops": sum(r["interaction_stops"] for r in ok),
        "fault_stops": sum(r["fault_stops"] for r in ok),
        "roc_auc": auc,
        "roc": [
            {"scale": s, "false_positive_rate": x, "detection_rate": y}
            for s, (x, y) in zip(ROC_SCALES, roc_points, strict=True)
        ],
        "us_per_step": float(np.mean([r["us_per_step"] for r in ok])) if ok else math.nan,
        "episodes": len(rows),
        "failed": len(rows) - len(ok),
    }


def rank(table: list[dict]) -> list[dict]:
    def key(row):
        score = row["safety_score"]
        fa = row["false_alarms_per_hour"]
        delay = row["delay_ms_median"]
        return (
            -(score if score is not None and math.isfinite(score) else -1.0),
            fa if fa is not None and math.isfinite(fa) else math.inf,
            delay if delay is not None and math.isfinite(delay) else math.inf,
        )

    ordered = sorted(table, key=key)
    for i, row in enumerate(ordered, 1):
        row["rank"] = i
    return ordered


def leaderboard(rows: list[dict]) -> list[dict]:
    """One ranked row per (suite, detector)."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        groups.setdefault((row.get("suite", "?"), row["detector"]), []).append(row)
    table = [
        summarize(sorted(g, key=lambda r: r["key"]), det, suite) for (suite, det), g in sorted(groups.items())
    ]
    return rank(table)


def _fmt(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "-"
        return f"{value:.3g}"
    return str(value)


def markdown(table: list[dict], title: str) -> str:
    lines = [f"# {title}", "", "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for row in table:
        lines.append("| " + " | ".join(_fmt(row.get(c)) for c in COLUMNS) + " |")
    lines += [
        "",
        "Ranking: by safety_score = detection_rate x (1 - iso_violation_rate), then fewer false alarms "
        "per hour, then shorter median delay. Event matching: `bdob_gym/benchmark/matching.py`.",
    ]
    return "\n".join(lines) + "\n"


def write(out: Path | str, plots: bool = True) -> list[dict]:
    """Write ``leaderboard.md``, ``leaderboard.csv``, ``leaderboard.json`` (and PNG plots) into ``out``."""
    out = Path(out)
    rows = read_lines(out / "episodes.jsonl")
    if not rows:
        raise ValueError(f"no results in {out / 'episodes.jsonl'}")
    table = leaderboard(rows)
    clean = [{k: _nan_to_none(v) for k, v in row.items()} for row in table]
    write_atomic(out / "leaderboard.json", json.dumps(clean, indent=1))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS, extrasaction="ignore")
    writer.writeheader()
    for row in clean:
        writer.writerow({k: (json.dumps(v) if isinstance(v, list) else v) for k, v in row.items()})
    write_atomic(out / "leaderboard.csv", buffer.getvalue())
    suites = sorted({row["suite"] for row in table})
    write_atomic(out / "leaderboard.md", markdown(table, f"bdob-gym leaderboard: {', '.join(suites)}"))
    if plots:
        from bdob_gym.benchmark import plots as plots_mod

        plots_mod.write_all(out, rows, table)
    return table
