"""The catalogue arm ``franka_panda``: Gaz et al.'s identified Panda (IEEE RA-L 2019) with the Franka Hand.

Its inertials are the published ones in the link frames, its gravity is what an independent sum over the
bodies gives (MuJoCo Jacobians, no Pinocchio), its friction the least-squares image of Gaz et al.'s sigmoid,
and scripts/franka_gravity.py picks the rest rows of a log and reads its residual right."""

from __future__ import annotations

import csv
import gzip
import importlib.util
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.optimize import nnls

from bdob_gym import robots
from bdob_gym.friction import COULOMB_VELOCITY
from bdob_gym.nominal import NominalModel
from bdob_gym.robots import catalogue
from bdob_gym.robots.scene import build_scene

ROOT = Path(__file__).resolve().parents[1]

# Gaz et al., supplementary material Tables VIII, IX and I, as in marcocognetti/FrankaEmikaPandaDynModel
# (commit 24d85ce4e648e2e894c832bfeee9b16711eb1a1a) matlab/ConvertDynPars2VREP/DynPars2VREP.m and
# matlab/dyn_model_panda/get_FrictionTorque.m: mass (kg), centre of mass (m, link frame), inertia about
# the centre of mass (kg m^2; Ixx Ixy Ixz Iyy Iyz Izz, link axes), friction phi1 (N m), phi2 (s/rad),
# phi3 (rad/s).
GAZ_MASS = [4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522]
GAZ_COM = [
    [0.003875, 0.002081, 0.0],
    [-0.003141, -0.02872, 0.003495],
    [0.027518, 0.039252, -0.066502],
    [-0.05317, 0.104419, 0.027454],
    [-0.011953, 0.041065, -0.038437],
    [0.060149, -0.014117, -0.010517],
    [0.010517, -0.004252, 0.061597],
]
GAZ_INERTIA = [
    [0.70337, -0.000139, 0.006772, 0.70661, 0.019169, 0.009117],
    [0.007962, -0.003925, 0.010254, 0.02811, 0.000704, 0.025995],
    [0.037242, -0.004761, -0.011396, 0.036155, -0.012805, 0.01083],
    [0.025853, 0.007796, -0.001332, 0.019552, 0.008641, 0.028323],
    [0.035549, -0.002117, -0.004037, 0.029474, 0.000229, 0.008627],
    [0.001964, 0.000109, -0.001158, 0.004354, 0.000341, 0.005433],
    [0.012516, -0.000428, -0.001196, 0.010027, -0.000741, 0.004815],
]
PHI1 = [0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489]
PHI2 = [5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336]
PHI3 = [0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526]
HAND_MASS = 0.73  # kg, franka_description robots/common/inertial.yaml, "hand"


@pytest.fixture(scope="module")
def arm():
    robot = robots.resolve("franka_panda")
    model = mujoco.MjModel.from_xml_path(str(robot.mjcf_path))
    return robot, model


def test_franka_panda_is_a_shipped_catalogue_arm(arm):
    robot, _ = arm
    assert "franka_panda" in robots.names() and robots.resolve("Franka_Panda") is robot
    assert robot.mjcf_path == catalogue._ASSETS / "franka_panda.xml"
    assert robot.dof == 7 and robot.joint_names == tuple(f"joint{i}" for i in range(1, 8))
    assert robot.flange_body == "flange"
    np.testing.assert_array_equal(robot.dq_max, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_array_equal(robot.tau_max, [87.0] * 4 + [12.0] * 3)
    # the same kinematics, joint ranges and home pose as the robosuite panda
    panda = robots.resolve("panda")
    np.testing.assert_array_equal(robot.q_min, panda.q_min)
    np.testing.assert_array_equal(robot.q_max, panda.q_max)
    np.testing.assert_array_equal(robot.home, panda.home)
    # link-side torque sensors: no rotor inertia in the model
    np.testing.assert_array_equal(robot.armature, np.zeros(7))


def test_inertials_are_gaz_et_al_in_the_link_frames(arm):
    robot, model = arm
    for i in range(7):
        body = model.body(f"link{i + 1}")
        assert body.mass[0] == pytest.approx(GAZ_MASS[i], abs=1e-12)
        np.testing.assert_allclose(body.ipos, GAZ_COM[i], rtol=0, atol=1e-12)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, body.iquat)
        rot = rot.reshape(3, 3)
        xx, xy, xz, yy, yz, zz = GAZ_INERTIA[i]
        tensor = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        np.testing.assert_allclose(rot @ np.diag(body.inertia) @ rot.T, tensor, rtol=0, atol=1e-12)
    scene = build_scene(robot)
    moving = scene.model.body_mass[scene.link_body_ids].sum()  # links 1..7 and the hand, payload empty
    assert moving == pytest.approx(sum(GAZ_MASS) + HAND_MASS, abs=1e-12)
    assert model.body("hand").mass[0] == pytest.approx(HAND_MASS)


