"""Energy observer (Haddadin, De Luca & Albu-Schaeffer, "Robot Collisions: A Survey on Detection,
Isolation, and Identification", IEEE T-RO 2017, section IV-B), scalar:

    E = 1/2 q'^T M(q) q' + U_g(q),      E' = q'^T (tau + tau_ext - tau_f)    (M' - 2C skew-symmetric)
    r_E = K_E ( E(t) - E(0) - int_0^t ( q'^T (tau - tau_f) + r_E ) ds )
    =>  r_E = K_E / (s + K_E) q'^T tau_ext

The signal is a power (W), one channel; it is blind at rest (q' = 0) and to forces orthogonal to the
motion: the cheapest detector, the weakest. With the torque held over a control interval the work term is
exact, int q'^T tau dt = tau_k^T (q_k - q_{k-1}); friction uses the same quadrature as ROB.

Default K_E = 50 1/s (as ROB).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bdob_gym.detectors import checks, kernels
from bdob_gym.detectors.base import Detector, Recording
from bdob_gym.detectors.filters import LowPass1, LowPassParams
from bdob_gym.detectors.residual import quadrature_run
from bdob_gym.nominal import NominalTerms, TermsBatch


@dataclass(frozen=True)
class EnergyParams(LowPassParams):
    """``gain``: K_E, 1/s; ``dt_max``, ``discretisation``: see `LowPassParams`."""

    gain: float = 50.0

    def __post_init__(self) -> None:
        checks.scalar("gain", self.gain)  # one channel: one gain
        super().__post_init__()


class EnergyObserver(Detector):
    """Scalar energy observer; its signal is the estimated external power q'^T tau_ext, W."""

    name = "energy"
    Params = EnergyParams
    units = "W"

    @property
    def channels(self) -> int:
        return 1

    def _setup(self) -> None:
        self.filter = LowPass1(np.array([float(self.params.gain)]), self.params.discretisation)
        self.r = np.zeros(1)

    @property
    def warmup_s(self) -> float:
        """3 / K_E: the observer restarts in steady state, 95 % settled after three time constants."""
        return 3.0 / float(self.params.gain)

    def _init(self, t, q, dq, tau, terms: NominalTerms) -> np.ndarray:
        self.E, self.q = 0.5 * float(terms.p @ dq) + terms.potential, np.array(q, dtype=float)
        self.g, self.dt_prev = [float(dq @ terms.friction)], None
        # steady state (q'' = 0): the power of the static residual, q'^T (C q' + G + tau_f - tau)
        self.r = np.array([float(dq @ (terms.Cdq + terms.G + terms.friction - tau))])
        return self.r

    def _step(self, t, dt, q, dq, tau, tau_cmd, terms: NominalTerms) -> np.ndarray:
        kinetic, g, work = kernels.energy_terms(terms.p, dq, terms.friction, tau, q, self.q)  # self.q <- q
        E = 0.5 * kinetic + terms.potential
        hist = self.g
        if len(hist) >= 2 and self.dt_prev is not None and abs(dt - self.dt_prev) <= 1e-9 * dt:
            c = dt / 12.0
            friction_work = (5.0 * c) * g + (8.0 * c) * hist[-1] - c * hist[-2]  # as `quadrature_run`
        else:
            friction_work = (0.5 * dt) * (g + hist[-1])
        u = E - self.E - (work - friction_work)
        self.E, self.dt_prev, self.g = E, dt, [hist[-1], g]
        a = float(self.filter.pole(dt)[0])
        self.r = np.array([a * self.r[0] + (1.0 - a) * (u / dt)])
        return self.r

    def _run(self, rec: Recording, terms: TermsBatch, start: int, stop: int) -> np.ndarray:
        dt = float(rec.t[start + 1] - rec.t[start])
        q, dq, tau = rec.q[start:stop], rec.dq[start:stop], rec.tau[start:stop]
        p, potential = terms.p[start:stop], terms.potential[start:stop]
        E = 0.5 * np.einsum("ti,ti->t", p, dq) + potential
        g = np.einsum("ti,ti->t", dq, terms.friction[start:stop])
        work = np.einsum("ti,ti->t", tau[1:], np.diff(q, axis=0)) - quadrature_run(g, dt)
        u = np.diff(E) - work
        out = np.empty((stop - start, 1))
        static = terms.Cdq[start] + terms.G[start] + terms.friction[start] - rec.tau[start]
        out[0] = float(rec.dq[start] @ static)
        out[1:] = self.filter.run((u / dt)[:, None], dt, out[0])
        return out
