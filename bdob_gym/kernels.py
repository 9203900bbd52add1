"""Compiled laws shared by the nominal model, the controller and its stops, and the compiled simulation
steps (numba; below the simulation: `bdob_gym.nominal`, `bdob_gym.control` and `bdob_gym.reactions` import
them): the nominal products, the references a computed-torque law follows (the quintic point-to-point
task, the braking reference of a stop), the computed-torque law (the same arithmetic as the numpy forms
they replace) and a finiteness check.

A reference reaches the compiled steps as ``(kind, waypoints, starts, durations, cycle)``
(`reference_sample`): kind `QUINTIC` is `bdob_gym.control.PointToPoint`'s arrays; kind `BRAKE` is
`bdob_gym.reactions.tracking.Brake` with ``waypoints = [q_0, v_0]``, ``starts = [t_0]``,
``durations = [T]``. The smooth Coulomb law is `bdob_gym.friction`'s."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from bdob_gym.friction import friction_torque


class TrackingLaw(NamedTuple):
    """A computed-torque law as the compiled steps run it (`bdob_gym.simulation.compiled.free.free_block`,
    `bdob_gym.simulation.compiled.contact.contact_block`): the reference ``(kind, waypoints, starts,
    durations, cycle)`` (`reference_sample`), the bandwidth ``omega_n`` (rad/s), the integral of the tracking
    error (rad s, advanced in place) and the time of the last command (s, None before the first)."""

    kind: int
    waypoints: np.ndarray
    starts: np.ndarray
    durations: np.ndarray
    cycle: bool
    omega_n: float
    integral: np.ndarray
    t_last: float | None

    def reference_args(self) -> tuple:
        """The kernels' arguments from the reference kind to the bandwidth, in their order."""
        return self.kind, self.waypoints, self.starts, self.durations, self.cycle, self.omega_n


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
        fr[i] = friction_torque(damping[i], coulomb[i], dq[i], v_eps)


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


QUINTIC = 0
BRAKE = 1


@njit(cache=True)
def brake_sample(q0, v0, t0, T, t, q, dq, ddq):  # pragma: no cover - compiled
    """The braking reference `bdob_gym.reactions.tracking.Brake` at time ``t`` into q, dq, ddq:
    ``q'_ref = v_0 (1 - 3 s^2 + 2 s^3)``, ``s = clip((t - t_0) / T, 0, 1)``, and ``q_ref`` its integral from
    ``q_0`` (the same arithmetic as the numpy form it replaced, operation for operation)."""
    s = min(max((t - t0) / T, 0.0), 1.0)
    x = s - s**3.0 + 0.5 * s**4.0
    dx = 1 - 3 * s * s + 2 * s**3.0
    ddx = -6 * s + 6 * s * s
    for i in range(q.shape[0]):
        q[i] = q0[i] + v0[i] * T * x
        dq[i] = v0[i] * dx
        ddq[i] = v0[i] / T * ddx


@njit(cache=True)
def reference_sample(kind, waypoints, starts, durations, cycle, t, q, dq, ddq):  # pragma: no cover
    """The reference of kind ``kind`` (`QUINTIC` or `BRAKE`, see the module docstring) at ``t``."""
    if kind == BRAKE:
        brake_sample(waypoints[0], waypoints[1], starts[0], durations[0], t, q, dq, ddq)
    else:
        quintic_sample(waypoints, starts, durations, cycle, t, q, dq, ddq)
