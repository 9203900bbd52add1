"""Writing identified parameters into a copy of a robot's MJCF file.

The copy is the robot's own file (parsed with ``xml.etree``; the comments inside ``<mujoco>`` and the rest
kept) with:

- each moving link's ``<inertial>`` replaced by the identified one: ``mass``, ``pos`` (centre of mass) and
  ``fullinertia`` (I_xx I_yy I_zz I_xy I_xz I_yz about the centre of mass, MuJoCo's order), in the MJCF body
  frame. Pinocchio's parser places a joint's frame at its body's frame (the joint frame = MJCF body frame
  for the catalogue arms, measured); `joint_frames` measures the placement of each joint frame in its
  body's frame (forward kinematics of both parsers at the reference pose) and the inertia is transformed
  with it, so a joint with a ``pos`` of its own is handled too;
- bodies welded to a moving link (no joint of their own: a flange, a hand) get a zero ``<inertial>``,
  because Pinocchio merges them into their parent joint's inertia, which the identified link already holds;
- every joint's ``armature``, ``damping`` and ``frictionloss`` set to the given values, so that
  `bdob_gym.robots.from_mjcf` (and `bdob_gym.robots.resolve` of the path) reads them as the catalogue does
  (a catalogue `Robot` may carry values that override its file, e.g. robosuite's joint defaults; the copy
  holds the values themselves);
- asset paths made absolute: every ``file`` of ``<mesh>``, ``<texture>``, ``<hfield>``, ``<skin>`` and
  ``<include>`` resolved against the original file's folder and ``meshdir``/``texturedir``/``assetdir``,
  which are then removed; collision meshes are kept, so the copy may be written anywhere;
- ``<compiler inertiafromgeom="true">`` (which would override explicit inertials) set to ``auto`` and
  ``settotalmass`` (which would rescale the masses) removed.

Bodies and joints inside an ``<include>``d file cannot be edited in the copy: that raises ValueError.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING
from xml.etree import ElementTree

import numpy as np

from bdob_gym.robots.robot import Robot

if TYPE_CHECKING:
    from bdob_gym.identification.regressor import LinkParameters

_ORIENTATION = ("quat", "axisangle", "xyaxes", "zaxis", "euler", "diaginertia", "fullinertia")
_ASSET_DIRS = {"mesh": "meshdir", "skin": "meshdir", "texture": "texturedir", "hfield": "assetdir"}


def _number(value: float) -> str:
    return repr(float(value))


def _numbers(values: Sequence[float]) -> str:
    return " ".join(_number(v) for v in values)


def joint_frames(robot: Robot) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per joint, (R, p): the rotation and position of Pinocchio's joint frame in the MJCF frame of the
    joint's body (identity and zero for the catalogue arms), from forward kinematics of Pinocchio at q = 0
    and of MuJoCo at its reference pose ``qpos0``."""
    import mujoco
    import pinocchio as pin

    pmodel = pin.buildModelFromMJCF(str(robot.mjcf_path))
    pdata = pmodel.createData()
    pin.forwardKinematics(pmodel, pdata, pin.neutral(pmodel))
    mmodel = mujoco.MjModel.from_xml_path(str(robot.mjcf_path))
    mdata = mujoco.MjData(mmodel)
    mujoco.mj_kinematics(mmodel, mdata)
    frames = []
    for i, name in enumerate(robot.joint_names):
        body = mmodel.jnt_bodyid[mujoco.mj_name2id(mmodel, mujoco.mjtObj.mjOBJ_JOINT, name)]
        R_b, p_b = mdata.xmat[body].reshape(3, 3), mdata.xpos[body]
        oMi = pdata.oMi[i + 1]
        frames.append((R_b.T @ oMi.rotation, R_b.T @ (oMi.translation - p_b)))
    return frames


def _parents(root: ElementTree.Element) -> dict[ElementTree.Element, ElementTree.Element]:
    return {child: parent for parent in root.iter() for child in parent}


def _set_inertial(body: ElementTree.Element, mass: float, com: np.ndarray, inertia: np.ndarray) -> None:
    inertial = body.find("inertial")
    if inertial is None:
        inertial = ElementTree.Element("inertial")
        body.insert(0, inertial)
    for attr in _ORIENTATION:
        inertial.attrib.pop(attr, None)
    inertial.set("mass", _number(mass))
    inertial.set("pos", _numbers(com))
    if mass == 0:
        inertial.set("diaginertia", "0 0 0")
        return
    inertial.set(
        "fullinertia",
        _numbers([inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]),
    )


