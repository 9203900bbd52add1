"""The nominal model (Pinocchio) against the plant (MuJoCo) on the same arm with the exact model.

MuJoCo conventions (SPEC section 7): mj_inverse adds joint damping D q'; the catalogue Coulomb friction is an
explicit force in the plant (qfrc_applied), so the torque that produces q'' is
qfrc_inverse + F_c tanh(q'/v_eps).
"""

import mujoco
import numpy as np
import pytest

from bdob_gym import robots
from bdob_gym.friction import coulomb_friction
from bdob_gym.nominal import NominalModel
from bdob_gym.robots.scene import build_scene
from bdob_gym.simulation.model_error import preset
from bdob_gym.simulation.mujoco_versions import full_inertia
from bdob_gym.simulation.plant import Plant

TOL = 1e-8  # N m, kg m^2


def random_states(robot, rng, count=20):
    span = robot.q_max - robot.q_min
    for _ in range(count):
        q = robot.q_min + span * rng.uniform(0.05, 0.95, robot.dof)
        yield q, rng.uniform(-2, 2, robot.dof), rng.uniform(-5, 5, robot.dof)


@pytest.fixture(scope="module", params=robots.names())
def pair(request):
    robot = robots.make(request.param)
    plant = Plant(build_scene(robot))
    plant.set_model_error(preset("exact").sample(plant.scene, np.random.default_rng(0)))
    return robot, plant, NominalModel(robot)


def test_mass_matrix_gravity_and_inverse_dynamics_agree(pair):
    robot, plant, nominal = pair
    model, data, dofs = plant.model, plant.data, plant.scene.dof_adr
    full = np.zeros((model.nv, model.nv))
    for q, dq, ddq in random_states(robot, np.random.default_rng(1)):
        plant.reset(q, dq)
        data.qacc[:] = 0.0
        data.qacc[dofs] = ddq
        mujoco.mj_inverse(model, data)
        tau_mj = data.qfrc_inverse[dofs] + coulomb_friction(plant.coulomb, dq)
        np.testing.assert_allclose(nominal.inverse_dynamics(q, dq, ddq), tau_mj, rtol=0, atol=TOL)
        full_inertia(model, data, full)
        terms = nominal.terms(q, dq)
        np.testing.assert_allclose(terms.M, full[np.ix_(dofs, dofs)], rtol=0, atol=TOL)
        # Gravity: inverse dynamics at rest with zero acceleration.
        plant.reset(q)
        data.qacc[:] = 0.0
        mujoco.mj_inverse(model, data)
        np.testing.assert_allclose(terms.G, data.qfrc_inverse[dofs], rtol=0, atol=TOL)
        # C q' + G + tau_f + M q'' is the inverse dynamics.
        tau = terms.M @ ddq + terms.Cdq + terms.G + terms.friction
        np.testing.assert_allclose(tau, tau_mj, rtol=0, atol=TOL)


def test_coriolis_matrix_makes_mdot_minus_2c_skew(pair):
    """Passivity of the Coriolis matrix (De Luca & Mattone 2005 rely on it): M' - 2C is skew-symmetric."""
    robot, _, nominal = pair
    h = 1e-6
    for q, dq, _ in random_states(robot, np.random.default_rng(2), count=5):
        m_dot = (nominal.mass_matrix(q + h * dq) - nominal.mass_matrix(q - h * dq)) / (2 * h)
        N = m_dot - 2 * nominal.terms(q, dq).C
        assert np.max(np.abs(N + N.T)) < 1e-6 * max(1.0, np.max(np.abs(m_dot)))
        terms = nominal.terms(q, dq)
        np.testing.assert_allclose(terms.p, terms.M @ dq, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(terms.CTdq, terms.C.T @ dq, rtol=1e-12, atol=1e-12)


def test_forward_dynamics_reproduces_the_commanded_acceleration(pair):
    """Torque from the nominal inverse dynamics drives the exact plant at the stated acceleration."""
    robot, plant, nominal = pair
    model, data, dofs = plant.model, plant.data, plant.scene.dof_adr
    for q, dq, ddq in random_states(robot, np.random.default_rng(3), count=5):
        plant.reset(q, dq)
        # Applied directly as a generalized force, so the actuators' torque limits do not clip it.
        tau = nominal.inverse_dynamics(q, dq, ddq)
        data.qfrc_applied[dofs] = tau - coulomb_friction(plant.coulomb, dq)
        mujoco.mj_forward(model, data)
        scale = max(1.0, np.max(np.abs(ddq)))
        np.testing.assert_allclose(data.qacc[dofs], ddq, rtol=0, atol=1e-6 * scale)


def test_plant_inverse_dynamics_is_taken_at_the_given_state():
    """`Plant.inverse_dynamics(q, q', q'')` does not depend on where the plant stands, leaves its state
    alone, and equals the exact nominal model's inverse dynamics plus the true Coulomb friction."""
    robot = robots.make("keti7")
    plant = Plant(build_scene(robot))
    plant.set_model_error(preset("exact").sample(plant.scene, np.random.default_rng(0)))
    nominal = NominalModel(robot)
    rng = np.random.default_rng(3)
    for q, dq, ddq in random_states(robot, rng, count=5):
        plant.reset(robot.home + rng.uniform(-0.3, 0.3, robot.dof), rng.uniform(-1, 1, robot.dof))
        before = plant.q.copy(), plant.dq.copy()
        tau = plant.inverse_dynamics(q, dq, ddq)
        np.testing.assert_array_equal(plant.q, before[0])
        np.testing.assert_array_equal(plant.dq, before[1])
        expected = nominal.inverse_dynamics(q, dq, ddq) - nominal.terms(q, dq).friction
        expected = expected + coulomb_friction(plant.coulomb, dq)
        np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-7)
