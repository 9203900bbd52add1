"""Robot catalogue, from_mjcf, a user's own arm (actuators, registry, check_robot) and the scene."""

import dataclasses
import json
import os
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from bdob_gym import robots
from bdob_gym.robot_check import CHECKS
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


# -- a user's arm: actuators found by their joint ---------------------------------------------------------

PUMA = Path(__file__).resolve().parents[1] / "docs" / "examples" / "puma560.xml"


def _arm(tmp_path, actuators: str, joint_b: str = 'axis="0 1 0"', name: str = "arm.xml") -> Path:
    """A 2-joint arm with the given <actuator> body."""
    path = tmp_path / name
    path.write_text(
        f"""<mujoco model="arm2"><compiler angle="radian"/><option timestep="0.0001" integrator="RK4"/>
        <worldbody><body name="l1"><joint name="a" axis="0 1 0" range="-2 2"/>
        <inertial pos="0.15 0 0" mass="2" diaginertia="0.01 0.02 0.02"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
        <body name="l2" pos="0.3 0 0"><joint name="b" {joint_b} range="-2 2"/>
        <inertial pos="0.1 0 0" mass="1" diaginertia="0.005 0.01 0.01"/>
        <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.03"/><body name="tip" pos="0.2 0 0"/></body>
        </body></worldbody><actuator>{actuators}</actuator></mujoco>"""
    )
    return path


def _exact_motion(robot, seconds: float = 0.3):
    """Tracking error (rad) and ROB residual (N m) of the exact model with ideal sensors on pick-and-place."""
    from bdob_gym import tasks
    from bdob_gym.detectors.base import Recording
    from bdob_gym.detectors.rob import ROB
    from bdob_gym.simulation import ArmSimulation

    task = tasks.pick_place(robot, np.random.default_rng(0), "normal")
    sim = ArmSimulation(robot, trajectory=task, n_body_slots=0)
    samples = [sim.reset(0)] + [sim.step() for _ in range(round(seconds / 1e-3))]
    t = np.array([s.signals.t for s in samples])
    rows = {k: np.array([getattr(s.signals, k) for s in samples]) for k in ("q", "dq", "tau", "tau_cmd")}
    q_ref = np.array([task.sample(tk)[0] for tk in t])
    residual = ROB(robot, nominal=sim.nominal).evaluate(Recording(t=t, **rows)).signal
    actuated = sim.plant.data.qfrc_actuator[sim.scene.dof_adr]
    return float(np.max(np.abs(rows["q"] - q_ref))), float(np.max(np.abs(residual))), actuated, sim


def test_unnamed_motors_drive_the_arm():
    """A Puma-560-like file whose motors have no names: each joint's motor is found by its joint, the torque
    reaches MuJoCo, the exact-model arm tracks and its momentum observer reads nothing."""
    robot = robots.make(str(PUMA))
    assert robot.name == "puma560" and robot.actuator_names == ("",) * 6
    scene = build_scene(robot)
    assert list(scene.actuator_ids) == list(range(6))
    assert [scene.model.joint(scene.model.actuator_trnid[a, 0]).name for a in scene.actuator_ids] == list(
        robot.joint_names
    )
    tracking, residual, actuated, sim = _exact_motion(robot)
    assert tracking < np.radians(0.01)  # an unpowered arm falls (hundreds of degrees)
    assert residual < 1e-2  # (hundreds of N m when no torque reaches the joints)
    np.testing.assert_allclose(actuated, sim.plant.tau_J, atol=1e-9)  # what the sensor reports acted
    assert np.max(np.abs(actuated)) > 1.0


def test_catalogue_arm_with_its_motor_names_stripped_is_the_same_arm(tmp_path):
    text = robots.make("keti7").mjcf_path.read_text()
    path = tmp_path / "keti7_unnamed.xml"
    path.write_text(re.sub(r'<motor name="[^"]*"', "<motor", text))
    named, unnamed = robots.make("keti7"), robots.from_mjcf(path, home=np.zeros(7))
    assert unnamed.actuator_names == ("",) * 7 and named.actuator_names[0] == "torq_j1"
    np.testing.assert_array_equal(unnamed.tau_max, named.tau_max)
    tracking, residual, _, _ = _exact_motion(unnamed, 0.2)
    assert tracking < np.radians(0.01) and residual < 1e-5


