"""Detectors on real logs: timing from the log, calibration on collision-free stretches, scoring with the
benchmark's matching (`bdob_gym.benchmark.matching`), and the rules that keep a log from fooling it.

- **Timing from the log.** Every detector whose parameters have ``dt_max`` gets
  ``dt_max = DT_MAX_FACTOR x`` the log's median period, unless the user sets it: a 200 Hz logger's
  jitter (steps of 4-10 ms) is then data, not a fault, while a dropped stretch still is. Filter designs
  are checked against that rate at construction; a design that cannot run at it is refused in one line
  naming the rate and the parameter.
- **Calibration** (the paper's protocol, `bdob_gym.detectors.calibrate`) on collision-free logs, or on
  the label-free stretches of labelled logs: rows farther than ``guard_s`` from every labelled row,
  in stretches of at least ``min_stretch_s``. What it can support is stated: T hours with k alarms
  bound the false-alarm rate below an exact Poisson bound (3.0/T per hour at 95 % for k = 0).
- **Scoring.** A fault alarm is never a detection; fault stops, time in fault and time on alarm are
  reported beside the detections. A result with no collision to score, or with every sample in fault,
  is refused with its reason (`ScoreError`), never reported as zeros.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from bdob_gym.benchmark import matching, stats
from bdob_gym.logs.read import Log
from bdob_gym.logs.vendor import NAME as VENDOR
from bdob_gym.logs.vendor import VendorEstimate
from bdob_gym.robots.robot import Robot
from bdob_gym.truth import Contact, Recording

if TYPE_CHECKING:  # the detectors' package loads numba: imported where a detector is built
    from bdob_gym.detectors.base import Detector, StopRule

DT_MAX_FACTOR = 2.5
"""dt_max = DT_MAX_FACTOR x the log's median period: a step of up to 2.5 periods is jitter (a 200 Hz
logger's 4-10 ms), a longer one a lost stretch that the estimator must not integrate across."""
GUARD_S = 1.0
"""Default guard band (s) around every labelled row left out of calibration: the label's own lag and the
recovery of the arm and the filters after a touch (`bdob_gym.benchmark.matching.SETTLE_S`)."""
MIN_STRETCH_S = 0.5
"""Shortest label-free stretch (s) used for calibration."""


STREAM_ROWS = 200_000
"""Logs longer than this (rows) are evaluated in blocks (`stream_evaluate`): the nominal terms of a whole
log in one batch would need about 2.2 kB per row for a 7-joint arm (24 GB for 3 h at 1 kHz)."""
BLOCK_ROWS = 50_000
"""Rows per block of `stream_evaluate` (about 110 MB of nominal terms for a 7-joint arm)."""


class ScoreError(ValueError):
    """A result that cannot be reported (nothing to score, or every sample in fault); the message says
    why and what to do."""


# -- detectors ---------------------------------------------------------------------------------------------
def parse_params(items: Sequence[str], names: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``--detector-param DET.KEY=VALUE`` items as {detector: {key: value}}; VALUE is read as JSON (a
    number, true/false, null, a list), else kept as text."""
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        key, eq, text = item.partition("=")
        name, dot, field = key.rpartition(".")
        if not eq or not dot or not name or not field:
            raise ValueError(
                f"--detector-param {item!r}: expected DETECTOR.PARAMETER=VALUE, e.g. bdob.k_noise=80"
            )
        if name not in names:
            raise ValueError(
                f"--detector-param {item!r}: {name!r} is not among the detectors ({', '.join(names)})"
            )
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            value = text
        if isinstance(value, list):
            value = tuple(value)
        out.setdefault(name, {})[field] = value
    return out


def make_for_log(spec: str, robot: Robot, period_s: float, params: dict[str, Any] | None = None) -> Detector:
    """Detector ``spec`` (a name or ``module:Class``) with ``params`` and its timing from the log (see the
    module docstring); one line naming the rate and the parameter if its design cannot run at it."""
    from bdob_gym import detectors

    params = dict(params or {})
    cls = detectors.detector_class(spec)
    fields = {f.name for f in dataclasses.fields(cls.Params)}
    derived = "dt_max" in fields and "dt_max" not in params
    if derived:
        params["dt_max"] = DT_MAX_FACTOR * period_s
    try:
        return detectors.make(spec, robot, **params)
    except ValueError as exc:
        rate = f"{1 / period_s:.0f} Hz"
        if derived:
            raise ValueError(
                f"detector {spec}: its design cannot run at the log's rate {rate} (dt_max = "
                f"{params['dt_max'] * 1e3:.3g} ms, {DT_MAX_FACTOR:g} periods): {exc}; set another value with "
                f"--detector-param {spec}.PARAMETER=VALUE"
            ) from None
        raise ValueError(f"detector {spec} at the log's rate {rate}: {exc}") from None


def effective_params(det: Detector) -> dict[str, Any]:
    """A detector's parameters as JSON-able data."""
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(det.params).items()}


