"""Physics in a user's MJCF file that the nominal model (Pinocchio) cannot see is refused when the file
loads, in one line naming the element (`bdob_gym.robots.unmodelled`); physics it models (gravity from
``<option gravity>``, linear joint springs, body ``gravcomp``) loads and passes the exact-model check;
every catalogue arm still loads."""

import re
from pathlib import Path

import pytest

from bdob_gym import robots
from bdob_gym.nominal import NominalModel
from bdob_gym.robots import catalogue

PLANAR2 = (Path(robots.__file__).parent / "assets" / "planar2.xml").read_text()
JOINT1 = '<joint name="joint1" type="hinge" axis="0 -1 0" limited="true" range="-3.1 3.1" damping="0"/>'
assert JOINT1 in PLANAR2


def _write(tmp_path: Path, text: str, name: str = "arm.xml") -> Path:
    assert text != PLANAR2, "the edit did not apply"
    path = tmp_path / name
    path.write_text(text)
    return path


def _option(text: str) -> str:
    return PLANAR2.replace('<compiler angle="radian"/>', f'<compiler angle="radian"/>{text}')


def _before_end(text: str) -> str:
    return PLANAR2.replace("</mujoco>", f"{text}</mujoco>")


def _refusal(path: Path) -> str:
    """The one-line ValueError that `robots.resolve` gives for ``path``."""
    with pytest.raises(ValueError) as info:
        robots.resolve(str(path))
    message = str(info.value)
    assert "\n" not in message
    return message


SPRUNG = PLANAR2.replace(JOINT1, JOINT1.replace('damping="0"', 'damping="0" stiffness="50"'))
COMPENSATED = PLANAR2.replace(
    '<body name="link2" pos="0.5 0 0">', '<body name="link2" pos="0.5 0 0" gravcomp="1">'
)

REFUSED = {
    "nonlinear joint stiffness": (
        lambda: PLANAR2.replace(JOINT1, JOINT1.replace('damping="0"', 'damping="0" stiffness="0 2 3"')),
        r"joint 'joint1' has a nonlinear stiffness, .*does not model",
    ),
    "nonlinear joint damping": (
        lambda: PLANAR2.replace(JOINT1, JOINT1.replace('damping="0"', 'damping="1 2 3"')),
        r"joint 'joint1' has a nonlinear damping .*does not model",
    ),
    "passive tendon": (
        lambda: _before_end(
            '<tendon><fixed name="couple" stiffness="20">'
            '<joint joint="joint1" coef="1"/><joint joint="joint2" coef="-1"/></fixed></tendon>'
        ),
        r"tendon 'couple' has stiffness 20 .*does not model",
    ),
    "limited tendon": (
        lambda: _before_end(
            '<tendon><fixed name="stop" range="-0.5 0.5">'
            '<joint joint="joint1" coef="1"/><joint joint="joint2" coef="-1"/></fixed></tendon>'
        ),
        r"tendon 'stop' has a range .*does not model",
    ),
    "equality": (
        lambda: _before_end('<equality><joint name="lock" joint1="joint2" joint2="joint1"/></equality>'),
        r"equality 'lock' \(a joint constraint\) .*does not model",
    ),
    "actuatorgravcomp": (
        lambda: COMPENSATED.replace('<joint name="joint2"', '<joint name="joint2" actuatorgravcomp="true"'),
        r"joint 'joint2' has actuatorgravcomp=\"true\" .*does not model",
    ),
    "density": (lambda: _option('<option density="1.2"/>'), r"<option density=\"1.2\"> .*does not model"),
    "viscosity": (
        lambda: _option('<option viscosity="0.5"/>'),
        r"<option viscosity=\"0.5\"> .*does not model",
    ),
    "inverted range": (
        lambda: PLANAR2.replace('limited="true" range="-3.1 3.1"', 'range="3.1 -3.1"', 1),
        r"joint 'joint1' has range 3.1 -3.1 rad .*MuJoCo compiles as an unlimited joint",
    ),
    "ctrlrange 1e30": (
        lambda: PLANAR2.replace('ctrlrange="-200 200"', 'ctrlrange="-1e30 1e30"'),
        r"joint 'joint1': its actuator 'torq_j1' limits the torque to 1e\+30 N m \(its ctrlrange\)",
    ),
    "disabled gravity (caught by the dynamics check)": (
        lambda: _option('<option><flag gravity="disable"/></option>'),
        r"joint 'joint\d': MuJoCo's inverse dynamics .* differs from the nominal model's \(Pinocchio\)",
    ),
}


