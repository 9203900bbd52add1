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

        tau = M q''_ref + C q' + G + tau_f + tau_i + K e + D e',
        K = k diag(tau_max) / (1 rad),  D = 2 zeta sqrt(K diag(M(q_0)))

    ``tau_i`` is the task controller's integral torque at the stop (its learned model error, `Reaction`),
    held constant; no integral of its own, which would wind up against a push, so what the model's gravity
    error changes away from the stop pose leaves a static offset of about dG / K. The stiffness is scaled to
    each joint's torque limit (``k`` = ``stiffness_per_rad``, default 2: twice the limit per radian, so a
    push of 15 N m moves a joint of 80 N m by 0.09 rad), not to its inertia, which would make light
    wrist joints limp; brake_hold's position gain 3 w^2 M_ii is 100 to 1000 times stiffer.

    Params:
        stiffness_per_rad: k, joint stiffness as a share of tau_max per radian, 1/rad.
        zeta: damping ratio.
        stop_time_s: braking time, s.
    """

    name = "compliant_hold"

    @dataclass(frozen=True)
    class Params:
        stiffness_per_rad: float = 2.0
        zeta: float = 1.0
        stop_time_s: float = 0.3

        def __post_init__(self) -> None:
            for name in ("stiffness_per_rad", "zeta", "stop_time_s"):
                check_positive("compliant_hold", name, getattr(self, name))

    def start(self, t: float, terms: NominalTerms, estimate: np.ndarray | None = None) -> None:
        super().start(t, terms, estimate)
        self.K = self.params.stiffness_per_rad * self.tau_max
        self.D = 2 * self.params.zeta * np.sqrt(self.K * np.diag(terms.M))
        self.reference: Brake = braking(t, terms, self.tau_max, self.params.stop_time_s)

    def _torque(self, t: float, terms: NominalTerms, estimate: np.ndarray | None) -> np.ndarray:
        q_ref, dq_ref, ddq_ref = self.reference.sample(t)
        bias = terms.Cdq + terms.G + terms.friction + self.tau_learned
        return terms.M @ ddq_ref + bias + self.K * (q_ref - terms.q) + self.D * (dq_ref - terms.dq)
