"""bdob-gym inside robosuite tasks: contacts, nominal model, detection, Gymnasium API, benchmark suite."""

from __future__ import annotations

import dataclasses
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("robosuite")

import bdob_gym  # noqa: F401 - registers the ids
from bdob_gym.contacts import ContactSpec
from bdob_gym.integrations import robosuite as brs
from bdob_gym.integrations.robosuite.factory import wander_policy
from bdob_gym.simulation.mujoco_versions import full_inertia

# One impact of a free chest (40 kg effective mass) on the upper arm at 0.6 s.
IMPACT = ContactSpec(
    onsets=(0.6,),
    mix={"transient": 1.0},
    regions=("chest",),
    links=("robot0_link4",),
    run_into_share=0.0,
    human_speed_m_s=(0.3, 0.3),
)


@pytest.fixture(scope="module")
def lift_panda():
    env = brs.RobosuiteEnv("Lift", "Panda", contacts=IMPACT)
    yield env
    env.close()


def test_ids_registered_without_importing_robosuite():
    code = (
        "import sys, gymnasium as gym, bdob_gym; "
        "ids = [i for i in gym.registry if i.startswith('bdob_gym/Robosuite')]; "
        "assert len(ids) == 15, ids; assert 'bdob_gym/RobosuiteLift-Panda-v0' in ids; "
        "assert 'robosuite' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_exact_nominal_model_is_robosuites_arm_with_its_gripper():
    env = brs.RobosuiteEnv("Lift", "Panda", model_error="exact", sensors="ideal", contacts="off")
    try:
        env.reset(seed=0)
        model, data = env.plant.model, env.plant.data
        n = env.robot.dof
        M = np.zeros((model.nv, model.nv))
        full_inertia(model, data, M)
        q, dq = data.qpos[:n].copy(), data.qvel[:n].copy()
        terms = env.nominal.terms(q, dq)
        # the arm block of MuJoCo's M (gripper fingers locked where they are) and its gravity torque
        assert np.max(np.abs(terms.M - M[:n, :n])) < 1e-8
        assert np.max(np.abs(terms.G - data.qfrc_bias[:n])) < 1e-8
        assert env.nominal.tool.mass > 0.5  # the Panda gripper
    finally:
        env.close()


def test_contact_reaches_the_arm_and_labels_it(lift_panda):
    env = lift_panda
    env.reset(seed=3)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    seen = []
    for _ in range(20):
        _, _, _, _, info = env.step(zero)
        if info["contact"]:
            seen.append(info)
    assert seen, "the scheduled impact never touched the arm"
    first = seen[0]
    assert first["collision"] and first["contact_kind"] == "transient" and first["body_region"] == "chest"
    assert 0.6 <= first["contact_onset"] < 0.7
    assert first["contact_force_peak"] > 20.0  # N
    assert np.linalg.norm(first["tau_ext"]) > 0


def test_collision_in_lift_panda_detected_by_bdob(lift_panda):
    # Calibrate on collision-free motion of the same physical robot, then test on another episode.
    rule = brs.calibrate("Lift", "Panda", "bdob", steps=40, seed=100, plant_seed=7)
    env = brs.RobosuiteEnv("Lift", "Panda", contacts=IMPACT, detector="bdob", thresholds=rule.thresholds)
    try:
        env.reset(seed=3, options={"plant_seed": 7})
        policy = wander_policy(env)
        policy.reset(np.random.default_rng(0))
        onset, stop = None, None
        for _ in range(30):
            _, _, terminated, _, info = env.step(policy())
            if info["contact"] and onset is None:
                onset = info["contact_onset"]
            if info["stop_time"] is not None and stop is None:
                stop = info["stop_time"]
                assert info["cost_false_stop"] == 0.0
            if terminated:
                break
        assert onset is not None, "no contact"
        assert stop is not None, "bdob missed the collision"
        assert onset <= stop <= onset + 0.05, (onset, stop)  # no alarm before the touch, and within 50 ms
        assert terminated  # stopped, held for hold_after_stop_s
        assert np.max(np.abs(env.plant.data.qvel[: env.robot.dof])) < 0.05  # the arm stands still
    finally:
        env.close()


def _rollout(env, seed: int, steps: int = 12):
    obs, info = env.reset(seed=seed)
    policy = wander_policy(env)
    policy.reset(np.random.default_rng(seed))
    out = [obs]
    for _ in range(steps):
        obs, reward, _, _, info = env.step(policy())
        out += [obs, np.array([reward]), info["tau_ext"], np.array([info["contact_force_peak"]])]
    return out


def test_same_seed_same_episode_and_global_random_untouched(lift_panda):
    env = lift_panda
    np.random.seed(12345)  # noqa: NPY002 - the caller's global stream, which reset must not touch
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    a, b, c = _rollout(env, 5), _rollout(env, 5), _rollout(env, 6)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))
    assert np.array_equal(np.random.get_state()[1], before)  # noqa: NPY002  # robosuite's draws did not consume the caller's


def test_check_env_sb3_and_pickle():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("bdob_gym/RobosuiteLift-Panda-v0", detector="bdob", thresholds=50.0)
    try:
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=False)
        obs, _ = env.reset(seed=4)
        assert obs.dtype == np.float32 and env.observation_space.contains(obs)
        clone = pickle.loads(pickle.dumps(env.unwrapped))
        try:
            obs2, _ = clone.reset(seed=4)
            assert np.array_equal(obs, obs2)
        finally:
            clone.close()
        assert env.spec.max_episode_steps == 500
    finally:
        env.close()


