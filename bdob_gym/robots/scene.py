"""The MuJoCo scene of one arm, compiled once and reused for every episode.

The scene is the robot's own MJCF plus two kinds of placeholders whose parameters are set at run time
(MuJoCo reads ``body_mass``, ``body_inertia``, ``body_ipos``, ``mocap_pos``, ``geom_size``,
``geom_conaffinity`` and ``geom_solref`` at every step, so nothing is recompiled between episodes):

- a **payload** body welded to the flange, massless until a model error gives it mass;
- **body slots**, each a mocap body carrying a sphere on a slide joint, parked far away with collisions
  off; the contact generator turns one into a human body part (mass, size, stiffness, approach speed).

Collisions: every contact is an explicit ``<pair>`` between a robot collision geom and a slot geom
(``condim`` 1, ``solimp = 0.999 0.999 0.001``, a negative ``solref`` set per contact), and all geoms
have ``contype = conaffinity = 0``: the arm touches body parts but never itself, and each pair keeps its
own parameters out of MuJoCo's solmix averaging (docs/dependencies.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from bdob_gym.robots.actuators import JointMotor, in_joint_order, joint_motors
from bdob_gym.robots.robot import Robot, is_below

PAYLOAD_BODY = "bdob_payload"
PARK_POSITION = np.array([0.0, 0.0, -50.0])


def _slot_name(i: int) -> str:
    return f"bdob_slot{i}"


CONTACT_SOLIMP = [0.999, 0.999, 0.001, 0.5, 2.0]


@dataclass(frozen=True)
class BodySlot:
    """Indices of one placeholder body in the compiled scene; ``pair_ids``: its contact pairs with the
    robot's collision geoms (``pair_geoms``, same order)."""

    mocap_id: int
    body_id: int
    geom_id: int
    joint_id: int
    qpos_adr: int
    dof_adr: int
    pair_ids: tuple[int, ...]
    pair_geoms: tuple[int, ...]


@dataclass(frozen=True)
class Scene:
    """A compiled MuJoCo model of one arm and the indices that map it to the `Robot`.

    Attributes:
        robot: the catalogue entry.
        model: the compiled model (owned by one `Plant`; copy it for a second plant).
        qpos_adr, dof_adr: addresses of the robot joints in ``qpos`` and in ``qvel``/``qfrc_*``.
        actuator_ids: the torque actuator of each joint.
        link_body_ids: bodies moved by the robot joints (payload and slots excluded).
        robot_geom_ids: collision geoms of the arm.
        payload_body_id: the payload placeholder.
        flange_body_id: the flange body.
        slots: body-part placeholders.
    """

    robot: Robot
    model: mujoco.MjModel
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuator_ids: np.ndarray
    link_body_ids: np.ndarray
    robot_geom_ids: np.ndarray
    payload_body_id: int
    flange_body_id: int
    slots: tuple[BodySlot, ...]