def _absolute_assets(root: ElementTree.Element, folder: Path) -> None:
    dirs: dict[str, str | None] = {}
    for compiler in root.iter("compiler"):
        for attr in ("meshdir", "texturedir", "assetdir"):
            dirs[attr] = compiler.attrib.pop(attr, None) or dirs.get(attr)
    for element in root.iter():
        file = element.get("file")
        if file is None or element.tag not in (*_ASSET_DIRS, "include"):
            continue
        if Path(file).is_absolute():
            continue
        sub = None if element.tag == "include" else dirs.get(_ASSET_DIRS[element.tag]) or dirs.get("assetdir")
        element.set("file", str(((folder / sub) if sub else folder).joinpath(file).resolve()))


def write_identified_mjcf(
    robot: Robot,
    path: str | Path,
    *,
    links: Sequence[LinkParameters],
    armature: np.ndarray,
    damping: np.ndarray,
    frictionloss: np.ndarray,
) -> Path:
    """Write ``robot``'s MJCF with ``links`` (per joint, in the joint frame) and the joint values to ``path``
    (see the module docstring); returns ``path``. ``damping``: N m s/rad; ``frictionloss``: the Coulomb
    friction F_c of F_c tanh(q' / v_eps), N m; ``armature``: kg m^2."""
    n = robot.dof
    if len(links) != n:
        raise ValueError(f"{len(links)} links given, robot {robot.name!r} has {n} joints")
    values = {"armature": armature, "damping": damping, "frictionloss": frictionloss}
    for name, value in values.items():
        value = np.asarray(value, dtype=float)
        if value.shape != (n,) or np.any(value < 0) or not np.all(np.isfinite(value)):
            raise ValueError(f"{name} must be {n} finite non-negative numbers, got {value}")
    source = Path(robot.mjcf_path)
    # comments inside the root are kept (the default parser drops them)
    parser = ElementTree.XMLParser(target=ElementTree.TreeBuilder(insert_comments=True))
    root = ElementTree.parse(source, parser).getroot()
    parent = _parents(root)
    joints = {
        j.get("name"): j
        for j in root.iter("joint")
        if j.get("name") and parent[j].tag in ("body", "worldbody")
    }
    bodies_of_joint = {}
    for i, name in enumerate(robot.joint_names):
        if name not in joints:
            raise ValueError(
                f"joint {name!r} is not in {source} itself (an <include>d file?): cannot edit it"
            )
        joint = joints[name]
        for attr, value in values.items():
            joint.set(attr, _number(value[i]))
        body = parent[joint]
        if len(body.findall("joint")) + len(body.findall("freejoint")) != 1:
            raise ValueError(f"body of joint {name!r} holds more than one joint: not a serial revolute link")
        bodies_of_joint[name] = body
    moving = set(bodies_of_joint.values())
    for (R, p), link, name in zip(joint_frames(robot), links, robot.joint_names, strict=True):
        com = R @ link.com + p
        inertia = R @ link.inertia_com @ R.T
        _set_inertial(bodies_of_joint[name], link.mass, com, 0.5 * (inertia + inertia.T))
    for body in moving:
        for child in body.iter("body"):  # welded descendants: merged by Pinocchio into the moving link
            if child is body or child in moving:
                continue
            ancestor = parent[child]
            while ancestor not in moving:
                ancestor = parent[ancestor]
            if ancestor is body:
                _set_inertial(child, 0.0, np.zeros(3), np.zeros((3, 3)))
    _absolute_assets(root, source.parent)
    for compiler in root.iter("compiler"):
        if compiler.get("inertiafromgeom") == "true":
            compiler.set("inertiafromgeom", "auto")
        compiler.attrib.pop("settotalmass", None)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = (
        f"<!-- Identified copy of {source} (bdob_gym.identification): link inertials and joint "
        "armature, damping and frictionloss replaced, asset paths made absolute. The original's header "
        "comment, which states its catalogue values, is left out. -->"
    )
    path.write_text(header + "\n" + ElementTree.tostring(root, encoding="unicode") + "\n")
    return path
