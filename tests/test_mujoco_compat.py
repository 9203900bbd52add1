"""The MuJoCo releases bdob-gym runs on (3.3.7 to 4.x, `bdob_gym.simulation.mujoco_versions`): the dense
inertia matrix by either ``mj_fullM`` signature, from Python and from the compiled kernels; ``mj_copyData``
without its binding; an unknown ``mj_fullM`` signature or struct layout refused in one line."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from mujoco.introspect import functions, structs

from bdob_gym import robots
from bdob_gym.robots.scene import build_scene
from bdob_gym.simulation import mujoco_versions as mjcompat
from bdob_gym.simulation.compiled import contact as fastcontact
from bdob_gym.simulation.compiled.mj_nominal import MjNominal


def _state(name: str, seed: int = 0):
    robot = robots.make(name)
    scene = build_scene(robot, n_body_slots=0)
    data = mujoco.MjData(scene.model)
    rng = np.random.default_rng(seed)
    data.qpos[:] = rng.uniform(robot.q_min, robot.q_max)
    data.qvel[:] = rng.uniform(-1.0, 1.0, robot.dof)
    mujoco.mj_forward(scene.model, data)
    return robot, scene.model, data


@pytest.mark.parametrize("name", ["keti7", "planar2"])
def test_full_inertia_is_the_matrix_mj_mulM_applies(name):
    """Column i of the dense M is M e_i as ``mj_mulM`` computes it (no ``mj_fullM`` involved), exactly."""
    _, model, data = _state(name)
    full = mjcompat.full_inertia(model, data)
    columns = np.zeros((model.nv, model.nv))
    column = np.zeros(model.nv)
    for i, e in enumerate(np.eye(model.nv)):
        mujoco.mj_mulM(model, data, column, e)
        columns[:, i] = column
    np.testing.assert_array_equal(full, columns)
    assert np.all(np.linalg.eigvalsh(full) > 0)


def test_compiled_nominal_inertia_equals_the_python_one():
    """The kernels' ``mj_fullM`` call (`bdob_gym.simulation.mujoco_versions.fullm_pointers`) gives the same M,
    bit for bit."""
    robot, model, data = _state("keti7", seed=3)
    nominal = MjNominal(robot)
    n = robot.dof
    M, h, fr = np.zeros((n, n)), np.zeros(n), np.zeros(n)
    nominal.terms(data.qpos.copy(), data.qvel.copy(), M, h, fr)
    np.testing.assert_array_equal(M, mjcompat.full_inertia(model, data))


def test_copy_data_without_its_binding_calls_libmujoco(monkeypatch):
    _, model, src = _state("keti7", seed=1)
    dest = mujoco.MjData(model)
    qpos = dest.qpos
    monkeypatch.delattr(mujoco, "mj_copyData", raising=False)
    mjcompat.copy_data(dest, model, src)
    np.testing.assert_array_equal(dest.qpos, src.qpos)
    np.testing.assert_array_equal(dest.M, src.M)
    assert dest.qpos.ctypes.data == qpos.ctypes.data  # in place


def test_an_unknown_mj_fullM_signature_is_refused_in_one_line(monkeypatch):
    decl = functions.FUNCTIONS["mj_fullM"]
    params = (*decl.parameters, decl.parameters[-1])
    monkeypatch.setitem(functions.FUNCTIONS, "mj_fullM", dataclasses.replace(decl, parameters=params))
    with pytest.raises(
        ImportError, match=r"MuJoCo \S+ has mj_fullM\(.*\), a signature bdob-gym does not"
    ) as e:
        mjcompat._fullm_form()
    assert "\n" not in str(e.value)


def test_the_layout_of_the_installed_mujoco_is_known():
    assert fastcontact.AVAILABLE
    np.testing.assert_array_equal(fastcontact._layout(), fastcontact.LAYOUT)


def test_an_unknown_struct_layout_is_refused_in_one_line():
    """A MuJoCo whose mjContact had another field order than the bindings' (here: its first field gone)."""
    contact = structs.STRUCTS["mjContact"]
    shifted = {**structs.STRUCTS, "mjContact": dataclasses.replace(contact, fields=contact.fields[1:])}
    with pytest.raises(fastcontact.LayoutError, match=r"MuJoCo \S+'s struct layout is not one") as e:
        fastcontact._layout(shifted)
    assert "mjContact" in str(e.value) and "\n" not in str(e.value)
    missing = {k: v for k, v in structs.STRUCTS.items() if k != "mjData"}
    with pytest.raises(fastcontact.LayoutError, match="does not describe it") as e:
        fastcontact._layout(missing)
    assert "\n" not in str(e.value)
