"""Leaderboard tables and plots from the rows of ``episodes.jsonl``.

Version 1 (suites with a validation split, e.g. ``standard-v1``): the figures of
`bdob_gym.benchmark.scoring` (operating points at 1 and 10 false alarms per hour chosen on the validation
split, detection on observable collisions, closed-loop harm, paired intervals and ties, breakdowns).

Version 0 fields, kept beside them for comparison (all collisions, at the calibrated thresholds):
``collisions``, ``detected``, ``missed``, ``detection_rate``, ``false_alarms``, ``false_alarms_per_hour``
(on collision-free time), ``delay_ms_median``, ``delay_ms_p95`` (detected collisions, open-loop replay),
``peak_force_n_median`` (closed loop, every collision), ``iso_violation_rate`` (closed loop: collisions whose
peak force exceeded the body region's ISO/TS 15066 limit), ``interaction_stops`` (guiding contacts that
raised the alarm), ``fault_stops``, ``us_per_step`` (offline replay, given the nominal terms),
``roc_auc`` (area under detection rate against false-positive rate, threshold scales 0.5x..4x, with the
end points (0, 0) and (1, 1)), ``episodes``, ``failed``, and 95 % bootstrap intervals over episodes
(``*_ci``); ``safety_score_v0 = detection_rate * (1 - iso_violation_rate)``.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from bdob_gym.benchmark import aggregate, scoring
from bdob_gym.benchmark.runner import ROC_SCALES, load_rows, write_atomic
from bdob_gym.detectors.registry import split_monitored

V1_COLUMNS = [
    "rank",
    "detector",
    "tied_with_above",
    "detection_rate_at_1fah",
    "detection_rate_at_1fah_ci",
    "detection_rate_at_10fah",
    "detection_rate_at_10fah_ci",
    "delay_ms_median_at_10fah",
    "delay_ms_median_at_10fah_ci",
    "false_alarms_per_hour_at_10fah",
    "false_alarms_per_hour_at_10fah_ci",
    "pauc_10fah",
    "safety_score",
    "safety_score_ci",
    "us_per_step",
]
COLUMNS = [
    "rank",
    "detector",
    "suite",
    "safety_score_v0",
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
        "safety_score_v0": safety,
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


def _v0_key(row: dict) -> tuple:
    """Version 0's order: safety_score_v0 (higher first), then fewer false alarms per hour, then a shorter
    median delay."""
    score = row.get("safety_score_v0")
    fa = row.get("false_alarms_per_hour")
    delay = row.get("delay_ms_median")
    return (
        -(score if score is not None and math.isfinite(score) else -1.0),
        fa if fa is not None and math.isfinite(fa) else math.inf,
        delay if delay is not None and math.isfinite(delay) else math.inf,
    )


def rank(table: list[dict]) -> list[dict]:
    ordered = sorted(table, key=_v0_key)
    for i, row in enumerate(ordered, 1):
        row["rank"] = i
    return ordered


HEADLINE_SENSORS = "realistic"
"""The sensor preset of a suite's headline table where a suite mixes presets: the conditions of a deployed
arm. Pooling across presets would mix a faulty stress preset (0.5 faults per second) into the ranking."""
UPPER_BOUND_SENSORS = "ideal"
"""The preset reported beside the headline as its upper bound."""


def _sensors(row: dict) -> str:
    return row.get("scenario", {}).get("sensors", "?")


def _ranked(suite: str, suite_rows: list[dict]) -> list[dict]:
    """The ranked rows of one suite's episodes (version 0 fields, and version 1 where it validates)."""
    test = [r for r in suite_rows if r.get("split", "test") == "test"]
    groups: dict[str, list[dict]] = {}
    for row in test:
        groups.setdefault(row["detector"], []).append(row)
    part = [summarize(sorted(g, key=lambda r: r["key"]), det, suite) for det, g in sorted(groups.items())]
    for row in part:
        row["calibrated"] = all(r.get("calibrated", True) for r in groups[row["detector"]])
    v1 = _version1(suite_rows)
    if v1 is None:
        return rank(part)
    draws = {}
    for row in part:
        extra = v1["detectors"].get(row["detector"])
        if extra is None:
            continue
        draws[row["detector"]] = extra.pop("draws")
        row.update(extra)
    for row in part:
        row["v1"] = {k: v for k, v in v1.items() if k not in ("detectors", "arm_scores")}
    ranked = scoring.rank_v1(part, {d: x["detection_rate_at_10fah"] for d, x in draws.items()})
    over_arms = aggregate.over_arms(v1["arm_scores"], [r["detector"] for r in ranked])
    for row in ranked:
        row["v1"]["aggregate"] = over_arms
    return ranked