INTEGRATORS = {
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


def build_scene(
    robot: Robot, *, timestep: float = 1e-4, n_body_slots: int = 1, integrator: str = "RK4"
) -> Scene:
    """Compile the scene of ``robot`` with physics step ``timestep`` (s) and ``n_body_slots`` placeholders.

    The default integrator is RK4: with MuJoCo's semi-implicit Euler at 0.1 ms the plant's trajectory
    departs from the continuous dynamics enough for an exact-model momentum observer to read about
    4e-4 N m of phantom torque on the paper's cycle; with RK4 it reads below 1e-6 N m (measured,
    ``tests/test_detectors.py``).

    Each joint's actuator is found by its joint, whatever its name (`bdob_gym.robots.actuators`); a motor
    with a gear, or motors out of joint order, are replaced in the scene by gear-1 motors in joint order
    with the same torque limits, so that ``ctrl`` holds the joint torques, N m, in one slice.
    """
    if not (np.isfinite(timestep) and timestep > 0):
        raise ValueError(f"timestep must be a positive number of seconds, got {timestep!r}")
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {integrator!r}")
    if not isinstance(n_body_slots, int) or n_body_slots < 0:
        raise ValueError(f"n_body_slots must be a non-negative integer, got {n_body_slots!r}")
    spec = mujoco.MjSpec.from_file(str(robot.mjcf_path))
    spec.option.timestep = timestep
    spec.option.integrator = INTEGRATORS[integrator]
    for i, name in enumerate(robot.joint_names):
        joint = spec.joint(name)
        joint.armature = robot.armature[i]
        if np.ndim(joint.damping):  # [linear, nonlinear terms] (mujoco 3.9); one number on 3.3.7
            joint.damping = [robot.damping[i]] + [0.0] * (len(joint.damping) - 1)
        else:
            joint.damping = robot.damping[i]
        joint.frictionloss = robot.frictionloss[i]
    collision_geoms = []
    for i, geom in enumerate(spec.geoms):
        if geom.contype or geom.conaffinity:
            geom.name = geom.name or f"bdob_robot_geom{i}"
            collision_geoms.append(geom.name)
        geom.contype, geom.conaffinity = 0, 0
    payload = spec.body(robot.flange_body).add_body(name=PAYLOAD_BODY)
    payload.mass = 0.0
    payload.inertia = [0.0, 0.0, 0.0]
    payload.explicitinertial = True
    for i in range(n_body_slots):
        base = spec.worldbody.add_body(
            name=_slot_name(i) + "_base", mocap=True, pos=PARK_POSITION + np.array([float(i), 0.0, 0.0])
        )
        part = base.add_body(name=_slot_name(i), gravcomp=1.0)
        part.mass = 1.0
        part.inertia = [1e-3, 1e-3, 1e-3]
        part.explicitinertial = True
        part.add_joint(name=_slot_name(i) + "_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
        part.add_geom(
            name=_slot_name(i) + "_geom",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[0.05, 0, 0],
            contype=0,
            conaffinity=0,
            rgba=[0.9, 0.6, 0.5, 1.0],
        )
        for geom_name in collision_geoms:
            spec.add_pair(
                name=f"{_slot_name(i)}_{geom_name}",
                geomname1=geom_name,
                geomname2=_slot_name(i) + "_geom",
                condim=1,
                solref=[-1e4, 0.0],
                solimp=CONTACT_SOLIMP,
            )
    model = spec.compile()

    def jid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    joints = [jid(n) for n in robot.joint_names]
    motors = joint_motors(model, joints, robot.mjcf_path)
    if not (in_joint_order(motors) and all(m.canonical for m in motors)):
        model = _with_canonical_motors(spec, motors)
        motors = joint_motors(model, joints, robot.mjcf_path)
    actuators = [m.actuator_id for m in motors]
    payload_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, PAYLOAD_BODY)
    first_link = model.jnt_bodyid[joints[0]]
    slot_bodies = set()
    slots = []
    for i in range(n_body_slots):
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, _slot_name(i))
        joint = jid(_slot_name(i) + "_slide")
        slots.append(
            BodySlot(
                mocap_id=int(model.body_mocapid[model.body_parentid[body]]),
                body_id=body,
                geom_id=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, _slot_name(i) + "_geom"),
                joint_id=joint,
                qpos_adr=int(model.jnt_qposadr[joint]),
                dof_adr=int(model.jnt_dofadr[joint]),
                pair_ids=tuple(
                    mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PAIR, f"{_slot_name(i)}_{g}")
                    for g in collision_geoms
                ),
                pair_geoms=tuple(
                    mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in collision_geoms
                ),
            )
        )
        slot_bodies.update([body, model.body_parentid[body]])
    links = [
        b
        for b in range(model.nbody)
        if b != payload_id and b not in slot_bodies and is_below(model, b, first_link)
    ]
    geoms = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in collision_geoms]
    return Scene(
        robot=robot,
        model=model,
        qpos_adr=model.jnt_qposadr[joints].copy(),
        dof_adr=model.jnt_dofadr[joints].copy(),
        actuator_ids=np.array(actuators),
        link_body_ids=np.array(links),
        robot_geom_ids=np.array(geoms, dtype=int),
        payload_body_id=payload_id,
        flange_body_id=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.flange_body),
        slots=tuple(slots),
    )


def _with_canonical_motors(spec: mujoco.MjSpec, motors: tuple[JointMotor, ...]) -> mujoco.MjModel:
    """Recompile ``spec`` with the motors replaced by gear-1 torque motors, added in joint order after the
    other actuators, each limited to its joint's symmetric torque limit."""
    old = [spec.actuators[m.actuator_id] for m in motors]
    for actuator in old:
        spec.delete(actuator)
    for m in motors:
        spec.add_actuator(
            name=m.name,
            target=m.joint,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gear=[1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ctrllimited=True,
            ctrlrange=[-m.tau_max, m.tau_max],
        )
    return spec.compile()
