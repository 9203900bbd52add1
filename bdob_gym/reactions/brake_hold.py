"""Stiff brake and hold: the default stop reaction."""

from __future__ import annotations

from dataclasses import dataclass

from bdob_gym.reactions.base import check_positive
from bdob_gym.reactions.tracking import BrakeTracking


class BrakeHold(BrakeTracking):
    """A category-1-like stop that stays powered: brake under control to standstill, then hold stiffly
    (Haddadin et al., IROS 2008, strategy 1).

    Law: the braking reference `Brake` (standstill within ``stop_time_s`` under the torque limits, then the
    position it stopped at, `bdob_gym.reactions.tracking`) tracked by the task's computed-torque law at a
    stiff bandwidth ``omega_n`` (default 100 rad/s, against the task's 30; ``omega_n dt = 0.1`` at 1 ms keeps
    the discrete poles well damped), its integral taken over from the task controller:

        tau = M (q''_ref + 3 w e' + 3 w^2 e + w^3 int e) + C q' + G + tau_f,   e = q_ref - q

    Stiff holding keeps the arm where it stopped, which also keeps a clamped body part clamped.

    Params:
        stop_time_s: time to brake to standstill, s (lengthened when the torque limits need it).
        omega_n: bandwidth of braking and holding, rad/s.
    """

    name = "brake_hold"

    @dataclass(frozen=True)
    class Params:
        stop_time_s: float = 0.2
        omega_n: float = 100.0

        def __post_init__(self) -> None:
            check_positive("brake_hold", "stop_time_s", self.stop_time_s)
            check_positive("brake_hold", "omega_n", self.omega_n)

    def omega_n(self, task_omega_n: float) -> float:
        return self.params.omega_n