def leaderboard(rows: list[dict]) -> list[dict]:
    """One ranked row per (suite, detector): version 0 fields on the test episodes, and the version 1
    figures where the suite has a validation split. A suite that mixes sensor presets is ranked on its
    `HEADLINE_SENSORS` episodes; its `UPPER_BOUND_SENSORS` ranking rides along (``v1["upper_bound"]``),
    and every preset's operating points stay in ``v1["by_sensors"]``."""
    by_suite: dict[str, list[dict]] = {}
    for row in rows:
        by_suite.setdefault(row.get("suite", "?"), []).append(row)
    table = []
    for suite, every_row in sorted(by_suite.items()):
        # detectors scored with the shared monitor (NAME+monitor, faulty presets only) have a section of
        # their own: in the rankings they would leave only the episodes both kinds share
        suite_rows = [r for r in every_row if not split_monitored(r["detector"])[1]]
        presets = {_sensors(r) for r in suite_rows}
        faults = [
            entry
            for preset in sorted({_sensors(r) for r in every_row if r.get("faults")})
            for entry in scoring.sensor_faults([r for r in every_row if _sensors(r) == preset])
        ]
        if HEADLINE_SENSORS not in presets or len(presets) == 1:
            part = _ranked(suite, suite_rows)
        else:
            part = _ranked(suite, [r for r in suite_rows if _sensors(r) == HEADLINE_SENSORS])
            upper = (
                _ranked(suite, [r for r in suite_rows if _sensors(r) == UPPER_BOUND_SENSORS])
                if UPPER_BOUND_SENSORS in presets
                else []
            )
            by_sensors = (
                scoring.by_sensors(every_row) if any(r.get("split") == "val" for r in every_row) else []
            )
            for row in part:
                row["headline_sensors"] = HEADLINE_SENSORS
                if "v1" in row:
                    row["v1"]["by_sensors"] = by_sensors
                    row["v1"]["upper_bound"] = [{k: v for k, v in r.items() if k != "v1"} for r in upper]
        for row in part:
            if "v1" in row:
                row["v1"]["sensor_faults"] = faults
        table += part
    return table


def _version1(rows: list[dict]) -> dict | None:
    """Version-1 figures of one suite, or None without a validation split (or with no usable rows)."""
    if not any(r.get("split") == "val" for r in rows):
        return None
    data = scoring.SuiteData(rows)
    if not data.test_keys or not data.val_keys:
        return None
    detectors, points = {}, {}
    reaction = scoring.HEADLINE_REACTION if scoring.HEADLINE_REACTION in scoring.reactions_of(data) else None
    for det in data.detectors:
        op = scoring.operating_points(data, det)
        hm = scoring.harm(data, det, reaction)
        hm["harm_reaction"] = reaction or scoring.DEFAULT_REACTION
        hm["harm_scale"] = _closed_scale(data, det)
        points[det] = op
        flat: dict = {"draws": {**op.pop("draws"), **hm.pop("draws")}}
        for name, value in {**op, **hm}.items():
            if isinstance(value, dict) and set(value) == {"value", "ci"}:
                flat[name], flat[f"{name}_ci"] = value["value"], value["ci"]
            else:
                flat[name] = value
        flat["draws"] = flat["draws"]
        detectors[det] = flat
    return {
        "detectors": detectors,
        "counts": scoring.counts(data),
        "transient_impacts": scoring.transient_impacts(data),
        "breakdowns": scoring.breakdowns(data, points),
        "by_sensors": scoring.by_sensors(rows),
        "reactions": scoring.reaction_harm(data),
        "arm_scores": aggregate.arm_run_scores(data, points),
    }


def _closed_scale(data: scoring.SuiteData, detector: str) -> float | None:
    """The threshold scale of a detector's closed loops (a suite with a stop budget: its operating point),
    None at the calibrated thresholds (1x)."""
    scales = {r.get("closed_scale") for r in data.rows(detector, data.test_keys)} - {None}
    return scales.pop() if len(scales) == 1 else None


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


def _cell(row: dict, name: str) -> str:
    value = row.get(name)
    ci = row.get(f"{name}_ci")
    return _fmt(value) + (f" {_fmt(ci)}" if ci is not None and ci != [None, None] else "")


def _budget_cell(row: dict, name: str, tag: str) -> str:
    """A figure at a false-alarm budget, or what the budget needs where the free time cannot resolve it."""
    if row.get(f"resolvable_{tag}", True):
        return _cell(row, f"{name}_{tag}")
    return f"needs {_fmt(row.get(f'needs_hours_{tag}'))} h"


def _resolvable_columns(
    header: list[str], body: list[list[str]], rows: list[dict], budget_of: dict[int, str]
) -> tuple[list[str], list[list[str]]]:
    """``header`` and ``body`` without the budget columns (``budget_of``: column index -> budget tag) that
    no row's free time resolves: such a column would say "needs N h" in every row (`_sample_notes` says it
    once under the table)."""
    drop = {i for i, tag in budget_of.items() if not any(r.get(f"resolvable_{tag}", True) for r in rows)}
    keep = [i for i in range(len(header)) if i not in drop]
    return [header[i] for i in keep], [[row[i] for i in keep] for row in body]


def _false_alarm_cell(row: dict, tag: str) -> str:
    """False alarms per hour at a budget with their exact Poisson (Garwood) interval, and the count."""
    if not row.get(f"resolvable_{tag}", True):
        return f"needs {_fmt(row.get(f'needs_hours_{tag}'))} h"
    garwood = row.get(f"false_alarms_per_hour_at_{tag}_garwood")
    if garwood is None:
        return _cell(row, f"false_alarms_per_hour_at_{tag}")
    count = row.get(f"false_alarms_at_{tag}")
    return f"{_fmt(row.get(f'false_alarms_per_hour_at_{tag}'))} {_fmt(garwood)} ({count})"


