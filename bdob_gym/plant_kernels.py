"""Compiled per-step work of the simulation (numba): the smooth Coulomb friction at the substep midpoint,
the quintic point-to-point reference, the computed-torque law (the same arithmetic as the numpy forms
they replace) and a finiteness check."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def coulomb_midpoint(qvel, qacc, acc_factor, v_eps, neg_coulomb, applied):  # pragma: no cover - compiled
    """applied = -F_c tanh((q' + acc_factor v_eps q'') / v_eps), in place (acc_factor = h/(2 v_eps) or 0)."""
    for i in range(qvel.shape[0]):
        applied[i] = neg_coulomb[i] * math.tanh(qacc[i] * acc_factor + qvel[i] / v_eps)


@njit(cache=True)
def computed_torque(
    q_ref, dq_ref, ddq_ref, q, dq, M, cdq, g, fr, integral, dt_int, wn, tau_max, tau
):  # pragma: no cover
    """tau = clip(M (q''_ref + 3 wn e' + 3 wn^2 e + wn^3 int e) + C q' + G + tau_f); integral += e dt_int."""
    n = q.shape[0]
    v = np.empty(n)
    for i in range(n):
        e = q_ref[i] - q[i]
        integral[i] += e * dt_int
        v[i] = ddq_ref[i] + 3.0 * wn * (dq_ref[i] - dq[i]) + 3.0 * wn * wn * e + wn**3 * integral[i]
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += M[i, j] * v[j]
        s += cdq[i] + g[i] + fr[i]
        tau[i] = min(max(s, -tau_max[i]), tau_max[i])


@njit(cache=True)
def nominal_products(M_upper, C, dq, damping, coulomb, v_eps, M, p, cdq, ctdq, fr):  # pragma: no cover
    """From Pinocchio's upper-triangular M and C: the symmetric M, p = M q', C q', C^T q' and the nominal
    friction D q' + F_c tanh(q'/v_eps), into the output arrays."""
    n = dq.shape[0]
    for i in range(n):
        for j in range(n):
            M[i, j] = M_upper[i, j] if j >= i else M_upper[j, i]
    for i in range(n):
        s_p = 0.0
        s_c = 0.0
        s_t = 0.0
        for j in range(n):
            s_p += M[i, j] * dq[j]
            s_c += C[i, j] * dq[j]
            s_t += C[j, i] * dq[j]
        p[i] = s_p
        cdq[i] = s_c
        ctdq[i] = s_t
        fr[i] = damping[i] * dq[i] + coulomb[i] * math.tanh(dq[i] / v_eps)


@njit(cache=True)
def all_finite(a, b):  # pragma: no cover - compiled
    """Whether every element of ``a`` and ``b`` is finite (a numpy reduction costs more on a 7-vector)."""
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return False
    for i in range(b.shape[0]):
        if not math.isfinite(b[i]):
            return False
    return True


@njit(cache=True)
def quintic_sample(waypoints, starts, durations, cycle, t, q, dq, ddq):  # pragma: no cover - compiled
    """`bdob_gym.control.PointToPoint.sample` into q, dq, ddq (the same arithmetic, operation for
    operation)."""
    n_legs = starts.shape[0] - 1
    n_w = waypoints.shape[0]
    n = waypoints.shape[1]
    period = starts[n_legs]
    if cycle:
        t = t % period
    elif t >= period:
        for i in range(n):
            q[i] = waypoints[n_w - 1, i]
            dq[i] = 0.0
            ddq[i] = 0.0
        return
    pos = 0
    while pos < starts.shape[0] and starts[pos] <= t:  # np.searchsorted(starts, t, side="right")
        pos += 1
    leg = min(pos - 1, n_legs - 1)
    if leg < 0:
        leg += n_legs
    T = durations[leg]
    s = (t - starts[leg]) / T
    s = min(max(s, 0.0), 1.0)
    x = s**3.0 * (10 - 15 * s + 6 * s * s)
    dx = 30 * s * s * (1 - s) ** 2.0
    ddx = 60 * s * (1 - s) * (1 - 2 * s)
    b = (leg + 1) % n_w
    T2 = T**2.0
    for i in range(n):
        d = waypoints[b, i] - waypoints[leg, i]
        q[i] = waypoints[leg, i] + x * d
        dq[i] = (dx / T) * d
        ddq[i] = (ddx / T2) * d
