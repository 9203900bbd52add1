"""Compiled (numba) per-sample kernels of the online detectors, and the offline loops built from them.

Each per-sample kernel is the scalar form of the array code of the offline path, operation for operation (so
online and offline agree to rounding); the state arrays are updated in place. The online path calls them once
per step: a numpy expression on a 7-vector costs about 0.5 us of dispatch, and a detector step is a dozen of
them. Where an offline form has no array equivalent (a recursion whose coefficient changes every sample: the
band's adaptive high-pass), the offline path runs the online arithmetic over all rows in one compiled loop
(`highpass_rows`, `momentum_band_rows`, `dob_band_rows`). The per-sample kernels and those loops share the
arithmetic of one channel over one step (the inlined helpers `_momentum_u`, `_dob_u`, `_lowpass1`,
`_half_corner`, `_tustin`), so the two give the same bits. The loops take the rows of a segment as named
tuples grouped by owner (`SegmentRows`: the recording; `MomentumRows`: the nominal model; `PoleCache`: the
low-pass pole), and the filter state as the packed arrays below.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit


class SegmentRows(NamedTuple):
    """Rows 0..T-1 of a valid segment of a recording, C-contiguous float64: ``t`` (T,), s; ``dq`` (T, n),
    rad/s; ``tau`` (T, n), N m."""

    t: np.ndarray
    dq: np.ndarray
    tau: np.ndarray


class MomentumRows(NamedTuple):
    """The nominal terms the momentum increment reads over the same rows, C-contiguous float64, each (T, n):
    ``p`` = M q' (N m s), ``CTdq`` = C^T q', ``G``, ``friction`` (N m)."""

    p: np.ndarray
    CTdq: np.ndarray
    G: np.ndarray
    friction: np.ndarray


class PoleCache(NamedTuple):
    """A first-order low-pass pole (rows A, B of the packed state) kept as the online path keeps it
    (`bdob_gym.detectors.residual.Increment.step_band` over `bdob_gym.detectors.filters.LowPass1.pole`):
    ``gain`` K (n,), 1/s; ``exact``: a = exp(-K dt), else a = 1 - K dt (forward Euler); ``step_dt``: the step
    the pole was last asked for, s; ``cache_dt``: the step it was computed at, s. Each is recomputed only
    when a step differs from it by more than 1e-12 relative."""

    gain: np.ndarray
    exact: bool
    step_dt: float
    cache_dt: float


def segment_rows(t: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> SegmentRows:
    """`SegmentRows` of the given rows (copies only what is not C-contiguous float64 already: numba then
    compiles one specialisation)."""
    return SegmentRows(*(np.ascontiguousarray(x, dtype=np.float64) for x in (t, dq, tau)))


def momentum_rows(p: np.ndarray, CTdq: np.ndarray, G: np.ndarray, friction: np.ndarray) -> MomentumRows:
    """`MomentumRows` of the given rows (as `segment_rows`)."""
    return MomentumRows(*(np.ascontiguousarray(x, dtype=np.float64) for x in (p, CTdq, G, friction)))


# -- the arithmetic of one channel over one step, shared by the per-sample kernels and the offline loops
# (inlined by numba: the same expressions, so the same rounding, in both) --------------------------------


@njit(inline="always")
def _momentum_u(p, p_prev, dt, tau, h, h1, h2, am3):  # pragma: no cover - compiled
    """u = p - p_prev - dt tau - quad, quad: Adams-Moulton 3 (``am3``) or the trapezoid over h."""
    if am3:
        c = dt / 12.0
        quad = (5.0 * c) * h + (8.0 * c) * h1 - c * h2
    else:
        quad = (0.5 * dt) * (h + h1)
    return p - p_prev - dt * tau - quad


@njit(inline="always")
def _dob_u(p, p_prev, dt, tau):  # pragma: no cover - compiled
    """u = p - p_prev - dt tau, p = M_d q'."""
    return p - p_prev - dt * tau


@njit(inline="always")
def _lowpass1(y, a, b, u, dt):  # pragma: no cover - compiled
    """a y + b (u / dt)."""
    return a * y + b * (u / dt)


@njit(inline="always")
def _half_corner(V, U, w_max, dt):  # pragma: no cover - compiled
    """a = w_c dt / 2 for the corner w_c = V w_max + U."""
    return (V * w_max + U) * dt / 2.0