def _held(row: dict, tag: str) -> str:
    """Whether the validation-chosen point kept its budget on test: yes; no (the test rate is above it);
    no, significant (the lower end of the Garwood interval is above it)."""
    if f"held_{tag}" not in row:
        return "-"
    if row[f"held_{tag}"]:
        return "yes"
    return "no, significant" if row.get(f"exceeded_{tag}") else "no"


def _harm_point(row: dict) -> str:
    """Where a row's harm was measured: its reaction, and the operating point or the calibrated thresholds."""
    reaction = row.get("harm_reaction", "brake_hold")
    scale = row.get("harm_scale")
    where = "at the 10/h point" if scale is not None else "at the calibrated thresholds"
    return f"`{reaction}`, {where}"


def _harm_cell(row: dict) -> str:
    """The safety score, withheld below `scoring.MIN_HARM_COLLISIONS` quasi-static collisions."""
    if row.get("closed_pending"):
        return f"pending ({row['closed_pending']} closed loops not run)"
    n = row.get("quasi_static_collisions")
    if n is not None and n < scoring.MIN_HARM_COLLISIONS:
        return f"n = {n} (withheld)"
    return _cell(row, "safety_score")


def _sample_notes(rows: list[dict]) -> list[str]:
    """One line per thing the sample cannot support (the columns it withholds say so too)."""
    if not rows:
        return []
    r = rows[0]
    test_h, val_h = r.get("free_hours_test") or 0.0, r.get("free_hours_val") or 0.0
    notes = [
        f"Collision-free time: {test_h:.3g} h on test, {val_h:.3g} h on validation; 0 false alarms in T "
        "hours bound the rate below 3.0/T per hour (95 %), so a budget B needs 3.0/B hours on both splits. "
        "False alarms per hour: exact Poisson (Garwood) 95 % interval and (the count)."
    ]
    withheld = [tag for tag in ("1fah", "10fah") if not r.get(f"resolvable_{tag}", True)]
    if withheld:
        notes.append(
            "Not resolvable here: "
            + ", ".join(
                f"{t.replace('fah', '')}/h (needs {_fmt(r.get(f'needs_hours_{t}'))} h)" for t in withheld
            )
            + "; detection at the calibrated thresholds is in the version 0 table below."
        )
    unmet = [(x, t) for x in rows for t in ("1fah", "10fah") if not x.get(f"budget_met_{t}", True)]
    if unmet:
        top = (
            max(x["curve"][-1]["scale"] for x, _ in unmet if x.get("curve"))
            if unmet[0][0].get("curve")
            else None
        )
        silence = "; ".join(
            f"{x['detector']} would need {_fmt(x.get('val_silencing_scale'))}x"
            for x in {id(x): x for x, _ in unmet}.values()
            if x.get("val_silencing_scale") is not None
        )
        notes.append(
            f"(not met): no threshold scale of the sweep (up to {_fmt(top)}x the calibrated thresholds) kept "
            "the validation false alarms within the budget; the figures are then those at the largest scale"
            + (f" ({silence} to silence the validation motion altogether)." if silence else ".")
        )
    if any("held_10fah" in x for x in rows):
        notes.append(
            "held on test: whether the test false-alarm rate stayed within the budget that chose the scale "
            "on validation (no, significant: even the lower end of its Garwood interval is above it)."
        )
    small = [x for x in rows if (x.get("quasi_static_collisions") or 0) < scoring.MIN_HARM_COLLISIONS]
    if small:
        notes.append(
            f"Safety scores rest on fewer than {scoring.MIN_HARM_COLLISIONS} quasi-static collisions here "
            "and are withheld."
        )
    return notes


def _table_lines(header: list[str], body: list[list[str]]) -> list[str]:
    return [
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
        *("| " + " | ".join(r) + " |" for r in body),
    ]


def markdown(table: list[dict], title: str) -> str:
    """The leaderboard as Markdown: version-1 sections where the table has them, then version 0's."""
    lines = [f"# {title}", ""]
    v1_rows = [r for r in table if "detection_rate_at_10fah" in r]
    if v1_rows:
        lines += _markdown_v1(v1_rows, table[0].get("v1") if table else None)
        lines += ["", "## Version 0 fields (all collisions, calibrated thresholds; for comparison)", ""]
    # the version-0 table in its own stated order (a version-1 table is ranked otherwise)
    v0 = sorted(table, key=_v0_key) if v1_rows else table
    columns = ["v0 rank" if c == "rank" else c for c in COLUMNS] if v1_rows else COLUMNS
    lines += _table_lines(
        columns,
        [
            [str(i) if c == "rank" and v1_rows else _fmt(row.get(c)) for c in COLUMNS]
            for i, row in enumerate(v0, 1)
        ],
    )
    lines += [
        "",
        "Version 0 ranking: by safety_score_v0 = detection_rate x (1 - iso_violation_rate), then fewer "
        "false alarms per hour, then shorter median delay. Event matching: `bdob_gym/benchmark/matching.py`.",
    ]
    return "\n".join(lines) + "\n"


