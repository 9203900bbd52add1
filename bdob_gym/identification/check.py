"""How well a nominal model explains a collision-free log: the residual of its inverse dynamics.

    r(t) = tau_meas(t) - (M(q) q'' + C(q, q') q' + G(q) + tau_f(q'))

with q'' from the Savitzky-Golay derivative of q' (`bdob_gym.identification.signals`: resampled onto an
even grid at the log's median period, 50 ms window) and the model's inverse dynamics
(`bdob_gym.nominal.NominalModel.inverse_dynamics`: RNEA plus the nominal friction). On a log without
contact, r is the model error plus sensor noise and offsets: what a detector on that model must tolerate.

`check_model` reports the RMS of r per joint; the gravity error at standstill, tau_meas - G(q) (gravity error
plus torque-sensor offset, and the Coulomb term within its zone); and the worst stretch, the 1 s window with
the largest RMS of r on one joint.

Standstill: rows where every |q'| is below ``standstill_dq``, in a run of such rows lasting at least
``standstill_s`` (0.1 s). The duration matters: a point-to-point move passes its turning points below any
speed bound for tens of ms while still accelerating (a quintic leg starts and ends with jerk 60 d / T^3:
around a waypoint between 0.5 rad, 1 s legs the speed stays below 0.01 rad/s for about 50 ms while q''
reaches 0.8 rad/s^2), and M q'' would pass for gravity error; ``standstill_s=0`` takes every slow row.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bdob_gym.identification.signals import SAVGOL_POLYORDER, Rows, prepare
from bdob_gym.nominal import NominalModel
from bdob_gym.robots.robot import Robot
from bdob_gym.truth import Recording

WORST_WINDOW_S = 1.0
"""Length of the stretch `check_model` searches for the largest residual, s."""


@dataclass(frozen=True)
class ModelCheck:
    """The result of `check_model` (N m, s).

    Attributes:
        robot: the robot's name.
        joint_names: joint order of the per-joint tuples.
        rows: rows used (after resampling and dropping half a Savitzky-Golay window at each segment end).
        seconds: time those rows span, s (rows times the sample period).
        sample_period: the median sample period of the logs, s.
        savgol_window: samples in the Savitzky-Golay window that gives q''.
        resampled: whether the logs were resampled onto an even grid (jittered stamps).
        residual_rms: RMS of r per joint.
        standstill_rows: standstill rows (see the module docstring).
        standstill_dq: the speed bound of a standstill, rad/s.
        standstill_s: the shortest standstill, s.
        gravity_error_mean, gravity_error_rms: mean and RMS of tau_meas - G(q) per joint over the
            standstill rows (NaN if there are none).
        worst_start: start time of the worst stretch, s (a time of the log).
        worst_joint: the joint whose residual RMS over that stretch is the largest.
        worst_rms: that RMS.
        worst_seconds: the stretch's length, s (`WORST_WINDOW_S`, or a shorter segment's whole length).
    """

    robot: str
    joint_names: tuple[str, ...]
    rows: int
    seconds: float
    sample_period: float
    savgol_window: int
    resampled: bool
    residual_rms: tuple[float, ...]
    standstill_rows: int
    standstill_dq: float
    standstill_s: float
    gravity_error_mean: tuple[float, ...]
    gravity_error_rms: tuple[float, ...]
    worst_start: float
    worst_joint: str
    worst_rms: float
    worst_seconds: float

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (tuples as lists, NaN as None)."""

        def clean(value: Any) -> Any:
            if isinstance(value, tuple):
                return [clean(v) for v in value]
            if isinstance(value, float) and not math.isfinite(value):
                return None
            return value

        return {name: clean(getattr(self, name)) for name in self.__dataclass_fields__}

    def to_text(self) -> str:
        """A small table for a reader."""
        lines = [
            f"model check of {self.robot}: {self.rows} rows, {self.seconds:.2f} s "
            f"(period {1e3 * self.sample_period:.3g} ms{', resampled' if self.resampled else ''}; "
            f"q'' from a Savitzky-Golay derivative: {self.savgol_window} samples, order {SAVGOL_POLYORDER})",
            f"standstill (all |q'| < {self.standstill_dq:g} rad/s for {self.standstill_s:g} s or longer): "
            f"{self.standstill_rows} rows",
            "",
            f"{'joint':<22} {'residual RMS':>14} {'grav err mean':>14} {'grav err RMS':>14}   (N m)",
        ]
        for j, name in enumerate(self.joint_names):
            lines.append(
                f"{name:<22} {self.residual_rms[j]:>14.4g} {self.gravity_error_mean[j]:>14.4g} "
                f"{self.gravity_error_rms[j]:>14.4g}"
            )
        lines += [
            "",
            f"worst {self.worst_seconds:.3g} s stretch: {self.worst_joint} from t = "
            f"{self.worst_start:.3f} s, residual RMS {self.worst_rms:.4g} N m",
        ]
        return "\n".join(lines)


def inverse_dynamics_rows(nominal: NominalModel, rows: Rows) -> np.ndarray:
    """The model's torque M q'' + C q' + G + tau_f at every row, (T, n) N m."""
    return np.array(
        [nominal.inverse_dynamics(q, dq, ddq) for q, dq, ddq in zip(rows.q, rows.dq, rows.ddq, strict=True)]
    ).reshape(len(rows), nominal.dof)