# -- stretches and contacts --------------------------------------------------------------------------------
def contacts_from_labels(
    t: np.ndarray, contact: np.ndarray | None, interaction: np.ndarray | None
) -> tuple[Contact, ...]:
    """Contact intervals from label columns (force and region unknown in a log)."""
    out = []
    for labels, collision in ((contact, True), (interaction, False)):
        if labels is None:
            continue
        edges = np.diff(np.concatenate([[0], labels.astype(np.int8), [0]]))
        for start, end in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True):
            out.append(
                Contact(
                    "log" if collision else "guide",
                    "unknown",
                    "unknown",
                    float(t[start]),
                    float(t[end]),
                    math.nan,
                    math.nan,
                    collision,
                )
            )
    return tuple(sorted(out, key=lambda c: c.onset))


def free_mask(log: Log, guard_s: float = GUARD_S) -> np.ndarray:
    """Rows farther than ``guard_s`` from every labelled row (all rows of a log without labels)."""
    t = log.recording.t
    labelled = np.zeros(len(t), dtype=bool)
    for labels in (log.contact, log.interaction):
        if labels is not None:
            labelled |= labels
    if not labelled.any():
        return np.ones(len(t), dtype=bool)
    on = t[labelled]
    # distance to the nearest labelled row, by a sorted search
    k = np.searchsorted(on, t)
    before = np.where(k > 0, t - on[np.maximum(k - 1, 0)], np.inf)
    after = np.where(k < len(on), on[np.minimum(k, len(on) - 1)] - t, np.inf)
    return (np.minimum(before, after) > guard_s) & ~labelled


def stretches(log: Log, guard_s: float = GUARD_S, min_s: float = MIN_STRETCH_S) -> list[slice]:
    """The collision-free stretches of ``log``: runs of `free_mask` at least ``min_s`` long."""
    free = free_mask(log, guard_s)
    edges = np.diff(np.concatenate([[0], free.astype(np.int8), [0]]))
    t = log.recording.t
    out = []
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        if t[b - 1] - t[a] >= min_s:
            out.append(slice(int(a), int(b)))
    return out


def part(rec: Recording, s: slice) -> Recording:
    """Rows ``s`` of ``rec``."""
    return Recording(
        t=rec.t[s],
        q=rec.q[s],
        dq=rec.dq[s],
        tau=rec.tau[s],
        tau_cmd=None if rec.tau_cmd is None else rec.tau_cmd[s],
    )


# -- evaluation --------------------------------------------------------------------------------------------
def stream_evaluate(detector: Detector, rec: Recording, block_rows: int | None = None):
    """``detector``'s outputs over ``rec`` computed online, with the nominal terms of one block of rows at
    a time (memory bounded by the block, whatever the log's length); equal to `Detector.evaluate` (online
    equals offline within 1e-9, `bdob_gym.detectors.base`)."""
    from bdob_gym.detectors.base import OfflineResult

    block_rows = BLOCK_ROWS if block_rows is None else block_rows
    T = len(rec)
    signal = np.full((T, detector.channels), np.nan)
    level = np.zeros(T, dtype=np.int8)
    fault = np.full(T, "", dtype=object)
    cmd = rec.tau_cmd
    for a in range(0, T, block_rows):
        b = min(T, a + block_rows)
        terms = detector.nominal.terms_batch(rec.q[a:b], rec.dq[a:b]) if detector.needs_terms else None
        for k in range(a, b):
            at = None if terms is None else terms.at(k - a, rec.q[k], rec.dq[k])
            if k == 0:
                out = detector.reset(rec.t[0], rec.q[0], rec.dq[0], rec.tau[0], terms=at)
            else:
                out = detector.update(
                    rec.t[k], rec.q[k], rec.dq[k], rec.tau[k], None if cmd is None else cmd[k], terms=at
                )
            signal[k], level[k], fault[k] = out.signal, out.level, out.fault or ""
    return OfflineResult(
        signal=signal, threshold=detector.thresholds, level=level, alarm=level == 2, fault=fault
    )


def evaluate(detector: Detector, rec: Recording):
    """`Detector.evaluate`, or `stream_evaluate` for a log longer than `STREAM_ROWS`."""
    return stream_evaluate(detector, rec) if len(rec) > STREAM_ROWS else detector.evaluate(rec)