def _markdown_v1(rows: list[dict], v1: dict | None) -> list[str]:
    lines = [
        "Detection rate on observable collisions at two false-alarm budgets (the threshold scale for each "
        "chosen on the validation split, figures on the test split), median delay and achieved false alarms "
        "per hour at 10 per hour, partial AUC of the trade-off curve over 0-10 false alarms per hour, and "
        "the safety score (share of the quasi-static excess impulse above the ISO/TS 15066 limit that the "
        "stop removed). Brackets: 95 % intervals, bootstrap over physical robots and episodes. "
        "**Ranking** by detection rate at 10 false alarms per hour; `=` marks a row that the paired "
        "bootstrap cannot separate from the row above (the interval of the difference holds 0). "
        "**us/step**: the detector's offline replay cost per sample, microseconds (wall time of "
        "`Detector.evaluate` over the episode's samples, nominal terms excluded, on the run's machine under "
        "its load); `scripts/bench_detectors.py` measures the same quantity side by side in one run.",
        "",
    ]
    header = [
        "rank",
        "detector",
        "det. rate @1/h",
        "det. rate @10/h",
        "vs row above",
        "delay ms @10/h",
        "false alarms/h @10/h",
        "pAUC 0-10/h",
        "safety score",
        "scale @1/h, @10/h",
        "held on test",
        "us/step",
    ]
    # the budgets some row's free time resolves (the others' columns are withheld, `_resolvable_columns`)
    shown = [t for t in ("1fah", "10fah") if any(r.get(f"resolvable_{t}", True) for r in rows)] or ["10fah"]
    header[9] = "scale " + ", ".join(f"@{t.replace('fah', '')}/h" for t in shown)
    header[10] = "held on test " + ", ".join(f"@{t.replace('fah', '')}/h" for t in shown)
    if rows:
        header[8] = f"safety score ({_harm_point(rows[0])})"
    body = []
    for r in rows:
        mark = "=" if r.get("tied_with_above") else ""
        body.append(
            [
                f"{r['rank']}{mark}",
                r["detector"] + ("" if r.get("calibrated", True) else " (fixed thresholds)"),
                _budget_cell(r, "detection_rate_at", "1fah"),
                _budget_cell(r, "detection_rate_at", "10fah"),
                ""
                if r.get("difference_to_above_ci") == [None, None]
                else _fmt(r.get("difference_to_above_ci")),
                _budget_cell(r, "delay_ms_median_at", "10fah"),
                _false_alarm_cell(r, "10fah"),
                _fmt(r.get("pauc_10fah")),
                _harm_cell(r),
                ", ".join(
                    f"{_fmt(r.get(f'scale_{t}'))}{'' if r.get(f'budget_met_{t}', True) else ' (not met)'}"
                    for t in shown
                ),
                ", ".join(_held(r, t) for t in shown),
                _fmt(r.get("us_per_step")),
            ]
        )
    lines += _table_lines(
        *_resolvable_columns(header, body, rows, {2: "1fah", 3: "10fah", 5: "10fah", 6: "10fah"})
    )
    lines[0:0] = [*_verdict(rows, v1), ""]
    lines += ["", *_sample_notes(rows)]
    if rows and rows[0].get("headline_sensors"):
        lines[0:0] = [
            f"**Headline: `{rows[0]['headline_sensors']}` sensors** (the conditions of a deployed arm; "
            "presets are not pooled: each preset's operating points are in the table below, and `faulty`'s "
            "sensor faults are a test of their own).",
            "",
        ]
    if v1 is not None and v1.get("aggregate"):
        lines += _markdown_aggregate(v1["aggregate"], rows)
    upper = (v1 or {}).get("upper_bound") or []
    if upper:
        lines += [
            "",
            f"### Upper bound: `{UPPER_BOUND_SENSORS}` sensors (the same protocol, exact sensors)",
            "",
        ]
        upper_header = [
            "rank",
            "detector",
            "det. rate @1/h",
            "det. rate @10/h",
            "false alarms/h @10/h",
            "delay ms @10/h",
        ]
        upper_body = [
            [
                f"{u['rank']}{'=' if u.get('tied_with_above') else ''}",
                u["detector"],
                _budget_cell(u, "detection_rate_at", "1fah"),
                _budget_cell(u, "detection_rate_at", "10fah"),
                _false_alarm_cell(u, "10fah"),
                _budget_cell(u, "delay_ms_median_at", "10fah"),
            ]
            for u in upper
        ]
        lines += _table_lines(
            *_resolvable_columns(
                upper_header, upper_body, upper, {2: "1fah", 3: "10fah", 4: "10fah", 5: "10fah"}
            )
        )
    if v1 is not None and v1.get("by_sensors"):
        lines += [
            "",
            "### Operating points within each sensor preset (scale chosen on its validation robots)",
            "",
        ]
        body = []
        for e in v1["by_sensors"]:
            cells = [e["sensors"], e["detector"]]
            for tag in ("1fah", "10fah"):
                met = "" if e[f"budget_met_{tag}"] else " (not met)"
                cells.append(
                    f"{_fmt(e[f'detection_rate_at_{tag}'])} {_fmt(e[f'detection_rate_at_{tag}_ci'])}, "
                    f"{_fmt(e[f'false_alarms_per_hour_at_{tag}'])}/h at {_fmt(e[f'scale_{tag}'])}x{met}"
                )
            cells += [_fmt(e["delay_ms_median_at_10fah"]), _fmt(e["pauc_10fah"])]
            body.append(cells)
        header = ["sensors", "detector", "@1/h: det. rate, test false alarms/h, scale", "@10/h: the same"]
        lines += _table_lines([*header, "delay ms @10/h", "pAUC 0-10/h"], body)
    point = _harm_point(rows[0]) if rows else ""
    lines += ["", f"### Harm in the closed loop (quasi-static collisions, {point})", ""]
    fields = _harm_fields(rows)
    lines += _table_lines(
        [
            "detector",
            "collisions",
            *(HARM_HEADERS[HARM_FIELDS.index(f)] for f in fields),
            "made worse",
            "stops before contact: false, fault",
        ],
        [
            [
                r["detector"],
                _fmt(r.get("quasi_static_collisions")),
                *_harm_cells(r, fields),
                _fmt(r.get("made_worse")),
                f"{_fmt(r.get('false_stops_before_contact'))}, {_fmt(r.get('fault_stops_before_contact'))}",
            ]
            for r in rows
        ],
    )
    lines += [
        "",
        "Medians of the forces, means of the time and impulse, per collision. made worse: collisions the "
        "stop left with more impulse above the limit than no stop. A stop that was no collision's alarm "
        "(false, fault) is charged: its episode's collisions count with their open-loop excess (no credit), "
        "and the stops are counted here.",
        "",
    ]
    if v1 is not None and v1.get("sensor_faults"):
        lines += _markdown_faults(v1["sensor_faults"])
    if v1 is None:
        return lines
    if v1.get("reactions"):
        lines += _markdown_reactions(v1["reactions"])
    c = v1["counts"]
    lines += [
        "### Collisions (test split, labels from the physics)",
        "",
        f"{c['collisions']} collisions in {c['episodes']} episodes, {_fmt(c['free_hours'])} h of "
        f"collision-free motion; {c['base']} loaded only the fixed base and {c['unobservable']} were "
        f"unobservable (true peak tau_ext below the floor): both left out, {c['observable']} observable. "
        f"{_fmt(100 * c['on_intended_link_share'])} % of the non-base collisions landed on the link the "
        "generator aimed at.",
        "",
        "### Transient impacts by speed (open loop; a stop cannot lower a peak that comes before it)",
        "",
    ]
    lines += _table_lines(
        ["impact speed m/s", "impacts", "peak force N (median)", "share above the transient limit"],
        [
            [
                t["speed_m_s"],
                _fmt(t["impacts"]),
                _fmt(t["peak_force_n_median"]),
                _fmt(t["above_transient_limit_share"]),
            ]
            for t in v1["transient_impacts"]
        ],
    )
    detectors = [r["detector"] for r in rows]
    titles = {
        "robot": "Which detector on which arm",
        "model_error": "By model error",
        "sensors": "By sensors",
        "kind": "By contact kind",
        "region": "By body region",
        "link": "By link actually hit",
        "tau_ratio": "By true peak tau_ext relative to the threshold",
    }
    for factor, heading in titles.items():
        entries = [b for b in v1["breakdowns"] if b["factor"] == factor]
        levels = sorted({b["level"] for b in entries}, key=_level_key)
        lines += ["", f"### {heading} (detection rate at 10 false alarms per hour; collisions)", ""]
        body = []
        for level in levels:
            cells = {b["detector"]: b for b in entries if b["level"] == level}
            n = next(iter(cells.values()))["collisions"] if cells else 0
            best = max(
                (
                    cells[d]["detection_rate"]
                    for d in detectors
                    if d in cells and _finite(cells[d]["detection_rate"])
                ),
                default=None,
            )
            # the tau_ext-ratio bins are each detector's own (its thresholds and scale): their counts differ
            # per detector and are given in each cell; the other factors' levels hold the same collisions
            per_detector = factor == "tau_ratio"
            row = [str(level), "per cell" if per_detector else str(n)]
            for d in detectors:
                b = cells.get(d)
                text = "-" if b is None else f"{_fmt(b['detection_rate'])} {_fmt(b['detection_rate_ci'])}"
                if b is not None and per_detector:
                    text += f" ({b['collisions']})"
                if b is not None and best is not None and b["detection_rate"] == best:
                    text = f"**{text}**"
                if b is not None and "false_alarms_per_hour" in b:
                    text += f", {_fmt(b['false_alarms_per_hour'])}/h"
                row.append(text)
            body.append(row)
        lines += _table_lines([factor, "collisions", *detectors], body)
    lines += ["", "Breakdowns: `breakdown.csv`; trade-off curves: `operating_points.csv`, `tradeoff.png`."]
    return lines


