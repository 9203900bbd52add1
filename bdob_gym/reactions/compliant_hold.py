"""Compliant hold: stop, then hold the stop position with a low stiffness that a person can push away."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bdob_gym.nominal import NominalTerms
from bdob_gym.reactions.base import Reaction, check_positive
from bdob_gym.reactions.tracking import Brake, braking


class CompliantHold(Reaction):
    """A stop into a soft joint impedance (Hogan 1985 impedance control; Albu-Schaeffer et al., 2007, the
    joint impedance of the DLR/KUKA light-weight arms): the arm brakes along the braking reference and
    holds its end with a low stiffness, so a person can push it away and it springs back gently.

    Law, with q_ref the braking reference (`bdob_gym.reactions.tracking`, standstill within
    ``stop_time_s``) and e = q_ref - q:

        tau = M q''_ref + C q' + G + tau_f + K e + D e',   K = w^2 diag(M(q_0)), D = 2 zeta w diag(M(q_0))

    No integral: a model's gravity error leaves a static offset of dG / K. At the default 6 rad/s, K is
    (100/6)^2 = 280 times below `brake_hold`'s position gain.

    Params:
        omega_n: impedance bandwidth w, rad/s.
        zeta: damping ratio.
        stop_time_s: braking time, s.
    """

    name = "compliant_hold"

    @dataclass(frozen=True)
    class Params:
        omega_n: float = 6.0
        zeta: float = 1.0
        stop_time_s: float = 0.3

        def __post_init__(self) -> None:
            for name in ("omega_n", "zeta", "stop_time_s"):
                check_positive("compliant_hold", name, getattr(self, name))

    def start(self, t: float, terms: NominalTerms, estimate: np.ndarray | None = None) -> None:
        super().start(t, terms, estimate)
        w, m = self.params.omega_n, np.diag(terms.M)
        self.K, self.D = w * w * m, 2 * self.params.zeta * w * m
        self.reference: Brake = braking(t, terms, self.tau_max, self.params.stop_time_s)

    def _torque(self, t: float, terms: NominalTerms, estimate: np.ndarray | None) -> np.ndarray:
        q_ref, dq_ref, ddq_ref = self.reference.sample(t)
        bias = terms.Cdq + terms.G + terms.friction
        return terms.M @ ddq_ref + bias + self.K * (q_ref - terms.q) + self.D * (dq_ref - terms.dq)