def gravity_rows(nominal: NominalModel, q: np.ndarray) -> np.ndarray:
    """G(q) at every row of ``q`` (T x n), N m: gravity and the modelled passive torques (joint springs,
    gravity compensation), as the nominal model has them (`NominalModel.gravity`)."""
    out = np.empty_like(q, dtype=float)
    for k, qk in enumerate(q):
        out[k] = nominal.gravity(np.ascontiguousarray(qk))
    return out


def worst_stretch(
    rows: Rows, residual: np.ndarray, window_s: float = WORST_WINDOW_S
) -> tuple[float, int, float, float]:
    """(start time, joint index, RMS, length in s) of the window of ``window_s`` with the largest RMS of
    ``residual`` (T x n) on one joint; windows never span two segments, and a segment shorter than the
    window counts as one window."""
    width = max(1, round(window_s / rows.dt))
    best = (float(rows.t[0]), 0, -1.0, 0.0)
    for seg in np.unique(rows.segment):
        index = np.flatnonzero(rows.segment == seg)
        r2 = residual[index] ** 2
        w = min(width, len(index))
        csum = np.vstack([np.zeros((1, r2.shape[1])), np.cumsum(r2, axis=0)])
        mean = (csum[w:] - csum[:-w]) / w  # (len - w + 1, n): window starting at row i
        i, j = np.unravel_index(int(np.argmax(mean)), mean.shape)
        value = float(np.sqrt(max(mean[i, j], 0.0)))
        if value > best[2]:
            best = (float(rows.t[index[i]]), int(j), value, w * rows.dt)
    return best


def standstill(rows: Rows, standstill_dq: float, standstill_s: float) -> np.ndarray:
    """(T,) bool: rows with every |q'| below ``standstill_dq`` in a run (within one segment) lasting at least
    ``standstill_s``."""
    slow = np.all(np.abs(rows.dq) < standstill_dq, axis=1)
    out = np.zeros(len(rows), dtype=bool)
    shortest = max(1, round(standstill_s / rows.dt))
    edges = np.flatnonzero(np.diff(np.r_[0, slow.astype(int), 0]))  # run k: edges[2k] .. edges[2k+1]
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        for seg in np.unique(rows.segment[start:stop]):
            run = np.arange(start, stop)[rows.segment[start:stop] == seg]
            if len(run) >= shortest:
                out[run] = True
    return out


def check_model(
    robot: Robot,
    recordings: Recording | Sequence[Recording],
    *,
    standstill_dq: float = 0.01,
    standstill_s: float = 0.1,
    nominal: NominalModel | None = None,
) -> ModelCheck:
    """Compare ``robot``'s nominal model (or ``nominal``, e.g. one with a tool or ``armature=False``) with
    collision-free logs; see the module docstring.

    Args:
        robot: the arm the logs come from.
        recordings: one or more collision-free logs (rows with non-finite values are left out).
        standstill_dq: speed below which (on every joint) a row counts as standstill, rad/s.
        standstill_s: the shortest run of such rows that counts, s (0: every slow row).
        nominal: the model to check; default ``NominalModel(robot)``.
    """
    if not (math.isfinite(standstill_dq) and standstill_dq > 0):
        raise ValueError(f"standstill_dq must be a positive speed (rad/s), got {standstill_dq!r}")
    if not (math.isfinite(standstill_s) and standstill_s >= 0):
        raise ValueError(f"standstill_s must be a non-negative time (s), got {standstill_s!r}")
    nominal = NominalModel(robot) if nominal is None else nominal
    rows = prepare(recordings)
    if rows.q.shape[1] != robot.dof:
        raise ValueError(f"the logs have {rows.q.shape[1]} joints, robot {robot.name!r} has {robot.dof}")
    residual = rows.tau - inverse_dynamics_rows(nominal, rows)
    still = standstill(rows, standstill_dq, standstill_s)
    n = robot.dof
    if np.any(still):
        gravity_error = rows.tau[still] - gravity_rows(nominal, rows.q[still])
        g_mean = tuple(float(v) for v in gravity_error.mean(axis=0))
        g_rms = tuple(float(v) for v in np.sqrt(np.mean(gravity_error**2, axis=0)))
    else:
        g_mean = g_rms = (math.nan,) * n
    start, joint, value, seconds = worst_stretch(rows, residual)
    return ModelCheck(
        robot=robot.name,
        joint_names=robot.joint_names,
        rows=len(rows),
        seconds=len(rows) * rows.dt,
        sample_period=rows.dt,
        savgol_window=rows.window,
        resampled=rows.resampled,
        residual_rms=tuple(float(v) for v in np.sqrt(np.mean(residual**2, axis=0))),
        standstill_rows=int(still.sum()),
        standstill_dq=float(standstill_dq),
        standstill_s=float(standstill_s),
        gravity_error_mean=g_mean,
        gravity_error_rms=g_rms,
        worst_start=start,
        worst_joint=robot.joint_names[joint],
        worst_rms=value,
        worst_seconds=seconds,
    )
