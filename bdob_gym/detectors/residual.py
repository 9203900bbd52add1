"""The two base estimates the torque detectors filter: the model-compensated momentum increment and the
model-free (DOB) increment, online and offline.

Over one control interval (t_{k-1}, t_k], with the joint torque tau_k held (zero-order hold):

    momentum (De Luca & Mattone 2005):  u_k = p_k - p_{k-1} - dt tau_k - int (C^T q' - G - tau_f) dt
    model-free (Ohnishi's DOB):         u_k = M_d (q'_k - q'_{k-1}) - dt tau_k,   M_d = diag M_nom(q_home)

With an exact model, u_k / dt is the mean of tau_ext over the interval (momentum base; from
p' = tau + tau_ext + C^T q' - G - tau_f); the DOB base also holds -(C q' + G + coupling), which it does
not compensate. The integral of the state-dependent term uses the third-order Adams-Moulton rule
dt (5 h_k + 8 h_{k-1} - h_{k-2}) / 12 when the two last steps are equal, else the trapezoid: with the
exact model the residual then stays below 1e-6 N m on the paper's cycle (forward Euler: ~4e-3 N m).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from bdob_gym.detectors import kernels
from bdob_gym.nominal import NominalTerms, TermsBatch

Base = Literal["momentum", "dob"]
BASES = ("momentum", "dob")


def _h(terms: NominalTerms | TermsBatch) -> np.ndarray:
    return terms.CTdq - terms.G - terms.friction


def quadrature_run(h: np.ndarray, dt: float) -> np.ndarray:
    """Integral of a sampled signal over each interval, rows 1..T-1 of a uniformly sampled ``h`` (row 0
    starts the history): Adams-Moulton 3, dt (5 h_k + 8 h_{k-1} - h_{k-2}) / 12, from the third row on, the
    trapezoid on the second (the online kernels do the same, `bdob_gym.detectors.kernels`)."""
    quad = (0.5 * dt) * (h[1:] + h[:-1])
    if len(h) > 2:
        c = dt / 12.0
        quad[1:] = (5.0 * c) * h[2:] + (8.0 * c) * h[1:-1] - c * h[:-2]
    return quad


class Increment:
    """Online and offline base increments u_k (N m s) for ``base`` ``"momentum"`` or ``"dob"``.

    The online `step` runs compiled (`bdob_gym.detectors.kernels`) on state arrays and returns a buffer that
    the next step overwrites; `run` is the array form of the same arithmetic."""

    def __init__(self, base: Base, inertia: np.ndarray) -> None:
        if base not in BASES:
            raise ValueError(f"base must be one of {BASES}, got {base!r}")
        self.base, self.inertia = base, np.ascontiguousarray(inertia, dtype=float)
        n = len(self.inertia)
        self._p, self._h1, self._h2, self._u = (np.zeros(n) for _ in range(4))
        self._history = 0
        self._dt: float | None = None

    def steady(self, dq: np.ndarray, tau: np.ndarray, terms) -> np.ndarray:
        """The static estimate at a sample (q'' = 0): C q' + G + tau_f - tau (momentum) or -tau (DOB), the
        value the residual converges to if the arm stays in this state (rows, for a batch)."""
        if self.base == "dob":
            return -tau
        return terms.Cdq + terms.G + terms.friction - tau

    def init(self, dq: np.ndarray, terms: NominalTerms | None) -> None:
        if self.base == "momentum":
            self._p[:] = terms.p
            self._h1[:] = _h(terms)
            self._history = 1
        else:
            self._p[:] = self.inertia * dq
        self._dt = None

    def step(self, dt: float, dq: np.ndarray, tau: np.ndarray, terms: NominalTerms | None) -> np.ndarray:
        if self.base == "dob":
            kernels.dob_increment(self.inertia, dq, self._p, dt, tau, self._u)
            return self._u
        # Adams-Moulton 3 when the last two steps are equal and two past samples exist, else trapezoid
        am3 = self._history >= 2 and self._dt is not None and abs(dt - self._dt) <= 1e-9 * dt
        kernels.momentum_increment(
            terms.p, self._p, terms.CTdq, terms.G, terms.friction, self._h1, self._h2, am3, dt, tau, self._u
        )
        self._dt, self._history = dt, 2
        return self._u

    def packed(self, lowpass, y0: np.ndarray) -> np.ndarray:
        """A packed state (`bdob_gym.detectors.kernels`) continuing this increment's state, with the
        low-pass output starting at ``y0``; use it with `step_packed`."""
        S = np.zeros((kernels.STATE_ROWS, len(self.inertia)))
        S[kernels.P_PREV], S[kernels.H1], S[kernels.H2] = self._p, self._h1, self._h2
        S[kernels.Y], S[kernels.INERTIA] = y0, self.inertia
        self._lowpass, self._ab_dt = lowpass, None
        return S

    def step_packed(self, S: np.ndarray, dt: float, dq, tau, terms) -> None:
        """One compiled call: the increment and the low-pass on the packed state."""
        if self._ab_dt is None or not abs(dt - self._ab_dt) <= 1e-12 * dt:  # NaN recomputes
            S[kernels.A] = self._lowpass.pole(dt)
            S[kernels.B] = self._lowpass._cache["b"]
            self._ab_dt = dt
        if self.base == "dob":
            kernels.dob_lowpass(dq, tau, S, dt)
            return
        am3 = self._history >= 2 and self._dt is not None and abs(dt - self._dt) <= 1e-9 * dt
        self._dt, self._history = dt, 2
        kernels.momentum_lowpass(terms.p, terms.CTdq, terms.G, terms.friction, tau, S, dt, am3)

    def step_band(self, S: np.ndarray, H: np.ndarray, dt: float, dq, tau, terms, V: float, U: float) -> None:
        """`step_packed` then the band's high-pass (`kernels.band_highpass` into ``H``), in one call."""
        if self._ab_dt is None or not abs(dt - self._ab_dt) <= 1e-12 * dt:  # NaN recomputes
            S[kernels.A] = self._lowpass.pole(dt)
            S[kernels.B] = self._lowpass._cache["b"]
            self._ab_dt = dt
        if self.base == "dob":
            kernels.dob_band(dq, tau, S, H, dt, V, U)
            return
        am3 = self._history >= 2 and self._dt is not None and abs(dt - self._dt) <= 1e-9 * dt
        self._dt, self._history = dt, 2
        kernels.momentum_band(terms.p, terms.CTdq, terms.G, terms.friction, tau, dq, S, H, dt, am3, V, U)

    def run_band(
        self,
        S: np.ndarray,
        H: np.ndarray,
        rows: kernels.SegmentRows,
        terms: TermsBatch | None,
        V: float,
        U: float,
        out: np.ndarray,
    ) -> None:
        """`step_band` over rows 1..T-1 of a segment (``rows`` and ``terms``: rows 0..T-1; row 0 initialised
        this increment and S, H), in one compiled loop (`kernels.momentum_band_rows`,
        `kernels.dob_band_rows`); fills ``out[1:]`` (T x n) with the high-pass output.

        The arithmetic is the online one, row by row: each row's own time step, the same Adams-Moulton
        rule, and the low-pass pole recomputed when the online path recomputes it (a step that differs by
        more than 1e-12 relative: the stamps of a long log do, in their last bits). The only difference is
        where it is recomputed: ``math.exp`` in the loop, numpy's ``exp`` online, which may differ in the
        last bit (1e-16 relative). So the rows need not be uniformly sampled."""
        if len(rows.t) < 2:
            return
        dt = float(rows.t[1] - rows.t[0])
        S[kernels.A] = self._lowpass.pole(dt)  # the first step's pole, as `step_band` asks for it
        S[kernels.B] = self._lowpass._cache["b"]
        pole = self._lowpass.pole_cache(S.shape[1], dt)
        if self.base == "dob":
            step_dt, cache_dt = kernels.dob_band_rows(rows, S, H, pole, V, U, out)
        else:
            model = kernels.momentum_rows(terms.p, terms.CTdq, terms.G, terms.friction)
            step_dt, cache_dt = kernels.momentum_band_rows(rows, model, S, H, pole, V, U, out)
            self._dt, self._history = float(rows.t[-1] - rows.t[-2]), 2
        # S and H are left as the online steps leave them; so are the pole and the step history.
        self._ab_dt = step_dt
        self._lowpass.hold(cache_dt, S[kernels.A], S[kernels.B])

    def run(self, dq: np.ndarray, tau: np.ndarray, terms: TermsBatch | None, dt: float) -> np.ndarray:
        """u_1..u_{T-1} of a uniformly sampled segment (rows 0..T-1, row 0 initialises)."""
        if self.base == "dob":
            p = self.inertia * dq
            return np.diff(p, axis=0) - dt * tau[1:]
        return np.diff(terms.p, axis=0) - dt * tau[1:] - quadrature_run(_h(terms), dt)


def slice_terms(terms: TermsBatch | None, start: int, stop: int) -> TermsBatch | None:
    """Rows [start, stop) of a `TermsBatch`."""
    if terms is None:
        return None
    return TermsBatch(**{name: getattr(terms, name)[start:stop] for name in terms.__dataclass_fields__})
