"""Robot catalogue (`make`, `names`, `from_mjcf`) and the MuJoCo scene built around an arm."""

from bdob_gym.robots.catalogue import from_mjcf, make, names
from bdob_gym.robots.robot import Robot

__all__ = ["Robot", "from_mjcf", "make", "names"]