@njit(inline="always")
def _tustin(y, x, x_prev, a):  # pragma: no cover - compiled
    """((x - x_prev) + (1 - a) y) / (1 + a)."""
    return ((x - x_prev) + (1.0 - a) * y) / (1.0 + a)


@njit(inline="always")
def _differs(dt, held):  # pragma: no cover - compiled
    """Whether step ``dt`` differs from the ``held`` one by more than 1e-12 relative (NaN differs)."""
    return not abs(dt - held) <= 1e-12 * dt


@njit(inline="always")
def _am3(k, dt, dt_prev):  # pragma: no cover - compiled
    """The online rule (`bdob_gym.detectors.residual.Increment.step`) at step k of a segment: Adams-Moulton
    3 from the second step after the start on, when the step equals the previous one within 1e-9."""
    return k >= 2 and abs(dt - dt_prev) <= 1e-9 * dt


@njit(cache=True)
def momentum_increment(p, p_prev, ctdq, g, fr, h1, h2, am3, dt, tau, u):  # pragma: no cover - compiled
    """u = p - p_prev - dt tau - int (C^T q' - G - tau_f); updates p_prev and the history h1, h2."""
    for i in range(p.shape[0]):
        h = ctdq[i] - g[i] - fr[i]
        u[i] = _momentum_u(p[i], p_prev[i], dt, tau[i], h, h1[i], h2[i], am3)
        p_prev[i] = p[i]
        h2[i] = h1[i]
        h1[i] = h


@njit(cache=True)
def dob_increment(inertia, dq, p_prev, dt, tau, u):  # pragma: no cover - compiled
    """u = M_d q' - M_d q'_prev - dt tau; updates p_prev = M_d q'."""
    for i in range(dq.shape[0]):
        p = inertia[i] * dq[i]
        u[i] = _dob_u(p, p_prev[i], dt, tau[i])
        p_prev[i] = p


@njit(cache=True)
def lowpass(y, u, dt, a, b):  # pragma: no cover - compiled
    """y = a y + b (u / dt), in place."""
    for i in range(y.shape[0]):
        y[i] = _lowpass1(y[i], a[i], b[i], u[i], dt)


@njit(cache=True)
def highpass(y, x, x_prev, dq, V, U, dt):  # pragma: no cover - compiled
    """Tustin high-pass with corner w_c = V max|q'| + U; updates y and x_prev = x."""
    w_max = 0.0
    for i in range(dq.shape[0]):
        w_max = max(w_max, abs(dq[i]))
    a = _half_corner(V, U, w_max, dt)
    for i in range(y.shape[0]):
        y[i] = _tustin(y[i], x[i], x_prev[i], a)
        x_prev[i] = x[i]


@njit(cache=True)
def direct_residual(M, dq, dq_prev, dt, cdq, g, fr, tau, x):  # pragma: no cover - compiled
    """x = M (q' - q'_prev)/dt + C q' + G + tau_f - tau; updates dq_prev."""
    n = dq.shape[0]
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += M[i, j] * ((dq[j] - dq_prev[j]) / dt)
        x[i] = s + cdq[i] + g[i] + fr[i] - tau[i]
    for i in range(n):
        dq_prev[i] = dq[i]


@njit(cache=True)
def exceeds(signal, thresholds):  # pragma: no cover - compiled
    """Whether |signal_i| > threshold_i for some channel (thresholds of length 1 apply to all)."""
    single = thresholds.shape[0] == 1
    for i in range(signal.shape[0]):
        if abs(signal[i]) > (thresholds[0] if single else thresholds[i]):
            return True
    return False


# Packed state of a residual with a first-order low-pass, one row per quantity (numba's dispatch costs
# about 0.1 us per argument, so the state travels as one array): p_prev, h1, h2, u, y, a, b, inertia.
P_PREV, H1, H2, U_ROW, Y, A, B, INERTIA = range(8)
STATE_ROWS = 8


@njit(cache=True)
def momentum_lowpass(p, ctdq, g, fr, tau, S, dt, am3):  # pragma: no cover - compiled
    """`momentum_increment` then `lowpass` on the packed state S."""
    momentum_increment(p, S[P_PREV], ctdq, g, fr, S[H1], S[H2], am3, dt, tau, S[U_ROW])
    lowpass(S[Y], S[U_ROW], dt, S[A], S[B])