@pytest.mark.parametrize("case", list(REFUSED))
def test_unmodelled_physics_is_refused_in_one_line_naming_it(tmp_path, case):
    edit, shown = REFUSED[case]
    path = _write(tmp_path, edit())
    message = _refusal(path)
    assert message.startswith(f"{path}: ") or message.startswith(f"from_mjcf: {path}: ")
    assert re.search(shown, message), message


def test_an_included_file_that_sets_a_spring_is_modelled(tmp_path):
    (tmp_path / "springs.xml").write_text('<mujoco><default><joint stiffness="50"/></default></mujoco>')
    path = _write(tmp_path, _option('<include file="springs.xml"/>'))
    robot = robots.resolve(str(path))
    assert list(NominalModel(robot).stiffness) == [50.0, 50.0]


def test_every_way_in_refuses_it(tmp_path):
    """A registered name and `from_mjcf` refuse what a path refuses (suites, ``--robot`` and the
    environments go through `robots.resolve`)."""
    edit, shown = REFUSED["equality"]
    path = _write(tmp_path, edit())
    with pytest.raises(ValueError, match=shown):
        robots.from_mjcf(path)
    robots.register("coupled_arm", path)
    try:
        with pytest.raises(ValueError, match=shown):
            robots.resolve("coupled_arm")
    finally:
        robots.unregister("coupled_arm")


def test_inert_elements_load(tmp_path):
    """A tendon without stiffness, damping, friction, armature or range does nothing; an inactive equality
    is never activated by bdob-gym; gravcomp on a body fixed to the world moves nothing; an unlimited
    joint with the default range is unlimited."""
    text = _before_end(
        '<tendon><fixed name="measure"><joint joint="joint1" coef="1"/><joint joint="joint2" coef="-1"/>'
        '</fixed></tendon><equality><joint name="off" joint1="joint2" joint2="joint1" active="false"/>'
        "</equality>"
    ).replace('<body name="base" pos="0 0 0">', '<body name="base" pos="0 0 0" gravcomp="1">')
    text = text.replace('limited="true" range="-3.1 3.1"', 'limited="false"', 1)
    robot = robots.resolve(str(_write(tmp_path, text)))
    assert robot.q_min[0] < -6 and robot.q_max[0] > 6


MODELLED = {
    "joint spring": SPRUNG,
    "joint spring with springref": SPRUNG.replace('stiffness="50"', 'stiffness="50" springref="0.3"'),
    "gravcomp 1": COMPENSATED,
    "gravcomp 0.5 with a spring": COMPENSATED.replace('gravcomp="1"', 'gravcomp="0.5"').replace(
        JOINT1, JOINT1.replace('damping="0"', 'damping="0" stiffness="20" springref="-0.2"')
    ),
}


@pytest.mark.parametrize("case", list(MODELLED))
def test_springs_and_gravcomp_are_modelled(tmp_path, case):
    """A joint spring and body gravity compensation load (no refusal) and pass the exact-model check:
    the nominal model carries them in G (`bdob_gym.nominal`)."""
    robot = robots.resolve(str(_write(tmp_path, MODELLED[case])))
    report = robots.check_robot(robot, states=5, motion_s=0.3)
    for name in ("inverse_dynamics", "mass_matrix", "gravity", "tracking", "rob_residual"):
        assert report[name].passed, report[name].detail
    assert report["gravity"].value < 1e-9 and report["rob_residual"].value < 1e-6


@pytest.mark.parametrize("gravity", ["0 0 -3.7", "2 0 -9.6", "0 0 0"])
def test_non_default_gravity_is_modelled(tmp_path, gravity):
    path = _write(tmp_path, _option(f'<option gravity="{gravity}"/>'))
    robot = robots.resolve(str(path))
    report = robots.check_robot(robot, states=5, motion_s=0.3)
    for name in ("inverse_dynamics", "mass_matrix", "gravity", "rob_residual"):
        assert report[name].passed, report[name].detail
    assert report["gravity"].value < 1e-9


@pytest.mark.parametrize("name", catalogue.names())
def test_every_catalogue_arm_still_loads(name):
    robot = catalogue.from_mjcf(catalogue.builtin(name).mjcf_path)  # the file with from_mjcf's defaults
    assert robot.dof == catalogue.builtin(name).dof
    assert robots.resolve(name.upper()).name == name
