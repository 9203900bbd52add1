"""Category-2-like controlled stop: decelerate along the path, stay powered, hold with the task gains."""

from __future__ import annotations

from dataclasses import dataclass

from bdob_gym.reactions.base import check_positive
from bdob_gym.reactions.tracking import BrakeTracking


class Cat2Stop(BrakeTracking):
    """A category-2-like stop (ISO 10218-1, IEC 60204-1: a controlled stop with power left on the drives):
    decelerate along the path to standstill, then hold the position under the task's own gains.

    Law: the braking reference `Brake` (tangent to the path at the stop, standstill within
    ``stop_time_s`` under the torque limits, `bdob_gym.reactions.tracking`), tracked by the task's
    computed-torque law at the task's bandwidth (``omega_n=None``, 30 rad/s by default) with the task's
    integral continuing unchanged:

        tau = M (q''_ref + 3 w e' + 3 w^2 e + w^3 int e) + C q' + G + tau_f

    Against `brake_hold` it brakes more gently (0.3 s) and holds about (100/30)^2 = 11 times less stiffly.

    Params:
        stop_time_s: time to decelerate to standstill, s.
        omega_n: bandwidth, rad/s; None: the task controller's.
    """

    name = "cat2"

    @dataclass(frozen=True)
    class Params:
        stop_time_s: float = 0.3
        omega_n: float | None = None

        def __post_init__(self) -> None:
            check_positive("cat2", "stop_time_s", self.stop_time_s)
            if self.omega_n is not None:
                check_positive("cat2", "omega_n", self.omega_n)

    def omega_n(self, task_omega_n: float) -> float:
        return task_omega_n if self.params.omega_n is None else self.params.omega_n
