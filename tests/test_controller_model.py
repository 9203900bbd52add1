"""``controller_model="true"``: the controller runs on the plant's own parameters while the detectors keep
the nominal model; compiled steps equal stepping; bad values are refused naming the parameter."""

from __future__ import annotations

import numpy as np
import pytest

from bdob_gym import robots
from bdob_gym.envs.stop_signal import StopSignalEnv
from bdob_gym.nominal import NominalModel
from bdob_gym.simulation import ArmSimulation
from bdob_gym.tasks import paper_cycle


def _tracking_error(controller_model: str, physics: str = "fast") -> float:
    """Largest joint tracking error (rad) over 1.5 s of keti7's paper cycle with the `paper` model error
    and ideal sensors."""
    robot = robots.make("keti7")
    sim = ArmSimulation(
        robot,
        trajectory=paper_cycle(robot),
        model_error="paper",
        physics=physics,
        controller_model=controller_model,
    )
    sim.reset(4, plant_seed=2)
    worst = 0.0
    for _ in range(1500):
        sample = sim.step()
        q_ref = sim.controller.reference.sample(sample.signals.t)[0]
        worst = max(worst, float(np.abs(sample.truth.q - q_ref).max()))
    return worst


def test_a_true_model_controller_tracks_far_closer_than_the_nominal_one():
    """Computed torque on the true model cancels the dynamics; on the nominal model its feedback has to
    take up the model error (30 % mass and inertia, friction), so it tracks worse."""
    nominal, true = _tracking_error("nominal"), _tracking_error("true")
    assert true < 0.2 * nominal, (true, nominal)
    # the reference physics (the controller's terms from the same copy, finer steps) alike
    assert _tracking_error("true", physics="reference") < 0.2 * nominal


def test_detectors_keep_the_nominal_model_under_a_true_model_controller():
    robot = robots.make("keti7")
    sim = ArmSimulation(robot, trajectory=paper_cycle(robot), model_error="paper", controller_model="true")
    sim.reset(1)
    for _ in range(50):
        sample = sim.step()
    expected = NominalModel(robot).terms(sample.signals.q, sample.signals.dq)
    np.testing.assert_array_equal(sample.terms.M, expected.M)
    # ... while the controller's copy holds the true parameters: its M differs by the model error
    M, h, fr = np.zeros((7, 7)), np.zeros(7), np.zeros(7)
    sim.mj_nominal.terms(sample.signals.q, sample.signals.dq, M, h, fr)
    assert np.abs(M - expected.M).max() > 1e-3


def test_true_model_compiled_free_steps_equal_stepping():
    robot = robots.make("keti7")

    def make() -> ArmSimulation:
        return ArmSimulation(
            robot,
            trajectory=paper_cycle(robot),
            physics="fast",
            sensors="realistic",
            model_error="paper",
            controller_model="true",
        )

    a, b = make(), make()
    a.reset(3)
    b.reset(3)
    a.step()
    b.step()
    steps = 400
    out = {k: np.zeros((steps, robot.dof)) for k in ("q", "dq", "tau", "tau_cmd", "true_q", "true_dq")}
    a.advance_free(steps, out, 0)
    for k in range(steps):
        sample = b.step()
        np.testing.assert_array_equal(out["tau_cmd"][k], sample.signals.tau_cmd)
        np.testing.assert_array_equal(out["q"][k], sample.signals.q)


def test_a_new_episode_gives_the_controller_the_new_plant():
    """Each reset writes that episode's plant into the controller (no accumulation across episodes)."""
    robot = robots.make("keti7")
    sim = ArmSimulation(robot, trajectory=paper_cycle(robot), model_error="paper", controller_model="true")
    sim.reset(1)
    masses_1 = sim.mj_nominal.model.body_mass.copy()
    sim.reset(2)
    sim.reset(1)
    np.testing.assert_array_equal(sim.mj_nominal.model.body_mass, masses_1)
    own = sim.mj_nominal
    np.testing.assert_array_equal(
        own.model.body_mass[own.scene.link_body_ids], sim.plant.model.body_mass[sim.scene.link_body_ids]
    )
    assert own.model.body_mass[own.scene.payload_body_id] == sim.model_error.payload_mass


def test_bad_controller_model_is_refused_naming_the_parameter():
    with pytest.raises(ValueError, match="controller_model must be one of nominal, true"):
        ArmSimulation("planar2", controller_model="oracle")
    with pytest.raises(ValueError, match="controller_model='true' needs controller_mode='computed_torque'"):
        ArmSimulation("planar2", controller_model="true", controller_mode="pd_gravity")
    with pytest.raises(ValueError, match="controller_model"):
        StopSignalEnv("planar2", controller_model="exact")
