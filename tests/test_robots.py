"""Robot catalogue, from_mjcf and the scene."""

import mujoco
import numpy as np
import pytest

from bdob_gym import robots
from bdob_gym.robots.scene import build_scene

KETI7_SEGMENTS_MM = [140.0, 165.6, 114.4, 161.9, 108.1, 136.0, 50.0]


@pytest.mark.parametrize("name", robots.names())
def test_catalogue_robot_is_consistent(name):
    robot = robots.make(name)
    assert robot.name == name
    assert robot.dof == len(robot.joint_names) == len(robot.actuator_names)
    assert np.all(robot.q_min <= robot.home) and np.all(robot.home <= robot.q_max)
    scene = build_scene(robot)
    model = scene.model
    assert model.opt.timestep == pytest.approx(1e-4)
    assert len(scene.qpos_adr) == robot.dof
    # Every actuator is a torque motor on its joint with the stated limit.
    for i, a in enumerate(scene.actuator_ids):
        joint = model.actuator_trnid[a, 0]
        assert model.joint(joint).name == robot.joint_names[i]
        assert model.actuator_ctrlrange[a, 1] == pytest.approx(robot.tau_max[i])
    # The arm collides with body parts (explicit pairs) but never with itself.
    assert len(scene.robot_geom_ids) > 0
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
    assert set(model.pair_geom1) == set(scene.robot_geom_ids)
    assert set(model.pair_geom2) == {slot.geom_id for slot in scene.slots}


def test_expected_catalogue():
    assert set(robots.names()) >= {"planar2", "keti7", "panda", "iiwa", "ur5e", "kinova3", "jaco"}
    assert robots.make("planar2").dof == 2
    assert robots.make("ur5e").dof == 6


def test_keti7_matches_the_paper():
    robot = robots.make("keti7")
    scene = build_scene(robot)
    model, data = scene.model, mujoco.MjData(scene.model)
    assert model.body_mass[scene.link_body_ids].sum() == pytest.approx(8.482, abs=1e-9)
    mujoco.mj_forward(model, data)
    joint1 = data.xanchor[model.joint("joint1").id]
    flange = data.xpos[scene.flange_body_id]
    assert np.linalg.norm(flange - joint1) == pytest.approx(0.876, abs=1e-9)
    assert joint1[2] == pytest.approx(0.036 + 0.078)
    # roll-pitch alternation from the base
    axes = [model.jnt_axis[model.joint(n).id] for n in robot.joint_names]
    assert [int(np.argmax(np.abs(a))) for a in axes] == [2, 1, 2, 1, 2, 1, 2]
    anchors = [data.xanchor[model.joint(n).id][2] for n in robot.joint_names] + [flange[2]]
    assert np.diff(anchors) * 1000 == pytest.approx(KETI7_SEGMENTS_MM)


def test_robosuite_joint_defaults_follow_robosuite():
    panda = robots.make("panda")
    # robot.xml sets damping; robosuite's RobotModel fills armature 5/(i+1) and frictionloss 0.1
    assert panda.damping == pytest.approx([0.1] * 5 + [0.01] * 2)
    assert panda.armature == pytest.approx([5.0 / (i + 1) for i in range(7)])
    assert panda.frictionloss == pytest.approx([0.1] * 7)
    ur5e = robots.make("ur5e")
    assert ur5e.frictionloss == pytest.approx([0.01] * 6)


def test_unknown_robot_names_the_parameter():
    with pytest.raises(ValueError, match="unknown robot name 'nope'.*planar2"):
        robots.make("nope")


def test_from_mjcf_user_arm(tmp_path):
    path = tmp_path / "arm.xml"
    path.write_text(
        """<mujoco model="myarm"><compiler angle="radian"/><worldbody>
        <body name="l1"><joint name="a" range="-1 1" damping="0.2"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.03"/>
        <body name="l2" pos="0 0 0.3"><joint name="b" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.03"/><body name="tip" pos="0 0 0.2"/></body>
        </body></worldbody><actuator><motor joint="a" ctrlrange="-5 5" ctrllimited="true"/>
        <motor joint="b" ctrlrange="-3 3" ctrllimited="true"/></actuator></mujoco>"""
    )
    robot = robots.from_mjcf(path)
    assert robot.name == "myarm"
    assert robot.flange_body == "tip"
    assert robot.tau_max == pytest.approx([5, 3])
    assert robot.damping == pytest.approx([0.2, 0.0])
    assert robot.q_min[0] == -1 and robot.q_min[1] == pytest.approx(-2 * np.pi)
    assert build_scene(robot).robot is robot


def test_from_mjcf_rejects_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="path"):
        robots.from_mjcf(tmp_path / "missing.xml")
    path = tmp_path / "no_motor.xml"
    path.write_text(
        '<mujoco><worldbody><body><joint name="a"/><geom size="0.1"/></body></worldbody></mujoco>'
    )
    with pytest.raises(ValueError, match="joint 'a' needs exactly one torque actuator"):
        robots.from_mjcf(path)
    with pytest.raises(ValueError, match="flange_body 'x'"):
        robots.from_mjcf(robots.make("planar2").mjcf_path, flange_body="x")


def test_robot_rejects_wrong_shapes():
    robot = robots.make("planar2")
    with pytest.raises(ValueError, match="home has shape"):
        robots.from_mjcf(robot.mjcf_path, home=np.zeros(3))
    with pytest.raises(ValueError, match="home .* outside the joint limits"):
        robots.from_mjcf(robot.mjcf_path, home=np.array([5.0, 0.0]))


def test_slots_and_payload_change_without_recompiling():
    scene = build_scene(robots.make("planar2"), n_body_slots=2)
    model = scene.model
    data = mujoco.MjData(model)
    slot = scene.slots[1]
    model.body_mass[scene.payload_body_id] = 5.0
    data.mocap_pos[slot.mocap_id] = [0.3, 0.0, 0.0]
    mujoco.mj_forward(model, data)
    assert data.xpos[slot.body_id] == pytest.approx([0.3, 0.0, 0.0])
    # The payload's gravity now loads the arm's joints.
    assert np.all(np.abs(data.qfrc_bias[scene.dof_adr]) > 1.0)
