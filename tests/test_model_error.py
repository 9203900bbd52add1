"""The model error changes exactly the stated plant parameters by exactly the stated amounts."""

import dataclasses

import mujoco
import numpy as np
import pytest

from bdob_gym import robots
from bdob_gym.nominal import NominalModel
from bdob_gym.robots.scene import build_scene
from bdob_gym.simulation.model_error import ModelError, ModelErrorSpec, preset
from bdob_gym.simulation.plant import Plant

# Every runtime-mutable MuJoCo model array that a model error may touch, and nothing else may change.
CHANGED = {"body_mass", "body_inertia", "body_ipos", "dof_damping", "dof_armature"}
# What mj_setConst recomputes from those (constants at qpos0, not parameters).
DERIVED = {
    "body_subtreemass",
    "dof_invweight0",
    "body_invweight0",
    "tendon_invweight0",
    "dof_M0",
    "actuator_acc0",
    "dof_length",
}


def model_arrays(model):
    out = {}
    for name in dir(model):
        if name.startswith("_"):
            continue
        value = getattr(model, name)
        if isinstance(value, np.ndarray):
            out[name] = value.copy()
    return out


@pytest.fixture(scope="module")
def keti7_plant():
    return Plant(build_scene(robots.make("keti7")))


def test_paper_error_changes_only_stated_parameters(keti7_plant):
    plant = keti7_plant
    plant.set_model_error(preset("exact").sample(plant.scene, np.random.default_rng(0)))
    before = model_arrays(plant.model)
    error = preset("paper").sample(plant.scene, np.random.default_rng(7))
    plant.set_model_error(error)
    after = model_arrays(plant.model)
    changed = {k for k in before if not np.array_equal(before[k], after[k])}
    assert changed - DERIVED == CHANGED
    links, dofs = plant.scene.link_body_ids, plant.scene.dof_adr
    np.testing.assert_array_equal(after["body_mass"][links], before["body_mass"][links] * error.mass_factor)
    np.testing.assert_array_equal(
        after["body_inertia"][links], before["body_inertia"][links] * error.inertia_factor[:, None]
    )
    np.testing.assert_array_equal(after["body_ipos"][links], before["body_ipos"][links] + error.com_offset)
    np.testing.assert_array_equal(after["dof_damping"][dofs], before["dof_damping"][dofs] + error.viscous)
    np.testing.assert_array_equal(
        after["dof_armature"][dofs], before["dof_armature"][dofs] * error.armature_factor
    )
    others = np.setdiff1d(np.arange(plant.model.nbody), np.append(links, plant.scene.payload_body_id))
    np.testing.assert_array_equal(after["body_mass"][others], before["body_mass"][others])
    assert np.array_equal(plant.coulomb, plant.robot.frictionloss + error.coulomb)
    # The stated distributions: +-30% mass and inertia.
    assert np.all(np.abs(error.mass_factor - 1) <= 0.3) and np.std(error.mass_factor) > 0.05
    assert np.all(np.abs(error.inertia_factor - 1) <= 0.3)


def test_reapplying_does_not_accumulate(keti7_plant):
    plant = keti7_plant
    error = preset("paper").sample(plant.scene, np.random.default_rng(3))
    plant.set_model_error(error)
    first = model_arrays(plant.model)
    plant.set_model_error(error)
    second = model_arrays(plant.model)
    assert all(np.array_equal(first[k], second[k]) for k in first)


def test_nominal_model_keeps_catalogue_values(keti7_plant):
    plant = keti7_plant
    plant.set_model_error(preset("paper").sample(plant.scene, np.random.default_rng(4)))
    nominal = NominalModel(plant.robot)
    masses = [inertia.mass for inertia in nominal.model.inertias[1:]]
    np.testing.assert_allclose(masses, plant.catalogue.body_mass[plant.scene.link_body_ids[:7]], atol=1e-12)


def test_payload_adds_the_stated_gravity_torque():
    """A 5 kg payload at the planar2 flange adds m g x_flange to joint 1 (horizontal lever arm)."""
    plant = Plant(build_scene(robots.make("planar2")))
    q = np.array([0.0, 0.0])
    plant.set_model_error(preset("exact").sample(plant.scene, np.random.default_rng(0)))
    plant.reset(q)
    g0 = plant.data.qfrc_bias[plant.scene.dof_adr].copy()
    plant.set_model_error(preset("paper_sim").sample(plant.scene, np.random.default_rng(0)))
    plant.reset(q)
    mujoco.mj_forward(plant.model, plant.data)
    dg = plant.data.qfrc_bias[plant.scene.dof_adr] - g0
    np.testing.assert_allclose(dg, [5.0 * 9.81 * 0.9, 5.0 * 9.81 * 0.4], rtol=1e-9)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("mass_scale", -0.1, "mass_scale must lie in"),
        ("mass_scale", 1.0, "mass_scale must lie in"),
        ("inertia_scale", float("nan"), "inertia_scale must be a finite number"),
        ("payload_mass_kg", -5.0, "payload_mass_kg must lie in"),
        ("coulomb_friction", float("inf"), "coulomb_friction must be a finite number"),
        ("payload_com_m", (0.0, 0.0), "payload_com_m must be 3 finite numbers"),
    ],
)
def test_bad_spec_names_the_parameter(field, value, message):
    with pytest.raises(ValueError, match=message):
        ModelErrorSpec(**{field: value})


def test_bad_concrete_error_names_the_parameter(keti7_plant):
    error = preset("paper").sample(keti7_plant.scene, np.random.default_rng(0))
    with pytest.raises(ValueError, match="mass_factor must be positive"):
        dataclasses.replace(error, mass_factor=-error.mass_factor)
    with pytest.raises(ValueError, match="viscous has shape"):
        keti7_plant.set_model_error(dataclasses.replace(error, viscous=np.zeros(3)))
    with pytest.raises(ValueError, match="unknown model error preset 'nope'"):
        preset("nope")
    assert isinstance(error, ModelError)
