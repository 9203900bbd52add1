"""Checking and identifying an arm's dynamic model from collision-free logs.

    >>> from bdob_gym import identification, robots
    >>> robot = robots.make("keti7")
    >>> print(identification.check_model(robot, [log]).to_text())   # how wrong is the nominal model?
    >>> fit = identification.identify(robot, [log])                 # fit it (held-out report in fit.holdout)
    >>> fit.write_mjcf("keti7_identified.xml")                      # an MJCF that robots.resolve loads

- `check_model` (`check`): the nominal model's inverse-dynamics residual on a log, per joint, at
  standstill, and its worst 1 s stretch.
- `identify` (`regressor`): link inertial parameters (Pinocchio's joint torque regressor), rotor inertia,
  viscous and Coulomb friction and torque offsets by least squares under the pseudo-inertia LMI (`lmi`,
  `inertia`), with a prior toward the nominal model; the result, `Identified` (`identified`), writes them
  into a copy of the MJCF (`Identified.write_mjcf`, `mjcf_write`).
- `prepare` (`signals`): a log on an even grid with q'' from a Savitzky-Golay derivative.
"""

from bdob_gym.identification.check import ModelCheck, check_model
from bdob_gym.identification.identified import HoldoutReport, Identified, LinkParameters
from bdob_gym.identification.inertia import Consistency, consistency, pseudo_inertia
from bdob_gym.identification.mjcf_write import write_identified_mjcf
from bdob_gym.identification.regressor import identify, parameter_names, regressor
from bdob_gym.identification.signals import Rows, prepare

__all__ = [
    "Consistency",
    "HoldoutReport",
    "Identified",
    "LinkParameters",
    "ModelCheck",
    "Rows",
    "check_model",
    "consistency",
    "identify",
    "parameter_names",
    "prepare",
    "pseudo_inertia",
    "regressor",
    "write_identified_mjcf",
]
