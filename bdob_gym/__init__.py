"""bdob-gym: a testbed for proprioceptive human-robot collision detection under model error.

Flow of one control step (see STYLE.md): plant (MuJoCo, true parameters) -> sensors -> signals
-> detector (nominal Pinocchio model) -> stop signal -> reaction (controller).
"""

__version__ = "0.1.0"

from bdob_gym.registration import register_all as _register_all

_register_all()
