"""robosuite tasks as Gymnasium environments with bdob-gym's human-like contacts, sensors and detectors.

    import gymnasium as gym
    import bdob_gym
    env = gym.make("bdob_gym/RobosuiteLift-Panda-v0", detector="bdob", thresholds=2.0)

or `make` (the same, any of `TASKS` x `ROBOTS`). robosuite is an optional extra,
``pip install "bdob-gym[robosuite]"``: without it, importing this package (making one of its ids, running a
``robosuite/<Task>`` scenario) fails with one line naming the extra. robosuite itself is imported when a
task is built (seconds); ``import bdob_gym`` registers the ids without it.
"""

# ruff: noqa: E402 - the imports follow the check that robosuite is installed

from bdob_gym.integrations import require

require("robosuite", extra="robosuite", purpose="the robosuite tasks (Lift, Stack, Door)")

from bdob_gym.integrations.robosuite.env import (
    CONTROLLERS,
    DEFAULT_STEPS,
    ROBOTS,
    TASKS,
    RobosuiteEnv,
)
from bdob_gym.integrations.robosuite.factory import (
    WanderPolicy,
    calibrate,
    env_id,
    make,
    record,
    wander_policy,
)
from bdob_gym.integrations.robosuite.task import controller_config, isolated_global_numpy, task_class

__all__ = [
    "CONTROLLERS",
    "DEFAULT_STEPS",
    "ROBOTS",
    "TASKS",
    "RobosuiteEnv",
    "WanderPolicy",
    "calibrate",
    "controller_config",
    "env_id",
    "isolated_global_numpy",
    "make",
    "record",
    "task_class",
    "wander_policy",
]
