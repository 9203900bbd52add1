"""Compiled (numba) per-sample kernels of the online detectors.

Each kernel is the scalar form of the array code of the offline path, operation for operation (so online and
offline agree to rounding); the state arrays are updated in place. Only the online path uses them: a numpy
expression on a 7-vector costs about 0.5 us of dispatch, and a detector step is a dozen of them.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def momentum_increment(p, p_prev, ctdq, g, fr, h1, h2, am3, dt, tau, u):  # pragma: no cover - compiled
    """u = p - p_prev - dt tau - int (C^T q' - G - tau_f); updates p_prev and the history h1, h2."""
    c = dt / 12.0
    half = 0.5 * dt
    for i in range(p.shape[0]):
        h = ctdq[i] - g[i] - fr[i]
        if am3:
            quad = (5.0 * c) * h + (8.0 * c) * h1[i] - c * h2[i]
        else:
            quad = half * (h + h1[i])
        u[i] = p[i] - p_prev[i] - dt * tau[i] - quad
        p_prev[i] = p[i]
        h2[i] = h1[i]
        h1[i] = h


@njit(cache=True)
def dob_increment(inertia, dq, p_prev, dt, tau, u):  # pragma: no cover - compiled
    """u = M_d q' - M_d q'_prev - dt tau; updates p_prev = M_d q'."""
    for i in range(dq.shape[0]):
        p = inertia[i] * dq[i]
        u[i] = p - p_prev[i] - dt * tau[i]
        p_prev[i] = p


@njit(cache=True)
def lowpass(y, u, dt, a, b):  # pragma: no cover - compiled
    """y = a y + b (u / dt), in place."""
    for i in range(y.shape[0]):
        y[i] = a[i] * y[i] + b[i] * (u[i] / dt)


@njit(cache=True)
def highpass(y, x, x_prev, dq, V, U, dt):  # pragma: no cover - compiled
    """Tustin high-pass with corner w_c = V max|q'| + U; updates y and x_prev = x."""
    w_max = 0.0
    for i in range(dq.shape[0]):
        w_max = max(w_max, abs(dq[i]))
    a = (V * w_max + U) * dt / 2.0
    for i in range(y.shape[0]):
        y[i] = ((x[i] - x_prev[i]) + (1.0 - a) * y[i]) / (1.0 + a)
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
