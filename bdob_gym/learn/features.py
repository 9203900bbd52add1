"""Per-joint input features of the learned detectors, from what a detector sees (signals, the nominal model
and the ROB residual), in an offline (whole-array) form and an online (compiled, per-sample) form that give
the same numbers.

For joint i at sample k (``s_i = 0.1 tau_max,i`` N m and ``v_i = dq_max,i`` rad/s, from the catalogue, so
that arms of every size give features of the same order):

    f0 = r_i / s_i                                    ROB momentum residual (De Luca & Mattone, ICRA 2005)
    f1 = (r_i - LP(r_i)) / s_i                        the residual above its slow trend, LP = K / (s + K)
    f2 = (tau_i - tau_cmd,i) / s_i                    measured minus commanded torque
    f3 = (tau_cmd,i - C q'_i - G_i - tau_f,i) / s_i   commanded minus the nominal non-inertial torque
    f4 = q'_i / v_i                                   joint speed
    f5 = max_j |q'_j| / v_j                           the arm's speed (the same for every joint)

with K = K_slow. Heo et al. (CollisionNet, RA-L 2019) feed joint signals and model torques; Park et al.
(RA-L 2021) the momentum residual; f1 plays the role of the band-pass of BdDOB (Jung et al. 2014): a slow
model error is removed, a collision transient passes. The detectors never see the desired trajectory, so
the commanded torque minus the nominal torque stands in for the tracking error. Without a commanded torque
(and at the first sample of a segment, which a detector receives without one) tau_cmd = tau.

Features are then standardised with the training set's mean and standard deviation (per feature, pooled
over joints and robots), which the model file holds.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

FEATURES = ("residual", "residual_fast", "tau_minus_cmd", "cmd_minus_nominal", "dq", "arm_speed")
N_FEATURES = len(FEATURES)
TORQUE_SCALE = 0.1
"""Torque features are divided by this fraction of the joint's torque limit ``tau_max``."""
K_SLOW = 2.0
"""Corner of the slow trend LP removed from the residual in f1, rad/s (a 0.5 s time constant)."""


def scales(tau_max: np.ndarray, dq_max: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """1 / s_i (1 / N m) and 1 / v_i (s / rad) per joint."""
    inv_torque = 1.0 / (TORQUE_SCALE * np.asarray(tau_max, dtype=float))
    inv_speed = 1.0 / np.asarray(dq_max, dtype=float)
    return np.ascontiguousarray(inv_torque), np.ascontiguousarray(inv_speed)


def offline(
    r: np.ndarray,
    tau: np.ndarray,
    tau_cmd: np.ndarray | None,
    G: np.ndarray,
    Cdq: np.ndarray,
    friction: np.ndarray,
    dq: np.ndarray,
    dt: float,
    inv_torque: np.ndarray,
    inv_speed: np.ndarray,
) -> np.ndarray:
    """Raw features (T, n, F) of one valid, uniformly sampled segment (row 0: its first sample)."""
    cmd = tau.copy() if tau_cmd is None else tau_cmd.copy()
    cmd[0] = tau[0]  # a detector gets its first sample without a commanded torque
    out = np.empty((*r.shape, N_FEATURES))
    out[..., 0] = r * inv_torque
    out[..., 1] = (r - slow_trend(r, dt)) * inv_torque
    out[..., 2] = (tau - cmd) * inv_torque
    out[..., 3] = (cmd - Cdq - G - friction) * inv_torque
    out[..., 4] = dq * inv_speed
    out[..., 5] = np.max(np.abs(dq) * inv_speed, axis=1, keepdims=True)
    return out


@njit(cache=True)
def _slow_trend_kernel(r, a, y):  # pragma: no cover - compiled
    for i in range(r.shape[1]):
        y[0, i] = r[0, i]
    for k in range(1, r.shape[0]):
        for i in range(r.shape[1]):
            y[k, i] = a * y[k - 1, i] + (1.0 - a) * r[k, i]


def slow_trend(r: np.ndarray, dt: float) -> np.ndarray:
    """LP(r) over a uniformly sampled segment (rows), starting in steady state at r[0]:
    y_k = a y_{k-1} + (1 - a) r_k, a = exp(-K_slow dt) (zero-order-hold equivalent)."""
    y = np.empty_like(r)
    _slow_trend_kernel(np.ascontiguousarray(r), math.exp(-K_SLOW * dt), y)
    return y


@njit(cache=True)
def online(
    r, slow, tau, cmd, g, cdq, fr, dq, dt, inv_torque, inv_speed, mean, inv_std, out
):  # pragma: no cover
    """One sample's standardised features into ``out`` (n, F); updates the slow trend ``slow`` in place
    (``dt`` <= 0: the first sample, the trend starts at r)."""
    n = r.shape[0]
    a = math.exp(-K_SLOW * dt) if dt > 0.0 else 0.0
    speed = 0.0
    for i in range(n):
        s = abs(dq[i]) * inv_speed[i]
        if s > speed:
            speed = s
    for i in range(n):
        if dt > 0.0:
            slow[i] = a * slow[i] + (1.0 - a) * r[i]
        else:
            slow[i] = r[i]
        raw0 = r[i] * inv_torque[i]
        raw1 = (r[i] - slow[i]) * inv_torque[i]
        raw2 = (tau[i] - cmd[i]) * inv_torque[i]
        raw3 = (cmd[i] - cdq[i] - g[i] - fr[i]) * inv_torque[i]
        raw4 = dq[i] * inv_speed[i]
        out[i, 0] = (raw0 - mean[0]) * inv_std[0]
        out[i, 1] = (raw1 - mean[1]) * inv_std[1]
        out[i, 2] = (raw2 - mean[2]) * inv_std[2]
        out[i, 3] = (raw3 - mean[3]) * inv_std[3]
        out[i, 4] = (raw4 - mean[4]) * inv_std[4]
        out[i, 5] = (speed - mean[5]) * inv_std[5]


def standardise(raw: np.ndarray, mean: np.ndarray, inv_std: np.ndarray) -> np.ndarray:
    """(raw - mean) / std per feature (the last axis), as the online kernel computes it."""
    return (raw - mean) * inv_std