@njit(cache=True)
def dob_lowpass(dq, tau, S, dt):  # pragma: no cover - compiled
    """`dob_increment` then `lowpass` on the packed state S."""
    dob_increment(S[INERTIA], dq, S[P_PREV], dt, tau, S[U_ROW])
    lowpass(S[Y], S[U_ROW], dt, S[A], S[B])


@njit(cache=True)
def band_highpass(H, S, dq, V, U, dt):  # pragma: no cover - compiled
    """`highpass` of the low-pass output S[Y] into H[0] (H[1]: previous input)."""
    highpass(H[0], S[Y], H[1], dq, V, U, dt)


@njit(cache=True)
def energy_terms(p, dq, fr, tau, q, q_prev):  # pragma: no cover - compiled
    """(p . q', q' . tau_f, tau . (q - q_prev)) for the energy observer; updates q_prev = q."""
    kinetic = friction = work = 0.0
    for i in range(dq.shape[0]):
        kinetic += p[i] * dq[i]
        friction += dq[i] * fr[i]
        work += tau[i] * (q[i] - q_prev[i])
        q_prev[i] = q[i]
    return kinetic, friction, work


@njit(cache=True)
def plausible(q, dq, tau, tau_cmd):  # pragma: no cover - compiled
    """Every element finite and within the bounds of `bdob_gym.detectors.base.PLAUSIBLE` (NaN fails every
    comparison, so it is caught too)."""
    for i in range(q.shape[0]):
        if not (abs(q[i]) <= 1e3 and abs(dq[i]) <= 1e3 and abs(tau[i]) <= 1e5 and abs(tau_cmd[i]) <= 1e5):
            return False
    return True


@njit(cache=True)
def within(q, low, high):  # pragma: no cover - compiled
    """Every element of ``q`` within [low_i, high_i] (NaN fails)."""
    for i in range(q.shape[0]):
        if not (low[i] <= q[i] <= high[i]):
            return False
    return True


@njit(cache=True)
def momentum_band(p, ctdq, g, fr, tau, dq, S, H, dt, am3, V, U):  # pragma: no cover - compiled
    """`momentum_lowpass` then `band_highpass`: one call per step of a band-pass detector."""
    momentum_increment(p, S[P_PREV], ctdq, g, fr, S[H1], S[H2], am3, dt, tau, S[U_ROW])
    lowpass(S[Y], S[U_ROW], dt, S[A], S[B])
    highpass(H[0], S[Y], H[1], dq, V, U, dt)


@njit(cache=True)
def dob_band(dq, tau, S, H, dt, V, U):  # pragma: no cover - compiled
    """`dob_lowpass` then `band_highpass`."""
    dob_increment(S[INERTIA], dq, S[P_PREV], dt, tau, S[U_ROW])
    lowpass(S[Y], S[U_ROW], dt, S[A], S[B])
    highpass(H[0], S[Y], H[1], dq, V, U, dt)


@njit(cache=True)
def decide(signal, contact_thresholds, thresholds):  # pragma: no cover - compiled
    """The stop rule's tests in one pass: -1 when the signal is not finite (its sum of squares, as
    ``signal @ signal``), else bit 0: `exceeds` the contact thresholds, bit 1: `exceeds` the thresholds
    (an infinite threshold stands for none)."""
    total = 0.0
    for i in range(signal.shape[0]):
        total += signal[i] * signal[i]
    if not (abs(total) < math.inf):  # NaN fails the comparison too
        return -1
    return (1 if exceeds(signal, contact_thresholds) else 0) + (2 if exceeds(signal, thresholds) else 0)


# -- offline loops: the per-sample kernels above over the rows of a segment --------------------------------


@njit(cache=True)
def highpass_rows(x, x0, y0, a, out):  # pragma: no cover - compiled
    """`highpass` over rows: ``out[k] = ((x[k] - x[k-1]) + (1 - a[k]) out[k-1]) / (1 + a[k])`` for x
    (T, n), with x[-1] = x0 and out[-1] = y0 (n,), a (T,) = w_c,k dt / 2."""
    n = x.shape[1]
    y = y0.copy()
    x_prev = x0.copy()
    for k in range(x.shape[0]):
        for i in range(n):
            y[i] = _tustin(y[i], x[k, i], x_prev[i], a[k])
            x_prev[i] = x[k, i]
            out[k, i] = y[i]


