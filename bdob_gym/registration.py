"""Environment ids, registered with Gymnasium on ``import bdob_gym`` (no heavy imports here)."""

from __future__ import annotations

import gymnasium as gym

STOP_SIGNAL = "bdob_gym.envs.stop_signal:StopSignalEnv"

ENVIRONMENTS: dict[str, dict] = {
    # The paper's simulation (section 4.1): planar2 holding home, a 5 kg payload the model lacks, a contact on
    # a random point of link 1 at 1.005 s.
    "bdob_gym/Planar2Hold-v0": dict(
        entry_point=STOP_SIGNAL,
        max_episode_steps=2000,
        kwargs=dict(
            robot="planar2", task="hold", model_error="paper_sim", sensors="ideal", contacts="paper_sim"
        ),
    ),
    # The paper's experiment (section 4.2): keti7 on its cycle, ~30 % mass and inertia error, torque offsets.
    "bdob_gym/Keti7Cycle-v0": dict(
        entry_point=STOP_SIGNAL,
        max_episode_steps=8000,
        kwargs=dict(
            robot="keti7", task="paper_cycle", model_error="paper", sensors="realistic", contacts="transient"
        ),
    ),
}
for _name, _robot in (
    ("Panda", "panda"),
    ("Iiwa", "iiwa"),
    ("UR5e", "ur5e"),
    ("Kinova3", "kinova3"),
    ("Jaco", "jaco"),
):
    ENVIRONMENTS[f"bdob_gym/{_name}PickPlace-v0"] = dict(
        entry_point=STOP_SIGNAL,
        max_episode_steps=10000,
        kwargs=dict(
            robot=_robot, task="pick_place", model_error="moderate", sensors="realistic", contacts="mixed"
        ),
    )


REACH = "bdob_gym.envs.reach:ReachEnv"
ENVIRONMENTS["bdob_gym/PandaReach-v0"] = dict(
    entry_point=REACH, max_episode_steps=200, kwargs=dict(robot="panda")
)
ENVIRONMENTS["bdob_gym/Keti7Reach-v0"] = dict(
    entry_point=REACH, max_episode_steps=200, kwargs=dict(robot="keti7", model_error="paper")
)


# robosuite tasks (bdob_gym.integrations.robosuite): robosuite is imported only when one is made, and it is
# the optional extra bdob-gym[robosuite] (without it, making one fails with one line naming the extra).
ROBOSUITE = "bdob_gym.integrations.robosuite.env:RobosuiteEnv"
for _task in ("Lift", "Stack", "Door"):
    for _robot in ("Panda", "IIWA", "UR5e", "Kinova3", "Jaco"):
        ENVIRONMENTS[f"bdob_gym/Robosuite{_task}-{_robot}-v0"] = dict(
            entry_point=ROBOSUITE, max_episode_steps=500, kwargs=dict(task=_task, robot=_robot)
        )


def register_all() -> None:
    for env_id, spec in ENVIRONMENTS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, **spec)
