"""Bring your own log: a real robot's time, q, q', joint torque (and optional contact labels), scored with
the benchmark's metrics.

Format (CSV, or Parquet with pandas and pyarrow installed), one row per control step, SI units:

    t, q1..qn, dq1..dqn, tau1..taun [, tau_cmd1..tau_cmdn] [, contact] [, interaction]

``contact`` is 1 while a collision touches the arm (0 otherwise); ``interaction`` is 1 during an intended
(guiding) contact. Thresholds come from ``--thresholds`` (JSON: detector -> list of n values, or the file
that ``score --out`` wrote) or, without it, are calibrated (the paper's protocol) on the rows before the
first labelled contact.

A log is refused, with one line naming the column and row, when a value is not a finite number, ``t`` does
not increase, the median step of ``t`` lies outside plausible control periods (0.1-20 ms; a log in ms or
us is named as such), ``t`` jumps by more than ``max_gap_s`` (0.1 s by default: a gap is not collision-free
time, so split the log there and score the parts), or its joint count differs from the robot's.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from bdob_gym.benchmark import matching
from bdob_gym.truth import Contact, Recording

MAX_GAP_S = 0.1
"""Longest step of ``t`` (s) accepted inside one log; a longer one is refused (split the log there)."""
CONTROL_DT_S = (1e-4, 2e-2)
"""Plausible control periods, s (10 kHz down to 50 Hz): the median step of ``t`` must lie inside."""
_UNITS = (("milliseconds", 1e3), ("microseconds", 1e6))


class LogError(ValueError):
    """A malformed log; the message names the file, the column or the row."""


def _read_header(path: Path) -> list[str]:
    with open(path, newline="") as f:
        try:
            return [h.strip() for h in next(csv.reader(f))]
        except StopIteration:
            raise LogError(f"{path}: the file is empty") from None


def _locate_bad_field(path: Path, header: list[str], columns: list[str]) -> None:
    """Raise the `LogError` naming the first row that the fast parser refused (the slow, exact scan)."""
    index = [header.index(c) for c in columns]
    with open(path, newline="") as f:
        reader = csv.reader(f)
        next(reader)
        for number, row in enumerate(reader, 2):
            if not row:
                continue
            if len(row) != len(header):
                raise LogError(f"{path}: row {number} has {len(row)} fields, the header {len(header)}")
            for c, i in zip(columns, index, strict=True):
                try:
                    float(row[i])
                except ValueError:
                    raise LogError(f"{path}: row {number}, column {c}: {row[i]!r} is not a number") from None


def _read_csv(path: Path, header: list[str], columns: list[str]) -> np.ndarray:
    # numpy's C parser: a 10^6-row panda log in seconds, one float64 array (the csv module took 20-40 s, 3 GB)
    try:
        data = np.loadtxt(
            path,
            delimiter=",",
            skiprows=1,
            usecols=[header.index(c) for c in columns],
            ndmin=2,
            comments=None,
            quotechar='"',
        )
    except ValueError as exc:
        _locate_bad_field(path, header, columns)
        raise LogError(f"{path}: {exc}") from None
    return data


def _read_parquet(path: Path) -> tuple[list[str], object]:
    try:
        import pandas as pd
    except ImportError:
        raise LogError(
            f"{path}: reading Parquet needs pandas and pyarrow: pip install pandas pyarrow"
        ) from None
    try:
        frame = pd.read_parquet(path)
    except ImportError:
        raise LogError(f"{path}: reading Parquet needs pyarrow: pip install pyarrow") from None
    return [str(c) for c in frame.columns], frame


def _parquet_data(path: Path, frame, columns: list[str]) -> np.ndarray:
    import pandas as pd

    frame = frame[columns]
    for c in columns:
        values = pd.to_numeric(frame[c], errors="coerce")
        bad = np.flatnonzero(values.isna().to_numpy() & frame[c].notna().to_numpy())
        if len(bad):
            value = frame[c].iloc[bad[0]]
            raise LogError(f"{path}: row {bad[0] + 2}, column {c}: {value!r} is not a number")
    return frame.to_numpy(dtype=float)


def _joint_count(header: list[str]) -> int:
    """The number of joints a header holds: the run q1, q2, ... without a gap."""
    n = 0
    while f"q{n + 1}" in header:
        n += 1
    return n


def _check_time(path: Path, t: np.ndarray, max_gap_s: float) -> None:
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if len(bad):
        raise LogError(f"{path}: column t does not increase at row {bad[0] + 3}")
    median = float(np.median(dt))
    low, high = CONTROL_DT_S
    if not low <= median <= high:
        for unit, scale in _UNITS:
            if low * scale <= median <= high * scale:
                raise LogError(
                    f"{path}: column t steps by {median:g} (median), which looks like {unit}: "
                    f"t must be in seconds (divide it by {scale:g})"
                )
        raise LogError(
            f"{path}: column t steps by {median:g} s (median), outside plausible control periods "
            f"{low * 1e3:g}-{high * 1e3:g} ms; t must be in seconds"
        )
    gap = np.flatnonzero(dt > max_gap_s)
    if len(gap):
        r = gap[0]
        raise LogError(
            f"{path}: column t jumps by {dt[r]:g} s at row {r + 3} (gap limit {max_gap_s:g} s); a gap is not "
            "collision-free time: split the log there and score the parts"
        )


def read_log(
    path: str | Path, dof: int, *, max_gap_s: float = MAX_GAP_S
) -> tuple[Recording, np.ndarray | None, np.ndarray | None]:
    """Parse a log into a `Recording` and the optional ``contact`` and ``interaction`` label columns.

    Raises `LogError` (one line naming the file, column and row) for the logs the module docstring lists.
    """
    path = Path(path)
    if not path.is_file():
        raise LogError(f"log file {str(path)!r} does not exist")
    parquet = path.suffix.lower() in (".parquet", ".pq")
    if parquet:
        header, frame = _read_parquet(path)
    else:
        header = _read_header(path)
    joints = _joint_count(header)
    if joints and joints != dof:
        raise LogError(
            f"{path}: the log has {joints} joints (q1..q{joints}), the robot {dof}: "
            "pass the --robot the log was recorded on"
        )
    required = ["t"] + [f"{name}{i}" for name in ("q", "dq", "tau") for i in range(1, dof + 1)]
    missing = [c for c in required if c not in header]
    if missing:
        raise LogError(
            f"{path}: missing column(s) {', '.join(missing)} (a {dof}-joint robot needs {required})"
        )
    optional = [f"tau_cmd{i}" for i in range(1, dof + 1)]
    columns = (
        required
        + [c for c in optional if c in header]
        + [c for c in ("contact", "interaction") if c in header]
    )
    data = _parquet_data(path, frame, columns) if parquet else _read_csv(path, header, columns)
    if len(data) < 3:
        raise LogError(f"{path}: needs at least 3 rows, has {len(data)}")
    finite = np.isfinite(data)
    if not finite.all():
        r, j = np.argwhere(~finite)[0]
        raise LogError(f"{path}: row {r + 2}, column {columns[j]}: {data[r, j]} is not a finite number")
    col = {c: j for j, c in enumerate(columns)}
    t = data[:, col["t"]]
    _check_time(path, t, max_gap_s)

    def block(name: str) -> np.ndarray:
        return data[:, [col[f"{name}{i}"] for i in range(1, dof + 1)]]

    rec = Recording(
        t=t,
        q=block("q"),
        dq=block("dq"),
        tau=block("tau"),
        tau_cmd=block("tau_cmd") if "tau_cmd1" in col else None,
    )
    contact = data[:, col["contact"]] > 0.5 if "contact" in col else None
    interaction = data[:, col["interaction"]] > 0.5 if "interaction" in col else None
    return rec, contact, interaction


def read_thresholds(path: str | Path, dof: int) -> dict[str, np.ndarray]:
    """Per-joint thresholds by detector from a JSON file: an object ``{detector: [n values]}``, or the list
    of results that ``bdob-gym score --out`` writes (its ``thresholds`` are used as they are)."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"thresholds file {str(path)!r} does not exist")
    try:
        given = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise LogError(f"{path}: not JSON ({exc})") from None
    if isinstance(given, list):
        keys = {"detector", "thresholds"}
        if not given or not all(isinstance(r, dict) and keys <= r.keys() for r in given):
            raise LogError(
                f"{path}: a JSON list that is not the results of bdob-gym score --out; thresholds are an "
                'object {"detector": [one value per joint]}'
            )
        given = {r["detector"]: r["thresholds"] for r in given}
    if not isinstance(given, dict) or not given:
        raise LogError(f'{path}: thresholds must be a JSON object {{"detector": [one value per joint]}}')
    out = {}
    for name, values in given.items():
        try:
            array = np.array(values, dtype=float)
        except (TypeError, ValueError):
            array = np.array([])
        if array.shape != (dof,) or not np.all(np.isfinite(array)) or np.any(array <= 0):
            raise LogError(f"{path}: {name!r} needs {dof} positive finite thresholds, got {values!r}")
        out[str(name)] = array
    return out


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


def score_log(detector, rec: Recording, contacts: tuple[Contact, ...]) -> dict:
    """The benchmark's open-loop metrics of ``detector`` (thresholds set) on a log."""
    result = detector.evaluate(rec)
    m = matching.match(rec.t, result.alarm, result.fault != "", contacts)
    delays = [d for d in m.delay_ms if d is not None]
    hours = m.free_time_s / 3600
    return {
        "detector": detector.name,
        "collisions": len(m.detected),
        "detected": int(sum(m.detected)),
        "missed": len(m.detected) - int(sum(m.detected)),
        "detection_rate": sum(m.detected) / len(m.detected) if m.detected else None,
        "false_alarms": m.false_alarms,
        "false_alarms_per_hour": m.false_alarms / hours if hours else None,
        "delay_ms_median": float(np.median(delays)) if delays else None,
        "delay_ms_p95": float(np.percentile(delays, 95)) if delays else None,
        "interaction_stops": m.interaction_stops,
        "fault_stops": m.fault_stops,
        "thresholds": detector.thresholds.tolist(),
    }