def _gravity_by_bodies(model: mujoco.MjModel, q: np.ndarray) -> np.ndarray:
    """G(q) = -sum_b m_b J_b(q)^T g, J_b the Jacobian of body b's centre of mass (MuJoCo only)."""
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    jacp = np.zeros((3, model.nv))
    G = np.zeros(model.nv)
    for b in range(1, model.nbody):
        mujoco.mj_jac(model, data, jacp, None, data.xipos[b], b)
        G -= model.body_mass[b] * jacp.T @ model.opt.gravity
    return G


def test_gravity_matches_a_sum_over_the_bodies(arm):
    robot, model = arm
    nominal = NominalModel(robot)
    rng = np.random.default_rng(4)
    poses = [robot.home, np.array([0.062, 0.688, -0.079, -1.621, 0.028, 2.288, 0.847])]
    poses += list(rng.uniform(robot.q_min, robot.q_max, (4, 7)))
    for q in poses:
        G = nominal.terms(q, np.zeros(7)).G
        np.testing.assert_allclose(G, _gravity_by_bodies(model, q), rtol=0, atol=1e-9)
        assert np.max(np.abs(G)) > 1.0  # not a trivial pose


def test_friction_is_the_least_squares_image_of_gaz_et_als_sigmoid(arm):
    robot, _ = arm
    v = np.linspace(-1.0, 1.0, 2001)
    basis = np.column_stack([v, np.tanh(v / COULOMB_VELOCITY)])
    for j in range(7):
        phi1, phi2, phi3 = PHI1[j], PHI2[j], PHI3[j]
        sigmoid = phi1 / (1 + np.exp(-phi2 * (v + phi3))) - phi1 / (1 + np.exp(-phi2 * phi3))
        (damping, coulomb), _ = nnls(basis, sigmoid)
        assert robot.damping[j] == pytest.approx(damping, abs=5e-5)  # the file keeps 4 decimals
        assert robot.frictionloss[j] == pytest.approx(coulomb, abs=5e-5)


def _script():
    spec = importlib.util.spec_from_file_location("franka_gravity", ROOT / "scripts" / "franka_gravity.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _write_log(path: Path, t: np.ndarray, q: np.ndarray, tau: np.ndarray, label: np.ndarray) -> None:
    header = ["index", "time", *(f"tau_J{j}" for j in range(7)), *(f"q{j}" for j in range(7)), "label"]
    with gzip.open(path, "wt", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for k in range(len(t)):
            writer.writerow([k + 1, t[k], *tau[k], *q[k], label[k]])


def test_gravity_script_keeps_rest_rows_and_reads_the_residual(tmp_path, capsys, arm):
    robot, _ = arm
    script = _script()
    nominal = NominalModel(robot)
    t = 0.04 * np.arange(75)  # 0 .. 2.96 s; 0.5 s is no multiple of the step: no ties at the guard
    label = ((t > 0.99) & (t < 1.45)).astype(int)  # one touch, 1.00 .. 1.44 s
    q = np.tile(robot.home, (len(t), 1)) + 0.01 * np.sin(t)[:, None]
    offset = np.array([0.1, -0.2, 0.0, 0.3, 0.0, 0.0, 0.05])
    tau = np.array([nominal.terms(row, np.zeros(7)).G for row in q]) + offset
    tau[label == 1] += 5.0
    _write_log(tmp_path / "a.csv.gz", t, q, tau, label)
    q_rest, tau_rest = script.rest_rows(tmp_path / "a.csv.gz")
    expected = (t < 0.5) | (t > 1.94)  # 0.5 s clear of the touch: up to 0.48 s and from 1.96 s
    assert len(q_rest) == expected.sum() == 13 + 26
    np.testing.assert_allclose(
        script.gravity_rms("franka_panda", q_rest, tau_rest), np.abs(offset), atol=1e-9
    )
    assert script.main([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"{expected.sum()} rest rows" in out and "franka_panda" in out and " mean " in out
