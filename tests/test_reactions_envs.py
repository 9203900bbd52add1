"""Reactions in every environment family: the reach environment takes ``reaction=`` and feeds the
detector's estimate to it; ``bdob-gym train --reaction`` checks the name before anything starts."""

import gymnasium as gym
import numpy as np

from bdob_gym import detectors
from bdob_gym.cli import main
from bdob_gym.detectors import StopRule
from bdob_gym.envs.safety import SafetyStop
from bdob_gym.reactions.reflex import Reflex


def test_reach_env_stops_with_the_reflex_fed_the_monitors_estimate():
    env = gym.make("bdob_gym/PandaReach-v0", reaction="reflex", contacts="off")
    robot = env.unwrapped.robot
    # thresholds far below the model error's residual: the first samples alarm
    det = detectors.make("rob", robot, stop=StopRule(thresholds=np.full(robot.dof, 1e-6)))
    env = SafetyStop(env, det, hold_s=0.5)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(robot.dof, dtype=np.float32))
    controller = env.unwrapped.sim.controller
    assert info["stops"] == 1 and info["false_stops"] == 1 and info["cost_false_stop"] == 1.0
    assert isinstance(controller.active, Reflex)
    estimate = env.monitor.estimate
    assert estimate is not None and estimate.shape == (robot.dof,) and np.any(estimate != 0)
    env.close()


def test_train_refuses_an_unknown_reaction_before_it_starts(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--reaction", "hover", "--timesteps", "10", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "unknown reaction name 'hover'" in err and "Traceback" not in err
    assert not out.exists()
    code = main(["train", "--reaction", "reflex", "--env-kwargs", '{"reaction": "cat0"}', "--out", str(out)])
    assert code == 2 and "--reaction reflex conflicts" in capsys.readouterr().err
