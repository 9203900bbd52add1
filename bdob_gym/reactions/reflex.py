"""The torque reflex: gravity compensation, or driving along the estimated external torque."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bdob_gym.nominal import NominalTerms
from bdob_gym.reactions.base import Reaction, check_positive, deadband, gravity

MODES = ("gravity", "torque")


class Reflex(Reaction):
    """The torque reflex of Haddadin et al., IROS 2008, "Collision detection and reaction: a contribution
    to safe physical human-robot interaction" (also Haddadin et al., T-RO 2017, section VIII).

    Law, for ``time_limit_s`` after the stop:

        mode "gravity" (strategy 2, zero-gravity torque control):  tau = G(q) + tau_f(q') + tau_i
        mode "torque"  (strategy 3, reflex):                       tau = G(q) + tau_f(q') + tau_i + K_r r_d

    with the nominal G and friction, ``tau_i`` the task controller's integral torque at the stop (what it
    had learned of the model's gravity error, `Reaction`), and ``r_d`` the detector's estimate of the
    external joint torque beyond a dead band of +-``deadband`` N m per joint (``gain`` = K_r,
    dimensionless): a sensor offset of 2 N m fed back at K_r = 1 would spin a light wrist joint into its
    limit within 0.2 s. The arm floats, so a push moves it, and with ``torque`` it is driven
    away along r. Without a per-joint estimate the ``torque`` mode acts as ``gravity``. After the time
    limit the arm holds the position it reached with a soft PD, ``tau = G + tau_f + diag(M(q_0))
    (w^2 (q_h - q) - 2 w q')`` at ``hold_omega_n`` (rad/s), so that it does not drift for ever on the
    model's gravity error.

    Params:
        mode: ``"gravity"`` or ``"torque"``.
        gain: K_r, used by ``torque``.
        time_limit_s: duration of the reflex, s.
        hold_omega_n: bandwidth of the hold after it, rad/s.
        deadband: dead band on the estimate, N m.
    """

    name = "reflex"
    follows_estimate = True

    @dataclass(frozen=True)
    class Params:
        mode: str = "torque"
        gain: float = 1.0
        time_limit_s: float = 0.5
        hold_omega_n: float = 10.0
        deadband: float = 3.0

        def __post_init__(self) -> None:
            if self.mode not in MODES:
                raise ValueError(f"reflex: mode must be one of {', '.join(MODES)}, got {self.mode!r}")
            check_positive("reflex", "gain", self.gain, allow_zero=True)
            check_positive("reflex", "time_limit_s", self.time_limit_s)
            check_positive("reflex", "hold_omega_n", self.hold_omega_n)
            check_positive("reflex", "deadband", self.deadband, allow_zero=True)

    def start(self, t: float, terms: NominalTerms, estimate: np.ndarray | None = None) -> None:
        super().start(t, terms, estimate)
        self.M_diag = np.diag(terms.M).copy()
        self.q_hold: np.ndarray | None = None

    def _torque(self, t: float, terms: NominalTerms, estimate: np.ndarray | None) -> np.ndarray:
        tau = gravity(terms) + terms.friction + self.tau_learned
        if t - self.t0 < self.params.time_limit_s:
            if self.params.mode == "torque" and estimate is not None:
                tau += self.params.gain * deadband(estimate, self.params.deadband)
            return tau
        if self.q_hold is None:
            self.q_hold = terms.q.copy()
        w = self.params.hold_omega_n
        return tau + self.M_diag * (w * w * (self.q_hold - terms.q) - 2 * w * terms.dq)
