"""The five robosuite arms bdob-gym ships (``bdob_gym/robots/assets/robosuite``) are robosuite 1.5.1's:
identical inertials, joints, actuators and dynamics (MuJoCo and Pinocchio), and collision hulls equal to
the hulls MuJoCo builds from robosuite's meshes. The guard that the shipped files stay true; it needs
robosuite, which the test install holds (``.[test,...,robosuite]``)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull

pytest.importorskip("robosuite")

import pinocchio as pin

from bdob_gym.nominal import NominalModel
from bdob_gym.robots import catalogue
from bdob_gym.robots.scene import Scene, build_scene
from bdob_gym.simulation.mujoco_versions import full_inertia

MODEL_FIELDS = (
    "body_parentid",
    "body_pos",
    "body_quat",
    "body_mass",
    "body_ipos",
    "body_iquat",
    "body_inertia",
    "body_gravcomp",
    "jnt_type",
    "jnt_pos",
    "jnt_axis",
    "jnt_range",
    "dof_armature",
    "dof_damping",
    "dof_frictionloss",
    "actuator_trnid",
    "actuator_gear",
    "actuator_ctrlrange",
)
GAP_MAX = 0.3  # m, the farthest distance mj_geomDistance reports
ROBOT_FIELDS = ("joint_names", "actuator_names", "flange_body", "home", "q_min", "q_max", "tau_max")


@pytest.fixture(scope="module", params=catalogue.ROBOSUITE_ARMS)
def arms(request):
    """(robosuite's arm, shipped arm) and their scenes."""
    name = request.param
    theirs = catalogue.robosuite_arm(name, catalogue.robosuite_robot_xml(name))
    ours = catalogue.builtin(name)
    assert ours.mjcf_path == catalogue.shipped_robosuite_xml(name)
    return theirs, ours, build_scene(theirs), build_scene(ours)


def _set(scene: Scene, data: mujoco.MjData, q: np.ndarray, dq: np.ndarray) -> None:
    data.qpos[scene.qpos_adr], data.qvel[scene.dof_adr] = q, dq
    mujoco.mj_forward(scene.model, data)


def test_shipped_arm_has_robosuites_inertials_joints_and_actuators(arms):
    theirs, ours, scene_theirs, scene_ours = arms
    for field in (*ROBOT_FIELDS, "armature", "damping", "frictionloss", "dq_max"):
        assert np.array_equal(getattr(theirs, field), getattr(ours, field)), field
    for field in MODEL_FIELDS:
        assert np.array_equal(getattr(scene_theirs.model, field), getattr(scene_ours.model, field)), field
    assert scene_theirs.model.stat.meaninertia == scene_ours.model.stat.meaninertia


def test_shipped_arm_has_robosuites_dynamics_in_mujoco_and_pinocchio(arms):
    theirs, ours, scene_theirs, scene_ours = arms
    data = [mujoco.MjData(s.model) for s in (scene_theirs, scene_ours)]
    nominal = [NominalModel(r) for r in (theirs, ours)]
    rng = np.random.default_rng(17)
    for _ in range(5):
        q = rng.uniform(ours.q_min, ours.q_max)
        dq = rng.uniform(-1.0, 1.0, ours.dof) * ours.dq_max
        mass, bias = [], []
        for scene, d in zip((scene_theirs, scene_ours), data, strict=True):
            _set(scene, d, q, dq)
            full = np.zeros((scene.model.nv, scene.model.nv))
            full_inertia(scene.model, d, full)
            mass.append(full[np.ix_(scene.dof_adr, scene.dof_adr)])
            bias.append(d.qfrc_bias[scene.dof_adr].copy())
        np.testing.assert_allclose(mass[1], mass[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(bias[1], bias[0], rtol=0, atol=1e-12)
        m_pin = [np.triu(pin.crba(n.model, n.data, q)) for n in nominal]
        h_pin = [pin.nonLinearEffects(n.model, n.data, q, dq).copy() for n in nominal]
        np.testing.assert_allclose(m_pin[1], m_pin[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(h_pin[1], h_pin[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.triu(mass[1]), m_pin[1], rtol=0, atol=1e-9)  # both engines agree


def _world_vertices(scene: Scene, data: mujoco.MjData, geom: int) -> np.ndarray:
    model = scene.model
    mesh = model.geom_dataid[geom]
    start = model.mesh_vertadr[mesh]
    local = model.mesh_vert[start : start + model.mesh_vertnum[mesh]].astype(float)
    return data.geom_xpos[geom] + local @ data.geom_xmat[geom].reshape(3, 3).T


def test_shipped_collision_hulls_are_the_hulls_of_robosuites_meshes(arms):
    """MuJoCo stores a mesh about its own centre of mass in float32, and the hull's centre is not the full
    mesh's: the two agree to float32 rounding in world coordinates (measured below 3e-8 m)."""
    _, ours, scene_theirs, scene_ours = arms
    data = [mujoco.MjData(s.model) for s in (scene_theirs, scene_ours)]
    q = np.random.default_rng(3).uniform(ours.q_min, ours.q_max)
    for scene, d in zip((scene_theirs, scene_ours), data, strict=True):
        _set(scene, d, q, np.zeros(ours.dof))
    geoms = zip(scene_theirs.robot_geom_ids, scene_ours.robot_geom_ids, strict=True)
    for g_theirs, g_ours in geoms:
        model_t, model_o = scene_theirs.model, scene_ours.model
        assert model_t.geom_type[g_theirs] == model_o.geom_type[g_ours]
        if int(model_t.geom_type[g_theirs]) != int(mujoco.mjtGeom.mjGEOM_MESH):
            np.testing.assert_array_equal(model_t.geom_size[g_theirs], model_o.geom_size[g_ours])
            np.testing.assert_allclose(data[1].geom_xpos[g_ours], data[0].geom_xpos[g_theirs], atol=1e-15)
            continue
        points = [
            _world_vertices(scene_theirs, data[0], g_theirs),
            _world_vertices(scene_ours, data[1], g_ours),
        ]
        assert len(points[1]) <= len(points[0])  # the hull, not the mesh (panda's meshes are hulls already)
        for a, b in ((0, 1), (1, 0)):  # every vertex of each on or inside the other's hull
            planes = ConvexHull(points[a]).equations
            outside = (points[b] @ planes[:, :3].T + planes[:, 3]).max(axis=1)
            assert outside.max() < 1e-7, (a, b)
        np.testing.assert_allclose(points[1].min(axis=0), points[0].min(axis=0), rtol=0, atol=1e-7)
        np.testing.assert_allclose(points[1].max(axis=0), points[0].max(axis=0), rtol=0, atol=1e-7)


def _gap(scene: Scene, data: mujoco.MjData, geom: int, other: int) -> float:
    return mujoco.mj_geomDistance(scene.model, data, geom, other, GAP_MAX, None)


def test_shipped_arm_touches_a_body_part_as_robosuites_does(arms):
    """``mj_geomDistance`` from a body-part sphere at sampled points near the arm to every collision geom:
    equal apart and in shallow contact (deep inside, MuJoCo's penetration solver stops at its
    tolerance, 1e-4 m)."""
    _, ours, scene_theirs, scene_ours = arms
    data = [mujoco.MjData(s.model) for s in (scene_theirs, scene_ours)]
    for scene, d in zip((scene_theirs, scene_ours), data, strict=True):
        _set(scene, d, ours.home, np.zeros(ours.dof))
    links = data[0].xpos[scene_theirs.link_body_ids]
    rng = np.random.default_rng(5)
    compared = 0
    for point in rng.uniform(links.min(axis=0) - 0.1, links.max(axis=0) + 0.1, (60, 3)):
        distances = []
        for scene, d in zip((scene_theirs, scene_ours), data, strict=True):
            slot = scene.slots[0]
            d.mocap_pos[slot.mocap_id] = point
            mujoco.mj_forward(scene.model, d)
            distances.append(np.array([_gap(scene, d, g, slot.geom_id) for g in slot.pair_geoms]))
        shallow = distances[0] > -0.01
        compared += int((shallow & (distances[0] < GAP_MAX)).sum())
        np.testing.assert_allclose(distances[1][shallow], distances[0][shallow], rtol=0, atol=1e-7)
    assert compared > 100


def test_a_ray_at_a_shipped_link_stops_at_its_hull(arms):
    """The contact driver aims a body part with `mj_rayMesh` at the link's mesh. A ray from outside meets
    the hull no later than the full mesh (the hull holds the mesh), and on a concave mesh earlier: this is
    why the same seeds place contacts elsewhere on the shipped arms than on robosuite's files
    (docs/learned.md); on convex meshes the two agree."""
    _, ours, scene_theirs, scene_ours = arms
    data = [mujoco.MjData(s.model) for s in (scene_theirs, scene_ours)]
    for scene, d in zip((scene_theirs, scene_ours), data, strict=True):
        _set(scene, d, ours.home, np.zeros(ours.dof))
    rng = np.random.default_rng(11)
    earlier = rays = 0
    for g_theirs, g_ours in zip(scene_theirs.robot_geom_ids, scene_ours.robot_geom_ids, strict=True):
        if int(scene_ours.model.geom_type[g_ours]) != int(mujoco.mjtGeom.mjGEOM_MESH):
            continue
        centre = data[1].geom_xpos[g_ours]
        reach = 2 * scene_ours.model.geom_rbound[g_ours] + 0.1
        for _ in range(20):
            direction = rng.normal(size=3)
            direction /= np.linalg.norm(direction)
            start = centre + reach * direction
            hit_theirs = mujoco.mj_rayMesh(scene_theirs.model, data[0], g_theirs, start, -direction)
            hit_ours = mujoco.mj_rayMesh(scene_ours.model, data[1], g_ours, start, -direction)
            if hit_theirs < 0:
                continue  # the ray passes through a hole of the full mesh
            assert 0 <= hit_ours <= hit_theirs + 1e-7
            rays += 1
            earlier += hit_ours < hit_theirs - 1e-6
    assert rays > 50
    if ours.name == "ur5e":  # its collision meshes are convex already
        assert earlier == 0
    else:
        assert earlier > 0
