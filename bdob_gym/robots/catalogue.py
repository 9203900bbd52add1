"""The robot catalogue: the paper's two arms, five commercial arms from robosuite's MJCF files, and
`from_mjcf` for a user's own arm (`bdob_gym.robots.registry` finds a robot by name or path).

The five robosuite arms (panda, iiwa, ur5e, kinova3, jaco) are shipped with bdob-gym under
``assets/robosuite/<name>/``, written by ``scripts/ship_robosuite_arms.py`` from robosuite 1.5.1's
``models/assets/robots/<name>/robot.xml`` (MIT license, ``assets/robosuite/LICENSE``): the same bodies,
inertials, joints and actuators, the collision meshes as their convex hulls (what MuJoCo collides), no
visual meshes; so they need no robosuite (``tests/test_shipped_arms.py`` checks them against it). Home
poses are robosuite's ``init_qpos``; speed limits are the manufacturers' datasheet values.

``franka_panda`` is the same Panda kinematics with the dynamics identified on the real robot by Gaz et al.
(IEEE RA-L 2019) and the Franka Hand at the flange (``assets/franka_panda.xml`` cites its sources): the
nominal model for logs of a real Panda.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from functools import cache, partial
from pathlib import Path
from xml.etree import ElementTree

import numpy as np

from bdob_gym.robots.actuators import joint_motors
from bdob_gym.robots.robot import Robot, is_below
from bdob_gym.robots.unmodelled import refuse_unmodelled, verify_dynamics

_ASSETS = Path(__file__).parent / "assets"


ROBOSUITE_ARMS = ("panda", "iiwa", "ur5e", "kinova3", "jaco")


def shipped_robosuite_xml(folder: str) -> Path:
    """The shipped MJCF of robosuite arm ``folder`` (see the module docstring)."""
    return _ASSETS / "robosuite" / folder / "robot.xml"


def robosuite_robot_xml(folder: str) -> Path:
    """robosuite's own ``robot.xml`` of arm ``folder`` in the installed robosuite, found without importing
    it (its import takes seconds); the source of `shipped_robosuite_xml`."""
    spec = importlib.util.find_spec("robosuite")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError('robosuite is not installed: pip install "bdob-gym[robosuite]"')
    path = Path(next(iter(spec.submodule_search_locations))) / "models/assets/robots" / folder / "robot.xml"
    if not path.is_file():
        raise FileNotFoundError(f"robosuite does not ship {path}")
    return path


def from_mjcf(
    path: str | Path,
    *,
    name: str | None = None,
    flange_body: str | None = None,
    home: np.ndarray | None = None,
    dq_max: np.ndarray | float = 2.0,
    armature: np.ndarray | None = None,
    damping: np.ndarray | None = None,
    frictionloss: np.ndarray | None = None,
    description: str = "",
) -> Robot:
    """Describe a user's arm from an MJCF file.

    Every hinge joint of the file must be driven by exactly one torque actuator, found by its joint whatever
    its name (a ``<motor>`` with a nonzero gear; see `bdob_gym.robots.actuators`); a file that fails is
    refused with one ValueError line naming the joint. Torque limits come from the actuator's
    ``ctrlrange`` (times its gear), its ``forcerange`` and the joint's ``actuatorfrcrange``, the tightest of
    them; position limits from the joint ``range`` (unlimited joints get +-2 pi).

    Linear joint springs and body ``gravcomp`` are modelled (in the nominal model's G,
    `bdob_gym.nominal`). Physics the nominal model cannot see (a nonlinear joint stiffness or damping, a
    passive tendon, an equality constraint, ``actuatorgravcomp``, fluid forces, an inverted joint range;
    `bdob_gym.robots.unmodelled`) is refused in one line naming the element, wherever the file sets it (an
    ``<include>`` too); then Pinocchio and MuJoCo must agree at a few random states
    (`bdob_gym.robots.unmodelled.verify_dynamics`), or the file is refused naming the joint.

    Args:
        path: the MJCF file.
        name: catalogue name; defaults to the MJCF model name.
        flange_body: body where a payload attaches; defaults to the deepest body below the last joint.
        home: home pose, rad; defaults to the keyframe named ``home`` or else the zero pose clipped into
            the joint limits.
        dq_max: joint speed limits, rad/s (scalar or per joint); 2 rad/s if the datasheet is unknown.
        armature, damping, frictionloss: per-joint overrides of the file's values (kg m^2, N m s/rad, N m).
        description: free text.
    """
    import mujoco

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"from_mjcf: path {str(path)!r} is not a file")
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:  # MuJoCo's XML or compile error
        raise ValueError(f"from_mjcf: {path} does not compile: {' '.join(str(exc).split())}") from exc
    hinge = [j for j in range(model.njnt) if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE)]
    if not hinge:
        raise ValueError(f"from_mjcf: {path} has no hinge joints")
    if len(hinge) != model.njnt:
        raise ValueError(
            f"from_mjcf: {path} has non-hinge joints; only fixed-base revolute arms are supported"
        )
    joint_names = tuple(model.joint(j).name for j in hinge)
    motors = joint_motors(model, hinge, path)
    refuse_unmodelled(model, path)
    tau_max = np.array([m.tau_max for m in motors])
    limited = model.jnt_limited[hinge].astype(bool)
    q_min = np.where(limited, model.jnt_range[hinge, 0], -2 * np.pi)
    q_max = np.where(limited, model.jnt_range[hinge, 1], 2 * np.pi)
    if flange_body is None:
        last = model.jnt_bodyid[hinge[-1]]
        below = [b for b in range(model.nbody) if is_below(model, b, last)]
        flange_body = model.body(max(below, key=lambda b: _depth(model, b))).name
    elif mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, flange_body) < 0:
        raise ValueError(f"from_mjcf: flange_body {flange_body!r} is not a body of {path}")
    if home is None:
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
        qpos = model.key_qpos[key] if key >= 0 else np.zeros(model.nq)
        home = np.clip(qpos[model.jnt_qposadr[hinge]], q_min, q_max)
    n = len(hinge)
    dq = np.broadcast_to(np.asarray(dq_max, dtype=float), (n,)).copy()
    dofs = model.jnt_dofadr[hinge]
    joint_values = {
        "armature": model.dof_armature[dofs] if armature is None else armature,
        "damping": model.dof_damping[dofs] if damping is None else damping,
        "frictionloss": model.dof_frictionloss[dofs] if frictionloss is None else frictionloss,
    }
    robot = Robot(
        name=name or model.names[: model.names.index(b"\0")].decode() or path.stem,
        mjcf_path=path,
        joint_names=joint_names,
        actuator_names=tuple(m.name for m in motors),
        flange_body=flange_body,
        home=np.asarray(home, dtype=float),
        q_min=q_min,
        q_max=q_max,
        tau_max=tau_max,
        dq_max=dq,
        **{k: np.asarray(v, dtype=float).copy() for k, v in joint_values.items()},
        description=description or f"from {path}",
    )
    verify_dynamics(robot, source=path)
    return robot


def _depth(model, body: int) -> int:
    depth = 0
    while body > 0:
        body = model.body_parentid[body]
        depth += 1
    return depth


def _planar2() -> Robot:
    return from_mjcf(
        _ASSETS / "planar2.xml",
        name="planar2",
        flange_body="flange",
        home=np.array([0.6, 0.9]),
        dq_max=3.0,
        description="Jung et al. 2014 simulation arm: 2 links in a vertical plane (see planar2.xml)",
    )


def _keti7() -> Robot:
    return from_mjcf(
        _ASSETS / "keti7.xml",
        name="keti7",
        flange_body="flange",
        home=np.zeros(7),
        dq_max=2.0,
        description="Jung et al. 2014 experiment arm: 7-DOF roll-pitch chain, 8.482 kg (see keti7.xml)",
    )


def _franka_panda() -> Robot:
    home, _, _ = _ROBOSUITE_ARMS["panda"]
    return from_mjcf(
        _ASSETS / "franka_panda.xml",
        name="franka_panda",
        flange_body="flange",
        home=np.array(home),
        dq_max=np.array([2.175] * 4 + [2.61] * 3),
        description="Franka Emika Panda with the link inertials and friction identified by Gaz et al., IEEE "
        "RA-L 4(4):4147-4154, 2019, and the Franka Hand (0.73 kg) at the flange; robosuite's panda "
        "kinematics and hulls, no armature (link-side torque sensors); home: robosuite's; speed limits: "
        "Franka Emika Panda datasheet (see franka_panda.xml)",
    )


def _robosuite_joint_defaults(path: Path) -> dict[str, np.ndarray]:
    """The joint attributes robosuite's ``RobotModel`` gives its arms where robot.xml leaves them unset:
    armature 5 / (i + 1) kg m^2, damping 0.1 N m s/rad, frictionloss 0.1 N m (robosuite 1.5.1,
    ``models/robots/robot_model.py``), so that a catalogue arm is the arm robosuite simulates."""
    joints = [j for j in ElementTree.parse(path).iter("joint") if j.get("type", "hinge") == "hinge"]
    defaults = {"armature": lambda i: 5.0 / (i + 1), "damping": lambda i: 0.1, "frictionloss": lambda i: 0.1}
    return {
        attr: np.array([float(j.get(attr, default(i))) for i, j in enumerate(joints)])
        for attr, default in defaults.items()
    }


def robosuite_arm(folder: str, path: Path | None = None) -> Robot:
    """The catalogue entry of robosuite arm ``folder`` read from ``path`` (default: the shipped file;
    `robosuite_robot_xml` gives robosuite's own, which describes the same arm)."""
    home, dq_max, source = _ROBOSUITE_ARMS[folder]
    path = shipped_robosuite_xml(folder) if path is None else path
    return from_mjcf(
        path,
        name=folder,
        flange_body="right_hand",
        home=np.array(home),
        dq_max=np.array(dq_max),
        **_robosuite_joint_defaults(path),
        description=f"robosuite 1.5.1 {folder}/robot.xml (shipped, collision meshes as convex hulls) with "
        f"robosuite's joint defaults; speed limits: {source}",
    )


# home pose (robosuite's init_qpos), rad; speed limits, rad/s; their source
_ROBOSUITE_ARMS: dict[str, tuple[list[float], list[float], str]] = {
    "panda": (
        [0.0, np.pi / 16, 0.0, -np.pi / 2 - np.pi / 3, 0.0, np.pi - 0.2, np.pi / 4],
        [2.175] * 4 + [2.61] * 3,
        "Franka Emika Panda datasheet",
    ),
    "iiwa": (
        [0.0, 0.65, 0.0, -1.89, 0.0, 0.6, 0.0],
        [1.48, 1.48, 1.75, 1.31, 2.27, 2.36, 2.36],
        "KUKA LBR iiwa 14 R820 datasheet",
    ),
    "ur5e": (
        [-0.47, -1.735, 2.48, -2.275, -1.59, -1.991],
        [np.pi] * 6,
        "Universal Robots UR5e datasheet (180 deg/s)",
    ),
    "kinova3": (
        [0.0, 0.65, 0.0, 1.89, 0.0, 0.6, -np.pi / 2],
        [1.39] * 4 + [1.22] * 3,
        "Kinova Gen3 datasheet (79.6 / 69.9 deg/s)",
    ),
    "jaco": (
        [3.192, 3.68, 0.0, 1.17, 0.05, 3.76, 3.142],
        [0.84] * 7,
        "Kinova Jaco2 datasheet (48 deg/s)",
    ),
}


_BUILDERS: dict[str, Callable[[], Robot]] = {
    "planar2": _planar2,
    "keti7": _keti7,
    **{name: partial(robosuite_arm, name) for name in ROBOSUITE_ARMS},
    "franka_panda": _franka_panda,
}


def names() -> list[str]:
    """Names of the catalogue robots (`bdob_gym.robots.names` adds registered and plug-in robots)."""
    return list(_BUILDERS)


@cache
def builtin(name: str) -> Robot:
    """The catalogue robot spelled exactly ``name`` (see `names`), built once per process."""
    if name not in _BUILDERS:
        raise ValueError(f"unknown catalogue robot {name!r}; catalogue robots: {', '.join(_BUILDERS)}")
    return _BUILDERS[name]()


def make(robot: str | Path | Robot) -> Robot:
    """The robot ``robot`` names: a catalogue name in any capitalisation, a registered name or a path to
    an MJCF file (`bdob_gym.robots.resolve`)."""
    from bdob_gym.robots.registry import resolve

    return resolve(robot)
