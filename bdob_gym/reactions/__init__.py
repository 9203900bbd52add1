"""Stop reactions: what the arm does once a detector stops it (one file per reaction).

    brake_hold      stiff brake to standstill, then hold (the default)
    cat0            category-0-like: drive torque off, brakes on
    cat2            category-2-like: controlled stop that stays powered, hold with the task gains
    reflex          Haddadin et al. 2008: gravity compensation, or drive along the estimated tau_ext
    retreat         admittance retreat along the estimated tau_ext, then hold
    compliant_hold  brake, then hold with a low joint stiffness

``make(name, robot, **params)`` builds one; ``names()`` lists the built-ins and the plug-ins registered
under the entry-point group ``bdob_gym.reactions``. See docs/reactions.md.
"""

from bdob_gym.reactions.base import Reaction, TaskHandover, gravity
from bdob_gym.reactions.registry import DEFAULT, make, names, reaction_class
from bdob_gym.reactions.tracking import Brake

__all__ = ["DEFAULT", "Brake", "Reaction", "TaskHandover", "gravity", "make", "names", "reaction_class"]