# The offline loops index 2-D arrays and update the packed state element by element: a row view per
# quantity and step (what calling the per-sample kernels would create) costs more than the arithmetic.


@njit(inline="always")
def _track_pole(S, gain, exact, dt, step_dt, cache_dt):  # pragma: no cover - compiled
    """The online pole rule for step ``dt``: asked anew when ``dt`` differs from ``step_dt``, recomputed
    (into S[A], S[B]) when it also differs from ``cache_dt``; returns the new (step_dt, cache_dt)."""
    if _differs(dt, step_dt):
        step_dt = dt
        if _differs(dt, cache_dt):
            cache_dt = dt
            for i in range(S.shape[1]):
                a = math.exp(-gain[i] * dt) if exact else 1.0 - gain[i] * dt
                S[A, i] = a
                S[B, i] = 1.0 - a
    return step_dt, cache_dt


@njit(cache=True)
def momentum_band_rows(rows, terms, S, H, pole, V, U, out):  # pragma: no cover - compiled
    """`momentum_band` for rows 1..T-1 of ``rows`` (`SegmentRows`) and ``terms`` (`MomentumRows`), each row
    with its own time step, the online Adams-Moulton rule and the online pole rule (``pole``:
    `PoleCache`), from the packed state S and H that row 0 and the first step's pole initialised;
    out[k] = H[0] after row k (T x n, rows 1..T-1). Returns the pole's final (step_dt, cache_dt)."""
    t, dq, tau = rows.t, rows.dq, rows.tau
    p, ctdq, g, fr = terms.p, terms.CTdq, terms.G, terms.friction
    n = dq.shape[1]
    step_dt, cache_dt = pole.step_dt, pole.cache_dt
    dt_prev = 0.0
    for k in range(1, t.shape[0]):
        dt = t[k] - t[k - 1]
        step_dt, cache_dt = _track_pole(S, pole.gain, pole.exact, dt, step_dt, cache_dt)
        am3 = _am3(k, dt, dt_prev)
        w_max = 0.0
        for i in range(n):
            w_max = max(w_max, abs(dq[k, i]))
        a = _half_corner(V, U, w_max, dt)
        for i in range(n):
            h = ctdq[k, i] - g[k, i] - fr[k, i]
            u = _momentum_u(p[k, i], S[P_PREV, i], dt, tau[k, i], h, S[H1, i], S[H2, i], am3)
            S[U_ROW, i] = u
            S[P_PREV, i] = p[k, i]
            S[H2, i] = S[H1, i]
            S[H1, i] = h
            y = _lowpass1(S[Y, i], S[A, i], S[B, i], u, dt)
            S[Y, i] = y
            H[0, i] = _tustin(H[0, i], y, H[1, i], a)
            H[1, i] = y
            out[k, i] = H[0, i]
        dt_prev = dt
    return step_dt, cache_dt


@njit(cache=True)
def dob_band_rows(rows, S, H, pole, V, U, out):  # pragma: no cover - compiled
    """`dob_band` for rows 1..T-1 of ``rows`` (`SegmentRows`), as `momentum_band_rows`."""
    t, dq, tau = rows.t, rows.dq, rows.tau
    n = dq.shape[1]
    step_dt, cache_dt = pole.step_dt, pole.cache_dt
    for k in range(1, t.shape[0]):
        dt = t[k] - t[k - 1]
        step_dt, cache_dt = _track_pole(S, pole.gain, pole.exact, dt, step_dt, cache_dt)
        w_max = 0.0
        for i in range(n):
            w_max = max(w_max, abs(dq[k, i]))
        a = _half_corner(V, U, w_max, dt)
        for i in range(n):
            p = S[INERTIA, i] * dq[k, i]
            u = _dob_u(p, S[P_PREV, i], dt, tau[k, i])
            S[U_ROW, i] = u
            S[P_PREV, i] = p
            y = _lowpass1(S[Y, i], S[A, i], S[B, i], u, dt)
            S[Y, i] = y
            H[0, i] = _tustin(H[0, i], y, H[1, i], a)
            H[1, i] = y
            out[k, i] = H[0, i]
    return step_dt, cache_dt