def test_geared_and_reordered_motors_become_gear_one_motors_in_joint_order(tmp_path):
    path = _arm(
        tmp_path,
        '<motor joint="b" gear="20" ctrlrange="-1 1"/>'
        '<motor name="m_a" joint="a" gear="-50" ctrlrange="-2 2"/>',
    )
    robot = robots.from_mjcf(path)
    assert robot.tau_max == pytest.approx([100.0, 20.0]) and robot.actuator_names == ("m_a", "")
    scene = build_scene(robot)
    model = scene.model
    assert [model.joint(model.actuator_trnid[a, 0]).name for a in scene.actuator_ids] == ["a", "b"]
    assert list(scene.actuator_ids) == [0, 1]
    assert model.actuator_gear[scene.actuator_ids, 0] == pytest.approx([1.0, 1.0])
    np.testing.assert_allclose(model.actuator_ctrlrange[scene.actuator_ids], [[-100, 100], [-20, 20]])
    tracking, residual, _, _ = _exact_motion(robot, 0.2)
    assert tracking < np.radians(0.01) and residual < 1e-4


def test_the_tightest_torque_limit_counts(tmp_path):
    path = _arm(
        tmp_path,
        '<motor joint="a" ctrlrange="-30 30" forcerange="-10 10"/><motor joint="b"/>',
        joint_b='axis="0 1 0" actuatorfrcrange="-4 6"',
    )
    assert robots.from_mjcf(path).tau_max == pytest.approx([10.0, 4.0])


@pytest.mark.parametrize(
    ("actuators", "message"),
    [
        ('<motor joint="a" ctrlrange="-5 5"/>', "joint 'b' needs exactly one torque actuator and has none"),
        (
            '<motor joint="a" ctrlrange="-5 5"/><motor joint="b" ctrlrange="-5 5"/>'
            '<motor name="extra" joint="b" ctrlrange="-1 1"/>',
            r"joint 'b' needs exactly one torque actuator and has 2 \(#1, 'extra'\)",
        ),
        (
            '<motor joint="a" ctrlrange="-5 5"/><motor joint="b" gear="0" ctrlrange="-5 5"/>',
            "joint 'b': its actuator has gear 0 .* no torque reaches the joint",
        ),
        (
            '<motor joint="a" ctrlrange="-5 5"/><motor joint="b"/>',
            "joint 'b': its actuator has no torque limit",
        ),
        (
            '<motor joint="a" ctrlrange="-5 5"/><motor joint="b" ctrlrange="0 5"/>',
            r"joint 'b': its actuator can apply joint torques in \[0, 5\] N m only",
        ),
        (
            '<motor joint="a" ctrlrange="-5 5"/><position name="servo" joint="b" kp="100" ctrlrange="-1 1"/>',
            "joint 'b': its actuator 'servo' has a bias .*not a torque <motor>",
        ),
    ],
)
def test_an_arm_that_cannot_be_driven_is_refused_naming_the_joint(tmp_path, actuators, message):
    path = _arm(tmp_path, actuators)
    with pytest.raises(ValueError, match=message) as info:
        robots.from_mjcf(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)
    with pytest.raises(ValueError, match=message):
        robots.make(str(path))


def test_a_hand_built_robot_is_checked_when_its_scene_is_built(tmp_path):
    good = robots.from_mjcf(
        _arm(tmp_path, '<motor joint="a" ctrlrange="-5 5"/><motor joint="b" ctrlrange="-5 5"/>')
    )
    bad_file = _arm(tmp_path, '<motor joint="a" ctrlrange="-5 5"/>', name="bad.xml")
    robot = dataclasses.replace(good, mjcf_path=bad_file)
    with pytest.raises(ValueError, match="joint 'b' needs exactly one torque actuator"):
        build_scene(robot)


