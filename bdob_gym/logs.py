"""Bring your own log: a real robot's time, q, q', joint torque (and optional contact labels), scored with
the benchmark's metrics.

Format (CSV, or Parquet with pandas and pyarrow installed), one row per control step, SI units:

    t, q1..qn, dq1..dqn, tau1..taun [, tau_cmd1..tau_cmdn] [, contact] [, interaction]

``contact`` is 1 while a collision touches the arm (0 otherwise); ``interaction`` is 1 during an intended
(guiding) contact. Thresholds come from ``--thresholds`` (JSON: detector -> list of n values) or, without
it, are calibrated (the paper's protocol) on the rows before the first labelled contact.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from bdob_gym.benchmark import matching
from bdob_gym.benchmark.episodes import Contact
from bdob_gym.detectors.base import Recording


class LogError(ValueError):
    """A malformed log; the message names the file, the column or the row."""


def read_log(path: str | Path, dof: int) -> tuple[Recording, np.ndarray | None, np.ndarray | None]:
    """Parse a log into a `Recording` and the optional ``contact`` and ``interaction`` label columns."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"log file {str(path)!r} does not exist")
    if path.suffix.lower() in (".parquet", ".pq"):
        try:
            import pandas as pd
        except ImportError as exc:
            raise LogError("reading Parquet needs pandas and pyarrow: pip install pandas pyarrow") from exc
        frame = pd.read_parquet(path)
        header = [str(c) for c in frame.columns]
        rows = frame.to_numpy(dtype=object).tolist()
    else:
        with open(path, newline="") as f:
            reader = csv.reader(f)
            try:
                header = [h.strip() for h in next(reader)]
            except StopIteration:
                raise LogError(f"{path}: the file is empty") from None
            rows = list(reader)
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
    index = {c: header.index(c) for c in columns}
    data = np.empty((len(rows), len(columns)))
    for r, row in enumerate(rows):
        if len(row) != len(header):
            raise LogError(f"{path}: row {r + 2} has {len(row)} fields, the header {len(header)}")
        for j, c in enumerate(columns):
            try:
                data[r, j] = float(row[index[c]])
            except (TypeError, ValueError):
                raise LogError(
                    f"{path}: row {r + 2}, column {c}: {row[index[c]]!r} is not a number"
                ) from None
    if len(data) < 3:
        raise LogError(f"{path}: needs at least 3 rows, has {len(data)}")
    col = {c: j for j, c in enumerate(columns)}
    t = data[:, col["t"]]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if len(bad):
        raise LogError(f"{path}: column t does not increase at row {bad[0] + 3}")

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
