"""The band-pass family (Jung et al., IEEE CASE 2012 and J. Mech. Sci. Technol. 2014): a base estimate
(model-compensated momentum residual or model-free DOB) passed through

    Q_band(s) = s K_noise / ((s + K_noise)(s + w_c))

realised as the base residual with gain K_noise (the low-pass part; order 1 as in eq. 20, or a
second-order Butterworth at K_noise) followed by the first-order high-pass s / (s + w_c), Tustin-discretised
with a corner that may change every sample (`bdob_gym.detectors.filters.HighPass1`). The high-pass removes
what changes slower than w_c: the sensor offset, gravity and, when w_c follows the arm's speed, the model
error, whose spectrum ends at 2(n - 1) w_max (Table 1, `bdob_gym.analysis`).

Subclasses choose the corner: `FixedBandDOB` (constant w_L) and `BdDOB` (V w_max(t) + U).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import lfilter_zi

from bdob_gym.detectors import checks, kernels
from bdob_gym.detectors.base import Detector, Recording
from bdob_gym.detectors.dob import diagonal_inertia
from bdob_gym.detectors.filters import (
    DISCRETISATIONS,
    Butterworth2,
    HighPass1,
    LowPass1,
    _positive,
    check_lowpass,
)
from bdob_gym.detectors.residual import BASES, Increment, slice_terms
from bdob_gym.nominal import NominalTerms, TermsBatch


def check_band(params) -> None:
    """Shared validation of band parameters (``base``, ``k_noise``, ``order``, ``discretisation``,
    ``dt_max``)."""
    checks.choice("base", params.base, BASES)
    checks.choice("discretisation", params.discretisation, DISCRETISATIONS)
    checks.scalar("dt_max", params.dt_max)
    checks.scalar("k_noise", params.k_noise)
    check_lowpass("k_noise", params.k_noise, params.discretisation, params.dt_max)
    checks.choice("order", params.order, (1, 2))  # 1: eq. 20, 2: Butterworth
    if params.k_noise * params.dt_max >= math.pi:
        raise ValueError(f"k_noise must lie below the Nyquist frequency pi / dt_max, got {params.k_noise}")
    if params.inertia is not None:
        _positive("inertia", params.inertia)


class BandPassDetector(Detector):
    """Base estimate -> low-pass at K_noise -> high-pass at ``corner(dq)``."""

    def _setup(self) -> None:
        n, p = self.robot.dof, self.params
        self.needs_terms = p.base == "momentum"
        inertia = diagonal_inertia(self, p.inertia)  # checked for every base, used by the dob base
        if p.base != "dob":
            inertia = np.zeros(n)
        self.increment = Increment(p.base, inertia)
        self.lowpass = (
            LowPass1(np.full(n, float(p.k_noise)), p.discretisation)
            if p.order == 1
            else Butterworth2(float(p.k_noise))
        )
        self.highpass = HighPass1()
        self._reset_state()

    @property
    def warmup_s(self) -> float:
        """3 / K_noise (the low-pass starts without the inertial term) plus one time constant of the
        high-pass at its lowest corner, 1 / w_c,min (its state restarts at zero)."""
        _, U = self.corner_law()
        return 3.0 / float(self.params.k_noise) + 1.0 / U

    def corner(self, dq: np.ndarray) -> np.ndarray | float:
        """High-pass corner w_c, rad/s, for measured speeds ``dq`` (one row or T rows)."""
        raise NotImplementedError

    def _reset_state(self) -> None:
        n = self.robot.dof
        self.low = np.zeros(n)  # low-pass output
        self.state: np.ndarray | None = None  # Butterworth state (order 2), set at the first step
        self.y = np.zeros(n)

    def corner_law(self) -> tuple[float, float]:
        """(V, U) of the corner w_c = V max_i |q'_i| + U, rad/s."""
        raise NotImplementedError

    def _init(self, t, q, dq, tau, terms: NominalTerms | None) -> np.ndarray:
        self.increment.init(dq, terms)
        self._reset_state()
        self.low = np.array(self.increment.steady(dq, tau, terms), dtype=float)  # low-pass in steady state
        self._law = self.corner_law()
        if self.params.order == 1:
            self.packed = self.increment.packed(self.lowpass, self.low)
        self.hp = np.zeros((2, self.robot.dof))  # high-pass output and previous input
        self.hp[1] = self.low
        return self.hp[0].copy()

    def _butterworth_state(self, low0: np.ndarray, dt: float) -> np.ndarray:
        b, a = self.lowpass.coefficients(dt)
        return lfilter_zi(b, a)[:, None] * low0[None, :]

    def _step(self, t, dt, q, dq, tau, tau_cmd, terms) -> np.ndarray:
        V, U = self._law
        if self.params.order == 1:
            self.increment.step_band(self.packed, self.hp, dt, dq, tau, terms, V, U)
            return self.hp[0].copy()
        u = self.increment.step(dt, dq, tau, terms)
        if self.state is None:
            self.state = self._butterworth_state(self.low, dt)
        self.low = np.ascontiguousarray(self.lowpass.step(self.state, u / dt, dt))
        kernels.highpass(self.hp[0], self.low, self.hp[1], dq, V, U, dt)
        return self.hp[0].copy()

    def _run(self, rec: Recording, terms: TermsBatch | None, start: int, stop: int) -> np.ndarray:
        """Order 1: the online arithmetic over all rows in one compiled loop, from the state `_init` sets
        (`Increment.run_band`): online's numbers (to the last bit of a recomputed pole), at several million
        samples per second. Order 2: the array form at the segment's first step (`Increment.run`, the
        Butterworth through ``lfilter``, the adaptive high-pass compiled over the rows by
        `HighPass1.run`), about as fast; with one constant step it differs from online by the rounding of
        the stamps, as ROB's replay does (on the paper's cycle: 1e-11 N m for stamps below 100 s, 6e-10 N m
        at 1000 s, 4e-9 N m at 3000 s)."""
        n = self.robot.dof
        first = None if terms is None else terms.at(start, rec.q[start], rec.dq[start])
        segment = slice_terms(terms, start, stop)
        V, U = self.corner_law()
        if self.params.order == 1:
            out = np.empty((stop - start, n))
            out[0] = self._init(rec.t[start], rec.q[start], rec.dq[start], rec.tau[start], first)
            rows = kernels.segment_rows(rec.t[start:stop], rec.dq[start:stop], rec.tau[start:stop])
            self.increment.run_band(self.packed, self.hp, rows, segment, V, U, out)
            return out
        dt = float(rec.t[start + 1] - rec.t[start])
        u = self.increment.run(rec.dq[start:stop], rec.tau[start:stop], segment, dt)
        low0 = self.increment.steady(rec.dq[start], rec.tau[start], first)
        low, _ = self.lowpass.run(u / dt, dt, self._butterworth_state(low0, dt))
        corner = V * np.max(np.abs(rec.dq[start + 1 : stop]), axis=1) + U  # as `kernels.highpass`
        out = np.zeros((stop - start, n))
        out[1:] = self.highpass.run(low, low0, np.zeros(n), corner, dt)
        return out