def peak_signal(detector: Detector, recs: Sequence[Recording]) -> np.ndarray:
    """max |y_i| per channel over the valid samples of ``recs`` (`bdob_gym.detectors.calibration`'s rule:
    samples in fault are left out)."""
    peak = np.zeros(detector.channels)
    for rec in recs:
        result = evaluate(detector, rec)
        valid = result.fault == ""
        if np.any(valid):
            peak = np.maximum(peak, np.max(np.abs(result.signal[valid]), axis=0))
    return peak


# -- calibration -------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Calibrated:
    """One detector's calibration: its thresholds, the collision-free peak and its parameters."""

    spec: str
    thresholds: np.ndarray
    peak: np.ndarray
    params: dict[str, Any]
    overrides: dict[str, Any]
    units: str
    class_path: str


def calibrate_logs(
    specs: Sequence[str],
    robot: Robot,
    logs: Sequence[Log],
    *,
    params: dict[str, dict[str, Any]] | None = None,
    guard_s: float = GUARD_S,
    min_s: float = MIN_STRETCH_S,
    margin: float = 0.25,
) -> tuple[list[Calibrated], dict]:
    """Calibrate every detector of ``specs`` (and ``vendor_estimate`` where named) on the collision-free
    stretches of ``logs``; returns the calibrations and a summary of the data (time, stretches, rows)."""
    params = params or {}
    parts = [(log, s) for log in logs for s in stretches(log, guard_s, min_s)]
    if not parts:
        raise ScoreError(
            f"no collision-free stretch of at least {min_s:g} s farther than {guard_s:g} s from every label "
            f"in {', '.join(str(log.path) for log in logs)}: give collision-free logs, or a smaller --guard-s"
        )
    free_s = float(sum(log.recording.t[s.stop - 1] - log.recording.t[s.start] for log, s in parts))
    summary = {
        "logs": [str(log.path) for log in logs],
        "stretches": len(parts),
        "rows": int(sum(s.stop - s.start for _, s in parts)),
        "free_time_s": free_s,
        "guard_s": guard_s,
        "min_stretch_s": min_s,
        "margin": margin,
        "periods_s": sorted({round(log.period_s, 6) for log in logs}),
    }
    out = []
    for spec in specs:
        if spec == VENDOR:
            missing = [str(log.path) for log in logs if log.tau_vendor is None]
            if missing:
                raise ScoreError(
                    f"vendor_estimate: {missing[0]} carries no vendor estimate (tau_ext columns)"
                )
            peak = np.zeros(robot.dof)
            for log, s in parts:
                peak = np.maximum(peak, np.max(np.abs(log.tau_vendor[s]), axis=0))
            th = np.maximum((1 + margin) * peak, 1e-3)
            out.append(Calibrated(spec, th, peak, {}, {}, "N m", "bdob_gym.logs.vendor:VendorEstimate"))
            continue
        given = params.get(spec, {})
        peak = None
        dets = {}
        for log in logs:
            det = make_for_log(spec, robot, log.period_s, given)
            dets[id(log)] = det
            recs = [part(log.recording, s) for lg, s in parts if lg is log]
            if recs:
                p = peak_signal(det, recs)
                peak = p if peak is None else np.maximum(peak, p)
        if not np.any(peak > 0):
            raise ScoreError(
                f"detector {spec}: every calibration sample is a fault (its signal is never valid); "
                "check the log's rate against its dt_max, or its inputs"
            )
        th = np.maximum((1 + margin) * peak, 1e-3)
        det = next(iter(dets.values()))
        out.append(
            Calibrated(
                spec,
                th,
                peak,
                effective_params(det),
                {k: (list(v) if isinstance(v, tuple) else v) for k, v in given.items()},
                det.units,
                f"{type(det).__module__}:{type(det).__qualname__}",
            )
        )
    return out, summary


# -- scoring -----------------------------------------------------------------------------------------------
def _fmt_interval(low: float, high: float) -> list[float]:
    return [float(low), float(high)]