HARM_FIELDS = (
    "force_at_detection_n_median",
    "peak_after_detection_n_median",
    "force_0p5s_after_detection_n_median",
    "time_above_limit_s_mean",
    "impulse_above_limit_ns_mean",
)
HARM_HEADERS = (
    "force at detection N",
    "peak after detection N",
    "force 0.5 s after detection N",
    "time above limit s",
    "impulse above limit N s",
)


def _harm_fields(entries: list[dict]) -> tuple[str, ...]:
    """`HARM_FIELDS` that some entry has (rows stored before the force 0.5 s after detection was kept
    lack it)."""
    return tuple(f for f in HARM_FIELDS if any(_finite(e.get(f)) for e in entries))


def _harm_cells(entry: dict, fields: tuple[str, ...] = HARM_FIELDS) -> list[str]:
    return [_cell(entry, f) for f in fields]


def _markdown_aggregate(over: dict, rows: list[dict]) -> list[str]:
    """The aggregate over arms by rliable's method (`aggregate.over_arms`), rows in ranking order."""
    lines = ["", "### Aggregate over arms (rliable's method)", ""]
    rows = [r for r in rows if r.get("suite") == rows[0].get("suite")] if rows else []
    runs = over["runs_per_arm"]
    if not runs:
        return [
            *lines,
            "No physical robot of the test split has an observable collision: nothing to aggregate.",
        ]
    spread = f"{min(runs)}" if min(runs) == max(runs) else f"{min(runs)}-{max(runs)}"
    left = f"; {over['left_out']} without an observable collision left out" if over["left_out"] else ""
    sensors = rows[0].get("headline_sensors") if rows else None
    episodes = f"`{sensors}`-sensor test episodes" if sensors else "test episodes"
    lines += [
        "Agarwal et al., NeurIPS 2021 (rliable), each arm a task and its physical robots the runs. Score of "
        f"an arm-run: detection rate on the observable collisions of that physical robot's {episodes} "
        f"{over['basis']}; {len(runs)} arm(s) ({', '.join(map(str, over['arms']))}), {spread} physical "
        f"robot(s) each, {sum(runs)} arm-runs{left}. **IQM**: interquartile mean over arms x runs (rliable's "
        "`aggregate_iqm`). **P(> next row)**: probability of improvement over the next row (rliable's "
        "`probability_of_improvement`: per arm, the share of run pairs the row wins, ties half, averaged "
        "over arms). Brackets: 95 % stratified bootstrap percentile intervals, physical robots resampled "
        f"within each arm ({over['reps']} draws); for P one draw of robots serves both rows, which were "
        "scored on the same robots (paired).",
        "",
    ]
    by_detector = {e["detector"]: e for e in over["rows"]}
    body = []
    for r in rows:
        e = by_detector.get(r["detector"])
        better = (e or {}).get("improvement_over_next")
        body.append(
            [
                str(r["rank"]),
                r["detector"],
                "-" if e is None else f"{_fmt(e['iqm']['value'])} {_fmt(e['iqm']['ci'])}",
                "" if better is None else f"{_fmt(better['value'])} {_fmt(better['ci'])}",
                "" if better is None else better["vs"],
            ]
        )
    lines += _table_lines(["rank", "detector", "IQM [95 %]", "P(> next row) [95 %]", "next row"], body)
    withheld = over.get("profile_withheld")
    return [
        *lines,
        "",
        withheld
        or "Performance profile (share of arm-runs whose score exceeds tau, with 95 % bands): "
        "`performance_profile.png`; the figures above: `aggregate.json`.",
    ]


