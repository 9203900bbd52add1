"""From a log to the rows a model is fitted on: (q, q', q'', tau) at evenly spaced samples.

A log (`bdob_gym.truth.Recording`) may be sampled at 100 Hz - 1 kHz with jittered stamps, may hold
non-finite rows (sensor faults) and gaps. `prepare` splits it into segments of finite, gap-free rows,
**resamples** each segment onto an even grid at the log's median sample period (linear interpolation of
every channel at ``t0 + k dt``; jittered stamps make the samples uneven, and a Savitzky-Golay filter assumes
even spacing), and estimates the joint acceleration as the first derivative of a Savitzky-Golay fit to q'
(Savitzky & Golay 1964; ``scipy.signal.savgol_filter(dq, window, polyorder=3, deriv=1, delta=dt)``).

Window: the odd number of samples closest to `SAVGOL_WINDOW_S` (50 ms) at the median period, at least
`SAVGOL_MIN_SAMPLES`: 51 samples at 1 kHz, 7 at 100 Hz. A cubic over 50 ms follows the accelerations of
quintic point-to-point moves of 1 s or longer to well below 1 % and averages out the per-sample steps of a
zero-order-hold torque. Half a window at each end of a segment is dropped (the fit is one-sided there).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter

from bdob_gym.truth import Recording

SAVGOL_WINDOW_S = 0.05
"""Length of the Savitzky-Golay window that differentiates q' into q'', s."""
SAVGOL_MIN_SAMPLES = 7
"""Fewest samples in that window (a cubic needs at least 5; 7 leaves it some smoothing at 100 Hz)."""
SAVGOL_POLYORDER = 3
GAP_FACTOR = 5.0
"""A step between stamps larger than this many median periods is a gap: the log is split there."""
RESAMPLE_JITTER = 1e-3
"""Stamps that deviate from the even grid by less than this fraction of the period are used as they are."""


@dataclass(frozen=True)
class Rows:
    """Evenly spaced rows of one or more logs, ready for a model (SI units).

    Attributes:
        t: (T,) sample times, s (each segment on its own even grid).
        q, dq, ddq, tau: (T, n) joint positions (rad), speeds (rad/s), accelerations (rad/s^2, from the
            Savitzky-Golay derivative) and measured torques (N m).
        segment: (T,) index of the segment each row belongs to (a segment never spans a gap or a fault).
        dt: the even sample period, s (the median period of the logs).
        window: the Savitzky-Golay window, samples.
        resampled: whether any segment was resampled onto the even grid.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    segment: np.ndarray
    dt: float
    window: int
    resampled: bool

    def __len__(self) -> int:
        return len(self.t)

    def take(self, index: np.ndarray) -> Rows:
        """The rows at ``index`` (a boolean mask or integer indices)."""
        return Rows(
            t=self.t[index],
            q=self.q[index],
            dq=self.dq[index],
            ddq=self.ddq[index],
            tau=self.tau[index],
            segment=self.segment[index],
            dt=self.dt,
            window=self.window,
            resampled=self.resampled,
        )


def median_period(recordings: Sequence[Recording]) -> float:
    """The median step between consecutive stamps over all ``recordings``, s."""
    steps = np.concatenate([np.diff(r.t) for r in recordings if len(r) > 1] or [np.zeros(0)])
    steps = steps[np.isfinite(steps) & (steps > 0)]
    if not len(steps):
        raise ValueError("the logs hold no two increasing time stamps: no sample period")
    return float(np.median(steps))


def savgol_window(dt: float) -> int:
    """The odd window length (samples) closest to `SAVGOL_WINDOW_S` at period ``dt``, at least
    `SAVGOL_MIN_SAMPLES`."""
    k = round(SAVGOL_WINDOW_S / dt)
    k += 1 - k % 2
    return max(k, SAVGOL_MIN_SAMPLES)


def _segments(rec: Recording, dt: float) -> list[np.ndarray]:
    """Index runs of ``rec`` with finite q, q', tau and t and no gap wider than `GAP_FACTOR` periods."""
    finite = (
        np.isfinite(rec.t)
        & np.all(np.isfinite(rec.q), axis=1)
        & np.all(np.isfinite(rec.dq), axis=1)
        & np.all(np.isfinite(rec.tau), axis=1)
    )
    breaks = np.zeros(len(rec), dtype=bool)
    breaks[1:] = ~((np.diff(rec.t) > 0) & (np.diff(rec.t) <= GAP_FACTOR * dt))
    runs, start = [], None
    for k in range(len(rec)):
        if not finite[k] or (breaks[k] and start is not None):
            if start is not None:
                runs.append(np.arange(start, k))
            start = k if finite[k] else None
        elif start is None:
            start = k
    if start is not None:
        runs.append(np.arange(start, len(rec)))
    return runs


def prepare(recordings: Recording | Sequence[Recording]) -> Rows:
    """The rows of ``recordings`` on even grids with q'' (see the module docstring).

    Raises ValueError if no segment is longer than one Savitzky-Golay window."""
    recs = [recordings] if isinstance(recordings, Recording) else list(recordings)
    if not recs:
        raise ValueError("no recordings given")
    n = recs[0].q.shape[1]
    if any(r.q.shape[1] != n for r in recs):
        raise ValueError("the recordings have different numbers of joints")
    dt = median_period(recs)
    window = savgol_window(dt)
    half = window // 2
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "q", "dq", "ddq", "tau", "segment")}
    resampled = False
    segment = 0
    for rec in recs:
        for run in _segments(rec, dt):
            t = rec.t[run]
            count = int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1
            if count < 2 * window:
                continue  # too short: fewer than a window of rows would be left after the edges
            grid = t[0] + dt * np.arange(count)
            if len(t) == count and np.max(np.abs(t - grid)) <= RESAMPLE_JITTER * dt:
                q, dq, tau = rec.q[run], rec.dq[run], rec.tau[run]
                grid = t
            else:
                resampled = True
                q, dq, tau = (
                    np.column_stack([np.interp(grid, t, x[run, j]) for j in range(n)])
                    for x in (rec.q, rec.dq, rec.tau)
                )
            ddq = savgol_filter(dq, window, SAVGOL_POLYORDER, deriv=1, delta=dt, axis=0)
            keep = slice(half, count - half)
            for key, value in (("t", grid), ("q", q), ("dq", dq), ("ddq", ddq), ("tau", tau)):
                parts[key].append(np.asarray(value)[keep])
            parts["segment"].append(np.full(count - 2 * half, segment))
            segment += 1
    if not parts["t"]:
        raise ValueError(
            f"no stretch of finite, gap-free samples holds {2 * window} samples "
            f"({2 * window * dt:.3g} s at the median period {dt:.3g} s)"
        )
    return Rows(
        t=np.concatenate(parts["t"]),
        q=np.concatenate(parts["q"]),
        dq=np.concatenate(parts["dq"]),
        ddq=np.concatenate(parts["ddq"]),
        tau=np.concatenate(parts["tau"]),
        segment=np.concatenate(parts["segment"]),
        dt=dt,
        window=window,
        resampled=resampled,
    )