def score(
    detector: Detector | VendorEstimate,
    log: Log,
    *,
    tolerance_s: float = 0.0,
    name: str | None = None,
) -> dict:
    """The benchmark's open-loop metrics of a calibrated ``detector`` on ``log`` (its labels), with the
    intervals the sample supports: Clopper-Pearson on the detection rate, Garwood on false alarms per hour."""
    rec = log.recording
    contacts = contacts_from_labels(rec.t, log.contact, log.interaction)
    if isinstance(detector, VendorEstimate):
        if log.tau_vendor is None:
            raise ScoreError(f"{log.path}: vendor_estimate needs the vendor's estimate (tau_ext columns)")
        result = detector.evaluate(log.tau_vendor)
    else:
        result = evaluate(detector, rec)
    fault = result.fault != ""
    m = matching.match(rec.t, result.alarm, fault, contacts, tolerance_s=tolerance_s)
    n = len(m.detected)
    hits = int(sum(m.detected))
    delays = [d for d in m.delay_ms if d is not None]
    hours = m.free_time_s / 3600
    return {
        "detector": name or detector.name,
        "collisions": n,
        "detected": hits,
        "fault_stopped": int(sum(m.fault_stopped)),
        "missed": n - hits,
        "detection_rate": hits / n if n else None,
        "detection_rate_ci": _fmt_interval(*stats.clopper_pearson(hits, n)) if n else None,
        "false_alarms": m.false_alarms,
        "free_time_s": m.free_time_s,
        "false_alarms_per_hour": m.false_alarms / hours if hours else None,
        "false_alarms_per_hour_ci": _fmt_interval(*stats.garwood(m.false_alarms, hours)) if hours else None,
        "delay_ms_median": float(np.median(delays)) if delays else None,
        "delay_ms_p95": float(np.percentile(delays, 95)) if delays else None,
        "delays_ms": delays,
        "interaction_stops": m.interaction_stops,
        "fault_stops": m.fault_stops,
        "fault_time_s": m.fault_time_s,
        "alarm_time_s": m.alarm_time_s,
        "duration_s": float(rec.t[-1] - rec.t[0]),
        "thresholds": detector.thresholds.tolist(),
    }


def check_result(row: dict, log: Log) -> None:
    """Refuse a result that cannot be reported: every sample in fault, or no collision and no free time."""
    duration = row["duration_s"]
    if duration > 0 and row["fault_time_s"] >= 0.99 * duration:
        raise ScoreError(
            f"{row['detector']}: {row['fault_time_s']:.1f} of {duration:.1f} s of {log.path} are in fault; "
            "nothing was scored (run with --verbose for the faults, or set dt_max with --detector-param)"
        )


def summarise_faults(detector: Detector | VendorEstimate, log: Log) -> list[tuple[str, int]]:
    """The fault reasons of ``detector`` on ``log`` with their sample counts, most frequent first."""
    result = (
        detector.evaluate(log.tau_vendor)
        if isinstance(detector, VendorEstimate)
        else evaluate(detector, log.recording)
    )
    reasons, counts = np.unique(result.fault[result.fault != ""].astype(str), return_counts=True)
    order = np.argsort(-counts)
    return [(str(reasons[k]), int(counts[k])) for k in order]


def vendor_rows(robot: Robot, given: StopRule | None) -> list[VendorEstimate]:
    """The vendor rows: calibrated (when ``given``) and at Franka's defaults (a 7-joint arm)."""
    out = []
    if given is not None:
        out.append(VendorEstimate(robot.dof, given))
    if robot.dof == 7:
        out.append(VendorEstimate.franka_defaults(robot.dof))
    return out


def pool(rows: list[dict], name: str | None = None) -> dict:
    """Pooled figures of one detector over several logs' `score` rows (counts and times summed, delays
    pooled), with the same exact intervals; ``name`` names the row (default: the first row's)."""
    first = rows[0]
    n = sum(r["collisions"] for r in rows)
    hits = sum(r["detected"] for r in rows)
    free = sum(r["free_time_s"] for r in rows)
    fa = sum(r["false_alarms"] for r in rows)
    delays = [d for r in rows for d in r["delays_ms"]]
    hours = free / 3600
    return {
        "detector": name or first["detector"],
        "logs": len(rows),
        "collisions": n,
        "detected": hits,
        "fault_stopped": sum(r["fault_stopped"] for r in rows),
        "missed": n - hits,
        "detection_rate": hits / n if n else None,
        "detection_rate_ci": list(stats.clopper_pearson(hits, n)) if n else None,
        "false_alarms": fa,
        "free_time_s": free,
        "false_alarms_per_hour": fa / hours if hours else None,
        "false_alarms_per_hour_ci": list(stats.garwood(fa, hours)) if hours else None,
        "delay_ms_median": float(np.median(delays)) if delays else None,
        "delay_ms_p95": float(np.percentile(delays, 95)) if delays else None,
        "interaction_stops": sum(r["interaction_stops"] for r in rows),
        "fault_stops": sum(r["fault_stops"] for r in rows),
        "fault_time_s": sum(r["fault_time_s"] for r in rows),
        "alarm_time_s": sum(r["alarm_time_s"] for r in rows),
        "duration_s": sum(r["duration_s"] for r in rows),
        "thresholds": first["thresholds"],
    }