# -- finding robots: names in any case, registered names, entry points, paths -----------------------------


def test_catalogue_names_in_any_capitalisation():
    iiwa = robots.resolve("iiwa")
    assert robots.resolve("Iiwa") is iiwa and robots.resolve("IIWA") is iiwa and robots.make("IIWA") is iiwa
    assert iiwa.name == "iiwa" and robots.canonical_name("IIWA") == "iiwa"
    assert robots.canonical_name("elsewhere/arm.xml") == "elsewhere/arm.xml"
    assert robots.resolve(iiwa) is iiwa


def test_unknown_names_and_missing_files_say_what_is_accepted(tmp_path):
    with pytest.raises(ValueError, match="unknown robot name 'r2d2'; known robots: planar2.*path of an MJCF"):
        robots.resolve("r2d2")
    with pytest.raises(ValueError, match="robot 'nowhere/arm.xml': no such MJCF file"):
        robots.resolve("nowhere/arm.xml")
    with pytest.raises(ValueError, match="robot must be a Robot, a robot name or an MJCF path"):
        robots.resolve(3)


@pytest.fixture
def registered():
    added = []

    def register(name, source, **kwargs):
        robots.register(name, source, **kwargs)
        added.append(name)

    yield register
    for name in added:
        if name.casefold() in {n.casefold() for n in robots.names()}:
            robots.unregister(name)


def test_register_a_path_and_a_factory(registered, tmp_path):
    registered("Puma560", PUMA)
    assert robots.resolve("puma560") is robots.resolve("PUMA560")
    assert robots.resolve("puma560").mjcf_path == PUMA and "Puma560" in robots.names()
    assert robots.canonical_name("puma560") == "Puma560"
    registered("puma_home", lambda: robots.from_mjcf(PUMA, name="puma_home", home=np.zeros(6), dq_max=3.0))
    built = robots.resolve("puma_home")
    assert built.dq_max == pytest.approx([3.0] * 6) and robots.resolve("puma_home") is built
    with pytest.raises(ValueError, match="'puma560' is registered already"):
        robots.register("puma560", PUMA)
    registered("puma560", robots.make("keti7").mjcf_path, overwrite=True)
    assert robots.resolve("puma560").name == "keti7"


@pytest.mark.parametrize(
    ("name", "source", "message"),
    [
        ("keti7", PUMA, "is a catalogue robot"),
        ("PANDA", PUMA, r"is a catalogue robot \(panda\)"),
        ("my/arm", PUMA, "must not contain"),
        ("arm.xml", PUMA, "must not contain"),
        ("", PUMA, "non-empty string"),
        ("mine", "no/such/file.xml", "source 'no/such/file.xml' is not a file"),
        ("mine", 42, "source must be an MJCF path or a callable"),
    ],
)
def test_register_refuses_bad_names_and_sources(name, source, message):
    with pytest.raises(ValueError, match=message):
        robots.register(name, source)


def test_a_factory_that_returns_no_robot_is_refused_on_use(registered):
    registered("broken", lambda: "not a robot")
    with pytest.raises(ValueError, match="registered robot 'broken': its factory returned str"):
        robots.resolve("broken")
    with pytest.raises(ValueError, match="'nope' is not registered"):
        robots.unregister("nope")


def test_robots_from_the_entry_point_group(monkeypatch):
    from bdob_gym.robots import registry

    class EntryPoint:
        def __init__(self, name, obj):
            self.name, self.obj = name, obj

        def load(self):
            return self.obj

    points = [EntryPoint("Puma560", str(PUMA)), EntryPoint("keti_again", lambda: robots.make("keti7"))]
    monkeypatch.setattr(registry, "entry_points", lambda group: points if group == "bdob_gym.robots" else [])
    assert "Puma560" in robots.names() and "keti_again" in robots.names()
    assert robots.resolve("puma560").name == "puma560"
    assert robots.resolve("keti_again") is robots.make("keti7")