def _markdown_reactions(table: list[dict]) -> list[str]:
    """The detector x reaction harm section (`scoring.reaction_harm`)."""
    lines = [
        "### Reactions: harm in the closed loop by detector and stop reaction",
        "",
        "The same quasi-static collisions, each detector stopping the arm at its first alarm, under each "
        "stop reaction (`bdob_gym.reactions`). Safety score as above; `vs default`: paired 95 % interval "
        "of the safety score minus the default reaction's (brake_hold). Brackets: 95 % intervals.",
        "",
    ]
    fields = _harm_fields(table)
    body = [
        [
            e["detector"],
            e["reaction"],
            _cell(e, "safety_score"),
            _fmt(e.get("safety_score_vs_default_ci")),
            *_harm_cells(e, fields),
            _fmt(e.get("made_worse")),
        ]
        for e in table
    ]
    headers = (HARM_HEADERS[HARM_FIELDS.index(f)] for f in fields)
    lines += _table_lines(
        ["detector", "reaction", "safety score", "vs default", *headers, "made worse"], body
    )
    return [*lines, "", "Per detector and reaction: `reactions.csv`.", ""]


def _finite(value) -> bool:
    return value is not None and isinstance(value, float) and math.isfinite(value)


def _level_key(level: str):
    try:
        return (0, float(str(level).split("-")[0].lstrip(">=")), str(level))
    except ValueError:
        return (1, 0.0, str(level))


def _csv(rows: list[dict], columns: list[str] | None = None) -> str:
    buffer = io.StringIO()
    columns = columns or list(dict.fromkeys(k for r in rows for k in r))
    writer = csv.DictWriter(buffer, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (json.dumps(v) if isinstance(v, (list, dict)) else v) for k, v in row.items()})
    return buffer.getvalue()


