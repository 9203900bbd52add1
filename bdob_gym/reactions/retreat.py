"""Admittance retreat away from the contact, then hold."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bdob_gym.nominal import NominalTerms
from bdob_gym.reactions.base import Reaction, check_positive, deadband


class Retreat(Reaction):
    """Admittance retreat (Haddadin et al., IROS 2008, and T-RO 2017, section VIII: the arm gives way along
    the estimated external torque, then stops).

    Law, for ``retreat_s`` after the stop, a joint velocity reference from the detector's estimate r of the
    external torque,

        q'_ref = K_a r_d, scaled down as a whole so that max_i |q'_ref,i| <= v_max

    with r_d the estimate beyond a dead band of +-``deadband`` N m per joint (against its standing
    offsets); without a per-joint estimate, back along the path, ``q'_ref = -v_max q'_0 / max_i |q'_0,i|``.
    It is tracked under the torque limits by a velocity loop on the nominal model,

        tau = M (K_v (q'_ref - q')) + C q' + G + tau_f + tau_i

    then it holds the position reached, ``tau = M (w^2 (q_h - q) - 2 w q') + C q' + G + tau_f + tau_i``
    (``tau_i``: the task controller's integral torque at the stop, its learned model error, `Reaction`).
    Since r falls as the arm leaves the contact, the retreat ends by itself once the force is gone.

    Params:
        gain: K_a, rad/s per N m.
        v_max: fastest joint speed of the retreat, rad/s.
        retreat_s: duration of the retreat, s.
        velocity_gain: K_v, 1/s.
        hold_omega_n: bandwidth of the hold, rad/s.
        deadband: dead band on the estimate, N m.
    """

    name = "retreat"
    follows_estimate = True

    @dataclass(frozen=True)
    class Params:
        gain: float = 0.03
        v_max: float = 0.5
        retreat_s: float = 0.5
        velocity_gain: float = 60.0
        hold_omega_n: float = 30.0
        deadband: float = 3.0

        def __post_init__(self) -> None:
            for name in ("gain", "v_max", "retreat_s", "velocity_gain", "hold_omega_n"):
                check_positive("retreat", name, getattr(self, name))
            check_positive("retreat", "deadband", self.deadband, allow_zero=True)

    def start(self, t: float, terms: NominalTerms, estimate: np.ndarray | None = None) -> None:
        super().start(t, terms, estimate)
        peak = float(np.max(np.abs(self.dq0)))
        self.fallback = -self.params.v_max * self.dq0 / peak if peak > 1e-6 else np.zeros(self.robot.dof)
        self.q_hold: np.ndarray | None = None

    def velocity_reference(self, estimate: np.ndarray | None) -> np.ndarray:
        """q'_ref (rad/s) during the retreat."""
        if estimate is None:
            return self.fallback
        v = self.params.gain * deadband(estimate, self.params.deadband)
        peak = float(np.max(np.abs(v)))
        return v * (self.params.v_max / peak) if peak > self.params.v_max else v

    def _torque(self, t: float, terms: NominalTerms, estimate: np.ndarray | None) -> np.ndarray:
        bias = terms.Cdq + terms.G + terms.friction + self.tau_learned
        if t - self.t0 < self.params.retreat_s:
            dv = self.params.velocity_gain * (self.velocity_reference(estimate) - terms.dq)
            return terms.M @ dv + bias
        if self.q_hold is None:
            self.q_hold = terms.q.copy()
        w = self.params.hold_omega_n
        return terms.M @ (w * w * (self.q_hold - terms.q) - 2 * w * terms.dq) + bias
