"""Hardening of the environments' inputs: reset options, stop-signal actions, and what ``bdob-gym train``
accepts as an environment. Each bad input fails at once with a message naming what was wrong."""

from dataclasses import fields

import numpy as np
import pytest

from bdob_gym.envs import ReachEnv, StopSignalEnv


@pytest.fixture(scope="module")
def stop_env():
    return StopSignalEnv("planar2", task="hold", contacts="off", default_steps=50)


@pytest.fixture(scope="module")
def reach_env():
    return ReachEnv("planar2", contacts="off")


@pytest.fixture(params=["stop_signal", "reach"])
def env(request, stop_env, reach_env):
    return stop_env if request.param == "stop_signal" else reach_env


def _same_model_error(a, b) -> bool:
    return all(np.array_equal(getattr(a, f.name), getattr(b, f.name)) for f in fields(a))


def test_an_unknown_reset_option_is_named_with_the_known_ones(env):
    with pytest.raises(ValueError, match=r"unknown reset option 'plant_sed'.*known: plant_seed"):
        env.reset(seed=0, options={"plant_sed": 3})
    with pytest.raises(ValueError, match="options must be a dict"):
        env.reset(seed=0, options=[("plant_seed", 3)])
    env.reset(seed=0, options={})  # Gymnasium's env_checker resets with empty options


@pytest.mark.parametrize("plant_seed", [-1, "x", 1.5, True, np.float64(2.0), [3]])
def test_a_bad_plant_seed_names_the_option(env, plant_seed):
    with pytest.raises(ValueError, match=r'options\["plant_seed"\] must be a non-negative integer'):
        env.reset(seed=0, options={"plant_seed": plant_seed})


def test_a_numpy_integer_plant_seed_is_the_same_robot_as_the_int(env):
    env.reset(seed=0, options={"plant_seed": 3})
    as_int = env.sim.model_error
    env.reset(seed=1, options={"plant_seed": np.uint16(3)})
    assert _same_model_error(env.sim.model_error, as_int)


def test_reach_reset_honours_plant_seed(reach_env):
    # the option replaces robot_seed for the episode: the robot of robot_seed=5, whatever the reset seed
    reach_env.reset(seed=1, options={"plant_seed": 5})
    from_option = reach_env.sim.model_error
    other = ReachEnv("planar2", contacts="off", robot_seed=5)
    other.reset(seed=2)
    assert _same_model_error(from_option, other.sim.model_error)
    reach_env.reset(seed=1)  # without the option: robot_seed's robot again
    assert not _same_model_error(reach_env.sim.model_error, from_option)


ACCEPTED = [0, 1, True, False, np.int64(1), np.uint8(0), np.bool_(True), np.array(1), np.array(False)]
REFUSED = [
    np.nan,
    np.inf,
    -np.inf,
    None,
    1 + 0j,
    np.complex128(1),
    np.array(1 + 0j),
    2,
    -1,
    np.int64(2),
    0.5,
    1.0,
    np.float64(0.0),
    np.array([1]),
    np.array([0, 1]),
    "1",
]


@pytest.mark.parametrize("action", ACCEPTED, ids=repr)
def test_stop_signal_takes_exactly_0_or_1(stop_env, action):
    stop_env.reset(seed=0)
    _, _, _, _, info = stop_env.step(action)
    assert info["stopped"] == bool(action)


@pytest.mark.parametrize("action", REFUSED, ids=repr)
def test_stop_signal_refuses_every_other_action_by_name(stop_env, action):
    stop_env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be 0 or 1, got "):
        stop_env.step(action)
    assert not stop_env.action_space.contains(action)  # the same set Discrete(2) holds


def test_train_refuses_an_environment_that_is_not_a_reach_task(tmp_path, capsys):
    from bdob_gym.cli import main
    from bdob_gym.rl.cli import REACH_ENVS
    from bdob_gym.rl.train import TrainConfig, reach_env_ids

    assert set(REACH_ENVS) <= set(reach_env_ids())  # the CLI's help lists environments train accepts
    with pytest.raises(ValueError, match=r"env_id 'bdob_gym/Planar2Hold-v0' is not a reach environment"):
        TrainConfig(env_id="bdob_gym/Planar2Hold-v0")
    out = tmp_path / "run"
    code = main(["train", "--env", "bdob_gym/PandaPickPlace-v0", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err
    assert "bdob_gym/PandaPickPlace-v0" in err and "bdob_gym/PandaReach-v0" in err
    assert "Traceback" not in err
    assert not out.exists()


def test_robosuite_env_refuses_an_unknown_reset_option():
    pytest.importorskip("robosuite")
    import gymnasium as gym

    env = gym.make("bdob_gym/RobosuiteLift-Panda-v0").unwrapped
    try:
        with pytest.raises(ValueError, match="unknown reset option 'plant_sed'"):
            env.reset(seed=0, options={"plant_sed": 3})
        with pytest.raises(ValueError, match=r'options\["plant_seed"\]'):
            env.reset(seed=0, options={"plant_seed": -1})
    finally:
        env.close()