def test_an_edited_file_is_read_again(tmp_path):
    path = _arm(tmp_path, '<motor joint="a" ctrlrange="-5 5"/><motor joint="b" ctrlrange="-5 5"/>')
    first = robots.resolve(str(path))
    assert robots.resolve(str(path)) is first and robots.resolve(path) is first
    text = path.read_text().replace('ctrlrange="-5 5"/></actuator>', 'ctrlrange="-7 7"/></actuator>')
    path.write_text(text)
    os.utime(path, ns=(path.stat().st_atime_ns, path.stat().st_mtime_ns + 10**9))
    assert robots.resolve(str(path)).tau_max == pytest.approx([5.0, 7.0])


# -- check_robot -----------------------------------------------------------------------------------------


def test_check_robot_passes_a_good_arm():
    report = robots.check_robot(str(PUMA), states=5, motion_s=0.3)
    assert report.passed, str(report)
    assert [c.name for c in report.checks] == list(CHECKS)
    assert report["inverse_dynamics"].value < 1e-9 and report["rob_residual"].value < 1e-2
    assert str(report).startswith(f"{PUMA}: passed (10 passed, 0 failed, 0 skipped)")
    assert report.to_dict()["checks"][0] == {
        "name": "load",
        "status": "pass",
        "detail": f"'puma560': 6 joints from {PUMA}",
        "value": None,
        "limit": None,
    }


def test_check_robot_reports_a_file_it_cannot_load(tmp_path):
    path = _arm(tmp_path, '<motor joint="a" ctrlrange="-5 5"/>')
    report = robots.check_robot(str(path))
    assert not report.passed
    assert (
        report["load"].status == "fail"
        and "joint 'b' needs exactly one torque actuator" in report["load"].detail
    )
    assert all(c.status == "skip" for c in report.checks[1:])
    assert "FAIL  load" in str(report) and "SKIP  rob_residual" in str(report)


def test_check_robot_finds_limits_the_motors_cannot_apply_and_an_arm_too_weak_for_its_home(tmp_path):
    path = _arm(tmp_path, '<motor joint="a" ctrlrange="-5 5"/><motor joint="b" ctrlrange="-5 5"/>')
    strong = robots.from_mjcf(path)
    claims_more = dataclasses.replace(strong, tau_max=np.array([5.0, 9.0]))
    report = robots.check_robot(claims_more)
    assert report["actuators"].status == "fail"
    assert "joint 'b': the robot's torque limit 9 N m exceeds its motor's 5 N m" in report["actuators"].detail
    weak = robots.from_mjcf(
        _arm(
            tmp_path,
            '<motor joint="a" ctrlrange="-1 1"/><motor joint="b" ctrlrange="-1 1"/>',
            name="weak.xml",
        )
    )
    report = robots.check_robot(weak, states=3, motion_s=0.1)
    assert report["limits"].status == "fail" and "joint 'a': gravity at home needs" in report["limits"].detail


def test_check_robot_refuses_bad_arguments():
    for kwargs, message in (
        ({"states": 0}, "states must be a positive integer"),
        ({"motion_s": -1.0}, "motion_s"),
    ):
        with pytest.raises(ValueError, match=message):
            robots.check_robot("planar2", **kwargs)


def test_check_robot_command_line(tmp_path, capsys):
    from bdob_gym.robot_check import main

    out = tmp_path / "report.json"
    assert main([str(PUMA), "--states", "3", "--motion-s", "0.2", "--json", str(out)]) == 0
    assert "puma560.xml: passed" in capsys.readouterr().out
    assert json.loads(out.read_text())["passed"] is True
    bad = _arm(tmp_path, '<motor joint="a" ctrlrange="-5 5"/>')
    assert main([str(bad)]) == 1
    assert "FAILED" in capsys.readouterr().out
    assert main(["planar2", "--states", "0"]) == 2
    assert capsys.readouterr().err.strip() == "bdob-gym: error: states must be a positive integer, got 0"
