"""Category-0-like stop: drive torque off at once, brakes on."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bdob_gym.nominal import NominalTerms
from bdob_gym.reactions.base import Reaction, check_positive


class Cat0Stop(Reaction):
    """A category-0-like stop (ISO 10218-1, IEC 60204-1: power removed from the drives at once, the
    holding brakes stop the arm).

    Law: no drive torque; after the brakes' engagement time ``engage_s`` each joint brake acts as a large
    viscous torque limited by its slip torque,

        tau = 0                                   for t - t_0 < engage_s
        tau_i = -clip(B_i q'_i, -tau_b,i, tau_b,i) after, with B_i = b M_nom,ii(q_0), tau_b,i = k tau_max,i

    ``b`` (``damping_per_s``, default 300 1/s) sets the brake's time constant 1/b = 3.3 ms, which a 1 ms
    control loop still applies stably (b dt < 2); ``k`` (``brake_torque_ratio``, default 0.5) the brake's
    torque against the drive's limit. There is no gravity compensation: a viscous brake lets a joint that
    carries gravity creep at about G_i / B_i, a few mrad/s on keti7 and panda.

    Params:
        engage_s: time from the stop to the brakes gripping, s (default 0.02: 10-30 ms is typical of
            spring-applied holding brakes).
        damping_per_s: brake damping per unit of joint inertia, 1/s.
        brake_torque_ratio: brake slip torque as a share of ``tau_max``.
    """

    name = "cat0"

    @dataclass(frozen=True)
    class Params:
        engage_s: float = 0.02
        damping_per_s: float = 300.0
        brake_torque_ratio: float = 0.5

        def __post_init__(self) -> None:
            check_positive("cat0", "engage_s", self.engage_s, allow_zero=True)
            check_positive("cat0", "damping_per_s", self.damping_per_s)
            check_positive("cat0", "brake_torque_ratio", self.brake_torque_ratio)
            if self.brake_torque_ratio > 1:
                raise ValueError(
                    f"cat0: brake_torque_ratio must be at most 1, got {self.brake_torque_ratio!r}"
                )

    def start(self, t: float, terms: NominalTerms, estimate: np.ndarray | None = None) -> None:
        super().start(t, terms, estimate)
        self.B = self.params.damping_per_s * np.diag(terms.M).copy()
        self.tau_brake = self.params.brake_torque_ratio * self.tau_max

    def _torque(self, t: float, terms: NominalTerms, estimate: np.ndarray | None) -> np.ndarray:
        if t - self.t0 < self.params.engage_s - 1e-12:
            return np.zeros(self.robot.dof)
        return -np.clip(self.B * terms.dq, -self.tau_brake, self.tau_brake)
