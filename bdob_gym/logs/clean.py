"""A log's time line as real loggers write it: repeated rows, stamps out of order, jitter, gaps.

- An **exact repeat** (a row whose time stamp and every read value equal the previous row's, as loggers
  that poll a buffer write) is dropped and counted. A repeated stamp with other values is refused,
  naming both rows: which of the two is the sample cannot be known.
- **Out-of-order stamps** are refused unless ``sort`` is asked for; then rows are sorted by time (a
  stable sort) and the number of rows moved is reported.
- The **period** is the median step; it must lie among plausible control periods (`CONTROL_DT_S`), and
  a log in ms or us is named as such. Jitter is reported (the 1st and 99th percentile steps).
- A **gap** longer than ``max_gap_s`` is refused: a gap is not collision-free time.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bdob_gym.logs.errors import LogError

MAX_GAP_S = 0.1
"""Longest step of ``t`` (s) accepted inside one log; a longer one is refused (split the log there)."""
CONTROL_DT_S = (1e-4, 2e-2)
"""Plausible control periods, s (10 kHz down to 50 Hz): the median step of ``t`` must lie inside."""
_UNITS = (("milliseconds", 1e3), ("microseconds", 1e6))


@dataclass(frozen=True)
class TimeLine:
    """What cleaning found and did: rows kept, exact repeats dropped, rows moved by sorting, and the
    sample period (median step, s) with its 1st and 99th percentiles and the largest step."""

    rows: int
    repeats_dropped: int
    rows_moved: int
    period_s: float
    period_p01_s: float
    period_p99_s: float
    max_step_s: float
    duration_s: float

    def to_dict(self) -> dict:
        return dict(self.__dict__)

    def describe(self) -> str:
        rate = 1.0 / self.period_s
        parts = [
            f"{self.rows} rows, {self.duration_s:.1f} s at {rate:.0f} Hz "
            f"(steps {self.period_p01_s * 1e3:.1f}-{self.period_p99_s * 1e3:.1f} ms, 1st-99th percentile; "
            f"largest {self.max_step_s * 1e3:.1f} ms)"
        ]
        if self.repeats_dropped:
            parts.append(f"{self.repeats_dropped} exact repeated rows dropped")
        if self.rows_moved:
            parts.append(f"{self.rows_moved} rows moved by --sort")
        return "; ".join(parts)


def order(path: Path, t: np.ndarray, lines: np.ndarray, sort: bool) -> tuple[np.ndarray, int]:
    """The row order: as written, or sorted by time with ``sort`` (stable); and how many rows moved."""
    if not np.all(np.isfinite(t)):
        r = int(np.flatnonzero(~np.isfinite(t))[0])
        raise LogError(f"{path}: row {lines[r]}, column t: {t[r]} is not a finite number")
    back = np.flatnonzero(np.diff(t) < 0)
    if not len(back):
        return np.arange(len(t)), 0
    if not sort:
        r = int(back[0]) + 1
        raise LogError(
            f"{path}: column t does not increase at row {lines[r]} ({t[r]:.9g} after {t[r - 1]:.9g}); "
            f"{len(back)} stamp(s) go back: pass --sort to sort the rows by time"
        )
    perm = np.argsort(t, kind="stable")
    # rows that sorting moved: those behind the largest stamp before them
    moved = int(np.sum(t < np.maximum.accumulate(t)))
    return perm, moved


def drop_repeats(
    path: Path, t: np.ndarray, data: np.ndarray, lines: np.ndarray, names: list[str]
) -> np.ndarray:
    """Mask of rows to keep: exact repeats of the previous row are dropped; a repeated stamp with other
    values is refused, naming the rows and the first differing column."""
    same = np.flatnonzero(np.diff(t) == 0) + 1
    keep = np.ones(len(t), dtype=bool)
    for r in same:
        differ = np.flatnonzero(data[r] != data[r - 1])
        if len(differ):
            c = names[int(differ[0])]
            raise LogError(
                f"{path}: row {lines[r]} repeats the time stamp of row {lines[r - 1]} (t = {t[r]:.9g}) with "
                f"another {c} ({data[r, differ[0]]:.9g} against {data[r - 1, differ[0]]:.9g}); which row is "
                "the sample cannot be told: fix the logger or drop one"
            )
        keep[r] = False
    return keep


def check_time(path: Path, t: np.ndarray, lines: np.ndarray, max_gap_s: float) -> tuple[float, np.ndarray]:
    """The median period (s) and the steps, after refusing implausible periods and gaps."""
    if len(t) < 3:
        raise LogError(f"{path}: needs at least 3 rows, has {len(t)}")
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if len(bad):
        raise LogError(f"{path}: column t does not increase at row {lines[bad[0] + 1]}")
    median = float(np.median(dt))
    low, high = CONTROL_DT_S
    if not low <= median <= high:
        for unit, scale in _UNITS:
            if low * scale <= median <= high * scale:
                raise LogError(
                    f"{path}: column t steps by {median:g} (median), which looks like {unit}: "
                    f"t must be in seconds (divide it by {scale:g}, or set time.unit in a column map)"
                )
        raise LogError(
            f"{path}: column t steps by {median:g} s (median), outside plausible control periods "
            f"{low * 1e3:g}-{high * 1e3:g} ms; t must be in seconds"
        )
    gap = np.flatnonzero(dt > max_gap_s)
    if len(gap):
        r = gap[0]
        raise LogError(
            f"{path}: column t jumps by {dt[r]:g} s at row {lines[r + 1]} (gap limit {max_gap_s:g} s); a gap "
            "is not collision-free time: split the log there and score the parts"
        )
    return median, dt


def time_line(t: np.ndarray, dt: np.ndarray, period: float, repeats: int, moved: int) -> TimeLine:
    return TimeLine(
        rows=len(t),
        repeats_dropped=repeats,
        rows_moved=moved,
        period_s=period,
        period_p01_s=float(np.percentile(dt, 1)),
        period_p99_s=float(np.percentile(dt, 99)),
        max_step_s=float(dt.max()),
        duration_s=float(t[-1] - t[0]),
    )
