"""Moved to `bdob_gym.check_report`, `bdob_gym.robot_check`; kept for one release (a thin re-export, so
that external code and pickles that name ``bdob_gym.robots.check`` keep working). Import from the new
path."""

from __future__ import annotations

from bdob_gym.check_report import (
    CheckReport,
    CheckResult,
    Status,
    one_line,
)
from bdob_gym.robot_check import (  # noqa: F401
    CHECKS,
    RESIDUAL_SHARE,
    TRACKING_TOL_RAD,
    _actuation,
    _actuators,
    _compare,
    _dynamics,
    _limits,
    _motion,
    _span,
    _worst,
    add_arguments,
    check_robot,
    main,
    run,
)

if __name__ == "__main__":
    import sys

    sys.exit(main())

__all__ = [
    "CHECKS",
    "RESIDUAL_SHARE",
    "TRACKING_TOL_RAD",
    "CheckReport",
    "CheckResult",
    "Status",
    "add_arguments",
    "check_robot",
    "main",
    "one_line",
    "run",
]
