"""The stop-signal environments: Gymnasium and SB3 checks, seeding, pickling, vector envs, rendering."""

import os
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import bdob_gym
from bdob_gym import detectors
from bdob_gym.envs import DetectorPolicy, StopSignalEnv, split_observation
from bdob_gym.registration import ENVIRONMENTS, ROBOSUITE

IDS = list(ENVIRONMENTS)


def test_ids_are_registered_on_import():
    assert bdob_gym.__version__
    expected = {
        "Planar2Hold",
        "Keti7Cycle",
        "PandaPickPlace",
        "IiwaPickPlace",
        "UR5ePickPlace",
        "Kinova3PickPlace",
        "JacoPickPlace",
    }
    assert {f"bdob_gym/{name}-v0" for name in expected} <= set(gym.registry)


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_and_sb3_checkers_pass(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    if ENVIRONMENTS[env_id]["entry_point"] == ROBOSUITE:
        pytest.importorskip("robosuite")  # the robosuite extra (not in the base install's test run)
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    env.close()


def rollout(env, seed, steps, action=0):
    obs, _ = env.reset(seed=seed)
    trace = [obs]
    infos = []
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(action)
        trace.append(np.append(obs, reward))
        infos.append(info)
        if terminated or truncated:
            break
    return trace, infos


def test_same_seed_same_episode_and_different_seed_differs():
    env = gym.make("bdob_gym/PandaPickPlace-v0")
    a, _ = rollout(env, 3, 300)
    b, _ = rollout(env, 3, 300)
    c, _ = rollout(env, 4, 300)
    assert all(np.array_equal(x, y, equal_nan=True) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[-1], c[-1])


def test_environment_pickles_and_continues_identically():
    env = gym.make("bdob_gym/Keti7Cycle-v0")
    env.reset(seed=1)
    for _ in range(50):
        env.step(0)
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(50):
        a = env.step(0)[0]
        b = clone.step(0)[0]
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_environments(mode):
    envs = gym.make_vec("bdob_gym/Planar2Hold-v0", num_envs=2, vectorization_mode=mode)
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, 9)
    obs, reward, *_ = envs.step(np.array([0, 0]))
    assert reward.shape == (2,) and np.all(np.isfinite(obs))
    envs.close()


def test_paper_simulation_contact_and_labels():
    env = gym.make("bdob_gym/Planar2Hold-v0")
    _, infos = rollout(env, 0, 2000)
    touching = [i for i in infos if i["contact"]]
    assert touching, "the paper's contact on link 1 happens"
    first = touching[0]
    assert first["link"] == "link1" and first["contact_kind"] == "transient" and first["collision"]
    assert 1.005 <= first["contact_onset"] <= 1.1
    assert max(i["contact_force_peak"] for i in infos) > 1.0
    assert np.abs(first["tau_ext"][0]) > 0 and first["tau_ext"][1] == pytest.approx(0.0, abs=1e-9)
    assert all(i["cost"] == i["cost_force_excess"] + i["cost_false_stop"] for i in infos)


def test_a_detector_stops_the_arm_and_a_needless_stop_costs():
    env = gym.make("bdob_gym/Planar2Hold-v0")
    obs, _ = env.reset(seed=0)
    policy = DetectorPolicy(detectors.make("bdob", "planar2", stop=detectors.StopRule(thresholds=[1.0, 1.0])))
    action = policy.reset(obs)
    infos = []
    for _ in range(2000):
        obs, _, terminated, truncated, info = env.step(action)
        infos.append(info)
        action = policy(obs)
        if terminated or truncated:
            break
    stops = [i for i in infos if i["stopped"]]
    assert stops and stops[0]["stop_time"] > 1.005  # stopped after the contact, not before
    assert terminated and sum(i["cost_false_stop"] for i in infos) == 0
    # stopping at once, with no contact, is a false stop
    env.reset(seed=0)
    _, _, _, _, info = env.step(1)
    assert info["cost_false_stop"] == 1.0 and info["cost"] >= 1.0


def test_observation_layout():
    env = StopSignalEnv("keti7", contacts="off", sensors="ideal", model_error="exact")
    obs, _ = env.reset(seed=0)
    parts = split_observation(obs, 7)
    assert parts["dt"] == pytest.approx(1e-3)
    np.testing.assert_allclose(parts["q"], env.robot.home)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"model_error": "terrible"}, "unknown model error preset"),
        ({"sensors": "perfect"}, "unknown sensor preset"),
        ({"contacts": -1.0}, "contacts rate must be a non-negative"),
        ({"contacts": "some"}, "unknown contacts preset"),
        ({"speed": "ludicrous"}, "unknown speed"),
        ({"task": "dance"}, "unknown task"),
        ({"robot": "r2d2"}, "unknown robot name"),
    ],
)
def test_bad_arguments_name_the_argument(kwargs, message):
    with pytest.raises(ValueError, match=message):
        StopSignalEnv(**kwargs)


def test_bad_action_is_a_clear_error():
    env = StopSignalEnv("planar2", contacts="off")
    env.reset(seed=0)
    for action in (2, np.array([0, 1]), 0.5):
        with pytest.raises(ValueError, match="action must be 0"):
            env.step(action)


def _egl_available() -> bool:
    try:
        import mujoco

        os.environ.setdefault("MUJOCO_GL", "egl")
        renderer = mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 8, 8)
        renderer.close()
        return True
    except Exception:
        return False


@pytest.mark.skipif(not _egl_available(), reason="no EGL on this machine")
def test_renders_a_frame_headless():
    env = gym.make("bdob_gym/Keti7Cycle-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and frame.std() > 1.0


@pytest.mark.parametrize("env_id", ["bdob_gym/PandaReach-v0", "bdob_gym/Keti7Reach-v0"])
def test_reach_environments_pass_the_checkers(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)


def test_safety_stop_overrides_the_policy_while_the_stop_holds():
    from bdob_gym.envs import SafetyStop

    base = gym.make("bdob_gym/PandaReach-v0", contacts="off", model_error="exact", sensors="ideal")
    # a hair-trigger detector: the first motion stops the arm
    rule = detectors.StopRule(thresholds=np.full(7, 1e-3))
    env = SafetyStop(base, detectors.make("torque_threshold", "panda", stop=rule), hold_s=0.3)
    env.reset(seed=0)
    push = np.ones(7)
    _, _, _, _, info = env.step(push)
    assert info["stops"] >= 1 and info["false_stops"] >= 1 and info["cost"] >= 1
    q_held = env.unwrapped.sim.plant.q
    _, _, _, _, info = env.step(push)  # 20 ms later: still inside the 0.3 s hold
    assert info["action_overridden"]
    assert np.max(np.abs(env.unwrapped.sim.plant.q - q_held)) < 0.01  # full-speed command, yet held
    with pytest.raises(ValueError, match="SafetyStop wraps a ReachEnv"):
        SafetyStop(gym.make("bdob_gym/Planar2Hold-v0"), detectors.make("rob", "planar2"))