def write(out: Path | str, plots: bool = True) -> list[dict]:
    """Write ``leaderboard.md``, ``leaderboard.csv``, ``leaderboard.json`` (and, for version-1 suites,
    ``breakdown.csv``, ``operating_points.csv``, ``summary.json``; and PNG plots) into ``out``."""
    out = Path(out)
    rows = load_rows(out)
    if not rows:
        raise ValueError(f"no results in {out / 'episodes.jsonl'}")
    if not any(row.get("split", "test") == "test" for row in rows):
        raise ValueError(
            f"{out / 'episodes.jsonl'} holds validation episodes only: a leaderboard scores test episodes "
            '(give the suite scenarios with split = "test")'
        )
    table = leaderboard(rows)
    suites = sorted({row["suite"] for row in table})
    text = markdown(table, f"bdob-gym leaderboard: {', '.join(suites)}")
    v1 = next((r["v1"] for r in table if "v1" in r), None)
    clean = [{k: _clean(v) for k, v in row.items() if k != "v1"} for row in table]
    write_atomic(out / "leaderboard.json", json.dumps(clean, indent=1))
    columns = [*V1_COLUMNS, *(c for c in COLUMNS if c not in V1_COLUMNS)] if v1 else COLUMNS
    write_atomic(out / "leaderboard.csv", _csv(clean, columns))
    if v1 is not None:
        write_atomic(out / "breakdown.csv", _csv([_clean(b) for b in v1["breakdowns"]]))
        curves = [{"detector": r["detector"], **p} for r in clean for p in r.get("curve", [])]
        write_atomic(out / "operating_points.csv", _csv([_clean(c) for c in curves]))
        write_atomic(out / "by_sensors.csv", _csv([_clean(e) for e in v1["by_sensors"]]))
        if v1["reactions"]:
            write_atomic(out / "reactions.csv", _csv([_clean(e) for e in v1["reactions"]]))
        summary = {"counts": v1["counts"], "transient_impacts": v1["transient_impacts"]}
        if v1.get("aggregate"):
            write_atomic(out / "aggregate.json", json.dumps(_clean(v1["aggregate"]), indent=1))
        write_atomic(out / "summary.json", json.dumps(_clean(summary), indent=1))
    write_atomic(out / "leaderboard.md", text)
    if plots:
        from bdob_gym.benchmark import plots as plots_mod

        plots_mod.write_all(out, rows, clean)
    return table