def test_truncates_at_the_time_limit():
    env = brs.make("Lift", "Panda", max_episode_steps=3, contacts="off")
    try:
        env.reset(seed=0)
        zero = np.zeros(env.action_space.shape, dtype=np.float32)
        flags = [env.step(zero)[3] for _ in range(3)]
        assert flags == [False, False, True]
    finally:
        env.close()


@pytest.mark.parametrize(
    ("task", "robot", "controller"), [("Door", "UR5e", "joint_position"), ("Stack", "Jaco", "osc")]
)
def test_other_tasks_robots_and_controllers(task, robot, controller):
    env = brs.RobosuiteEnv(task, robot, controller=controller, detector="rob", contacts="off")
    try:
        obs, _ = env.reset(seed=0)
        assert env.robot.dof == (6 if robot == "UR5e" else 7)
        for _ in range(3):
            obs, *_ = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs))
        assert env._k == 3 * env.n_substeps  # the detector saw every physics substep
    finally:
        env.close()


def test_bad_arguments_name_the_parameter():
    with pytest.raises(ValueError, match="task"):
        brs.RobosuiteEnv("Wipe", "Panda")
    with pytest.raises(ValueError, match="robot"):
        brs.RobosuiteEnv("Lift", "panda")
    with pytest.raises(ValueError, match="controller"):
        brs.RobosuiteEnv("Lift", "Panda", controller="ik")
    with pytest.raises(ValueError, match="thresholds"):
        brs.RobosuiteEnv("Lift", "Panda", thresholds=1.0)


def test_robosuite_suite_records_at_the_physics_rate():
    from bdob_gym.benchmark import episodes, suites

    suite = suites.make("robosuite-v0")
    assert {s.task for s in suite.tests} == {"robosuite/Lift", "robosuite/Stack", "robosuite/Door"}
    scenario = suite.tests[0]
    short = suites.Scenario(**{**scenario.to_dict(), "duration_s": 1.5})
    episode = episodes.run(short)
    dt = np.diff(episode.recording.t)
    assert np.allclose(dt, 0.002)
    assert len(episode.recording) == round(1.5 / 0.002)
    assert episode.contacts and episode.contacts[0].collision and episode.contacts[0].peak_force > 0
    robot, nominal = episodes.robot_and_nominal(short)
    assert nominal.tool is not None and robot.name == "panda"


def test_sensor_fault_stops_the_arm_fail_safe():
    from bdob_gym.simulation.sensors import PRESETS, FaultSpec

    faulty = dataclasses.replace(PRESETS["realistic"], faults=FaultSpec(rate_per_s=5.0, kinds=("nan",)))
    env = brs.RobosuiteEnv("Lift", "Panda", sensors=faulty, detector="bdob", thresholds=1e3, contacts="off")
    try:
        env.reset(seed=1)
        first = min(f.t_start for f in env.sensors.faults)
        zero = np.zeros(env.action_space.shape, dtype=np.float32)
        labelled = None
        for _ in range(40):
            obs, _, _, _, info = env.step(zero)
            assert np.all(np.isfinite(obs))
            if info["sensor_faults"] and labelled is None:
                labelled = info["t"]
            if info["stop_time"] is not None:
                break
        assert info["stop_time"] is not None and first <= info["stop_time"] <= first + 0.002 + 1e-9
        assert labelled is not None and labelled - env.control_dt < first <= labelled
    finally:
        env.close()


def test_runner_scores_a_robosuite_scenario(tmp_path):
    from bdob_gym.benchmark import runner, suites

    base = suites.make("robosuite-v0").tests[0]
    tiny = suites.Suite(
        "robosuite-tiny",
        "0",
        "one short Lift scenario",
        (suites.Scenario(**{**base.to_dict(), "duration_s": 1.5}),),
        calibration_episodes=1,
        calibration_s=1.5,
    )
    rows = runner.run(tiny, ["bdob"], tmp_path, progress=False)
    assert len(rows) == 1 and rows[0]["status"] == "ok", rows[0].get("error")
    row = rows[0]
    assert row["samples"] == 750 and len(row["thresholds"]) == 7
    assert row["collisions"] and "closed" in row


def test_the_stop_runs_the_chosen_reaction_fed_the_estimate():
    """``reaction="reflex"``: a stop (here a detector with thresholds below the model error's residual)
    starts the reflex, which reads the detector's per-joint estimate."""
    from bdob_gym.reactions.reflex import Reflex

    env = brs.RobosuiteEnv(
        "Lift", "Panda", detector="rob", thresholds=1e-6, contacts="off", reaction="reflex"
    )
    try:
        env.reset(seed=0)
        info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))[-1]
        assert info["stop_time"] is not None and isinstance(env.controller.active, Reflex)
        estimate = env.reaction_estimate
        assert estimate is not None and estimate.shape == (env.robot.dof,)
    finally:
        env.close()
    with pytest.raises(ValueError, match="unknown reaction name 'hover'"):
        brs.RobosuiteEnv("Lift", "Panda", contacts="off", reaction="hover")
