"""Robots: the catalogue (`make`, `names`), a user's own arm (`from_mjcf`, `register`, `resolve`), the
checks an arm must pass before it is benchmarked (`check_robot`), and the MuJoCo scene built around it.

    >>> from bdob_gym import robots
    >>> robots.make("iiwa")                       # a catalogue arm (any capitalisation)
    >>> robots.make("path/to/arm.xml")            # your own arm, from its MJCF file
    >>> robots.register("my_arm", "path/to/arm.xml")
    >>> print(robots.check_robot("my_arm"))       # dynamics, actuators, limits, exact-model residual
"""

from typing import Any

from bdob_gym.robots.catalogue import from_mjcf
from bdob_gym.robots.registry import ENTRY_POINT_GROUP, canonical_name, names, register, resolve, unregister
from bdob_gym.robots.robot import Robot

make = resolve
"""`resolve` under the name the catalogue has always had."""

_CHECK = ("CheckReport", "CheckResult", "check_robot")


def __getattr__(name: str) -> Any:
    # `bdob_gym.robot_check` (which runs a simulation: it stands above this package) is imported on first
    # use: it is also run as a script (``python -m bdob_gym.robot_check``), which must not find it imported
    # already; the report types are `bdob_gym.check_report`'s
    if name in ("CheckReport", "CheckResult"):
        from bdob_gym import check_report

        return getattr(check_report, name)
    if name in _CHECK:
        from bdob_gym import robot_check

        return getattr(robot_check, name)
    raise AttributeError(f"module 'bdob_gym.robots' has no attribute {name!r}")


__all__ = [
    "ENTRY_POINT_GROUP",
    "CheckReport",
    "CheckResult",
    "Robot",
    "canonical_name",
    "check_robot",
    "from_mjcf",
    "make",
    "names",
    "register",
    "resolve",
    "unregister",
]