def _clean(value):
    """JSON-ready: NaN and inf as None, numpy scalars as Python numbers, recursively."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    return _nan_to_none(value)


COMPACT_V1 = (
    ("rank", "rank"),
    ("detector", "detector"),
    ("detection @10/h", "detection_rate_at_10fah"),
    ("@1/h", "detection_rate_at_1fah"),
    ("delay ms", "delay_ms_median_at_10fah"),
    ("false alarms/h", "false_alarms_per_hour_at_10fah"),
    ("safety score", "safety_score"),
)
COMPACT_V0 = (
    ("rank", "rank"),
    ("detector", "detector"),
    ("det. rate", "detection_rate"),
    ("false alarms/h", "false_alarms_per_hour"),
    ("delay ms", "delay_ms_median"),
    ("safety score v0", "safety_score_v0"),
)


def compact(table: list[dict]) -> str:
    """The headline columns of the leaderboard as an aligned plain-text table that fits a terminal (the
    full tables are ``leaderboard.md``, ``.csv`` and ``.json``)."""
    if not table:
        return "no detector has a scored test episode: nothing to rank"
    v1 = any("detection_rate_at_10fah" in r for r in table)
    resolvable = v1 and all(r.get("resolvable_10fah", True) for r in table)
    columns = COMPACT_V1 if resolvable else COMPACT_V0
    body = []
    for r in table:
        cells = [_fmt(r.get(key)) for _, key in columns]
        if resolvable:  # the ranking column with its interval, the rest as the sample supports them
            cells[2] = _cell(r, "detection_rate_at_10fah")
            cells[3] = _budget_cell(r, "detection_rate_at", "1fah")
            cells[5] = _false_alarm_cell(r, "10fah")
            cells[6] = _harm_cell(r)
        else:
            cells = [
                _cell(r, key) if key == "detection_rate" else c
                for (_, key), c in zip(columns, cells, strict=True)
            ]
        if v1 and r.get("tied_with_above"):
            cells[0] += "="
        body.append(cells)
    widths = [max(len(h), *(len(row[i]) for row in body)) for i, (h, _) in enumerate(columns)]
    lines = ["  ".join(h.ljust(w) for (h, _), w in zip(columns, widths, strict=True)).rstrip()]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in body]
    if resolvable:
        lines += [
            "detection: rate on observable collisions at 10 (and 1) false alarms per hour [95 % interval];",
            "delay and false alarms/h [Garwood 95 %] (count): on the test robots at 10/h;",
            "=: tied with the row above",
        ]
    elif v1:
        hours = table[0].get("free_hours_test") or 0.0
        lines += [
            f"{hours * 3600:.0f} s collision-free on test: false-alarm budgets not resolvable (10/h needs "
            f"{_fmt(table[0].get('needs_hours_10fah'))} h); detection at calibrated thresholds shown, ranked "
            "as in the full table"
        ]
    return "\n".join(lines)


def _verdict(rows: list[dict], v1: dict | None) -> list[str]:
    """Two or three sentences from the table's own figures: which detector, at which budget, on which arm.
    Ties are stated as ties (the paired interval of the difference holds 0); a budget the free time cannot
    resolve is said to be so."""
    if not rows or "detection_rate_at_10fah" not in rows[0]:
        return []
    sensors = rows[0].get("headline_sensors")
    where = f" with `{sensors}` sensors" if sensors else ""
    lead = rows[0]
    if not lead.get("resolvable_10fah", True):
        return [
            f"**No verdict**{where}: {_fmt(lead.get('free_hours_test'))} h of collision-free test motion and "
            f"{_fmt(lead.get('free_hours_val'))} h of validation motion cannot resolve a budget of 10 false "
            f"alarms per hour (it needs {_fmt(lead.get('needs_hours_10fah'))} h on each); the order below is "
            "for orientation only. A suite with more collision-free motion (`standard-v1.1`) answers."
        ]
    # the rows tied with the leader, in order: each tied with the one above it
    group = [lead["detector"]]
    for r in rows[1:]:
        if not r.get("tied_with_above"):
            break
        group.append(r["detector"])
    rate = f"{_fmt(lead.get('detection_rate_at_10fah'))} {_fmt(lead.get('detection_rate_at_10fah_ci'))}"
    fa = f"{_fmt(lead.get('false_alarms_per_hour_at_10fah'))}/h"
    if len(group) == 1:
        first = (
            f"**Which detector**{where}: at a budget of 10 false alarms per hour, `{lead['detector']}` "
            f"detects {rate} of the observable collisions (test false alarms {fa}), ahead of "
            f"`{rows[1]['detector']}` by a paired interval that excludes 0."
            if len(rows) > 1
            else f"**Which detector**{where}: `{lead['detector']}`, {rate} at 10 false alarms per hour."
        )
    else:
        first = (
            f"**Which detector**{where}: at 10 false alarms per hour, "
            + ", ".join(f"`{d}`" for d in group)
            + f" cannot be separated (paired intervals hold 0); `{lead['detector']}` leads with {rate} "
            f"(test false alarms {fa})."
        )
    sentences = [first]
    if lead.get("resolvable_1fah", True) and lead.get("detection_rate_at_1fah") is not None:
        best1 = max(rows, key=lambda r: r.get("detection_rate_at_1fah") or -1.0)
        sentences.append(
            f"At 1 per hour `{best1['detector']}` detects the most, "
            f"{_fmt(best1.get('detection_rate_at_1fah'))} {_fmt(best1.get('detection_rate_at_1fah_ci'))}."
        )
    else:
        sentences.append(
            f"A budget of 1 per hour needs {_fmt(lead.get('needs_hours_1fah'))} h of collision-free motion "
            "on each split, more than this suite has: not reported."
        )
    arms = [b for b in (v1 or {}).get("breakdowns", []) if b["factor"] == "robot"]
    if arms:
        best: dict[str, dict] = {}
        for b in arms:
            if _finite(b["detection_rate"]) and (
                b["level"] not in best or b["detection_rate"] > best[b["level"]]["detection_rate"]
            ):
                best[b["level"]] = b
        others = [
            f"`{d}` on {arm}" for arm, b in sorted(best.items()) if (d := b["detector"]) != lead["detector"]
        ]
        if others:
            sentences.append(
                "Per arm (the breakdown below, point estimates) another detector leads: "
                + ", ".join(others)
                + "."
            )
        else:
            sentences.append(
                f"`{lead['detector']}` also leads on every arm (point estimates, breakdown below)."
            )
    return [" ".join(sentences)]


def _markdown_faults(entries: list[dict]) -> list[str]:
    """The "Sensor faults" section (`scoring.sensor_faults`), one table per faulty preset."""
    lines = [
        "### Sensor faults",
        "",
        "Each faulty preset's detectors as they are and with the shared sensor-fault monitor (`NAME+monitor`,"
        " `bdob_gym.detectors.monitor`), at the 10/h operating point chosen on that preset's validation "
        "robots. flagged: the injected faults (test episodes) the detector reported as sensor faults (95 % "
        "Clopper-Pearson interval), and the median delay to the report; false alarms in fault windows "
        "(unflagged, by fault kind; a window is the fault and 3 s after it); false alarms per hour outside "
        "every fault window (Garwood interval); observable collisions detected when the touch began in a "
        "fault window, and outside one.",
        "",
    ]
    for preset in sorted({e["sensors"] for e in entries}):
        part = [e for e in entries if e["sensors"] == preset]
        kinds = sorted({k for e in part for k in e["flagged_by_kind"]})
        lines += [f"**`{preset}`** ({part[0]['faults']} injected faults in the test episodes)", ""]
        body = []
        for e in part:
            body.append(
                [
                    e["detector"],
                    f"{_fmt(e['scale'])}{'' if e['budget_met'] else ' (not met)'}",
                    f"{e['flagged']}/{e['faults']} {_fmt(e['flagged_share_ci'])}",
                    _fmt(e["flag_delay_ms_median"]),
                    ", ".join(f"{k} {a}/{n}" for k, (a, n) in sorted(e["flagged_by_kind"].items())),
                    ", ".join(f"{k} {e['false_alarms_in_faults'].get(k, 0)}" for k in kinds) or "-",
                    f"{_fmt(e['false_alarms_outside_per_hour'])} "
                    f"{_fmt(e['false_alarms_outside_per_hour_garwood'])} "
                    f"({e['false_alarms_outside']} in {_fmt(e['hours_outside_faults'])} h)",
                    f"{e['detected_during_fault']}/{e['collisions_during_fault']}",
                    f"{e['detected_outside_fault']}/{e['collisions_outside_fault']}",
                ]
            )
        lines += _table_lines(
            [
                "detector",
                "scale @10/h",
                "faults flagged",
                "delay ms",
                "flagged by kind",
                "false alarms in fault windows",
                "false alarms/h outside",
                "detected in a fault",
                "detected outside",
            ],
            body,
        )
        lines.append("")
    return lines
