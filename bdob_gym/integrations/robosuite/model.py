"""bdob-gym's placeholders inside robosuite's MuJoCo model, and the map from that model to a `Scene`.

robosuite builds its MJCF in ``_load_model`` (a ``ManipulationTask``: arena, robot with gripper and mount,
objects). `insert_placeholders` adds, once, what `bdob_gym.robots.scene.build_scene` adds to a catalogue
arm: a massless **payload** body welded to the flange (``robot0_right_hand``) and **body slots** (a mocap
body carrying a sphere on a slide joint, parked far below the floor, touching nothing but the robot, through
explicit ``<pair>`` elements with ``condim`` 1, ``solimp = 0.999 0.999 0.001`` and a negative ``solref`` set
per contact, docs/dependencies.md). The slot geoms have ``contype = conaffinity = 0``, so robosuite's own
contacts (gripper and objects, objects and table) are untouched. Everything the contact driver and the
model error change afterwards is a runtime field: with ``hard_reset=False`` the model is compiled once.

`robosuite_scene` then describes the compiled model as a `Scene`, so that `ContactDriver` and
`ModelError.apply` work on it unchanged; `gripper_tool` lumps the gripper into a `ToolInertia` for the
nominal model (an integrator configures the tool's load on a real arm).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from bdob_gym.nominal import ToolInertia
from bdob_gym.robots.robot import Robot, is_below
from bdob_gym.robots.scene import CONTACT_SOLIMP, PARK_POSITION, PAYLOAD_BODY, BodySlot, Scene

PREFIX = "robot0_"
FLANGE = PREFIX + "right_hand"


def _slot(i: int) -> str:
    return f"bdob_slot{i}"


def _fmt(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)


def collision_geom_names(robot_root: ET.Element) -> list[str]:
    """Names of the collision geoms under ``robot_root`` (robot and gripper): geoms that collide by their
    own ``contype``/``conaffinity`` (MJCF default 1). robosuite names every geom it prefixes."""
    names = []
    for geom in robot_root.iter("geom"):
        if geom.get("contype", "1") != "0" or geom.get("conaffinity", "1") != "0":
            name = geom.get("name")
            if name is None:
                raise ValueError("a collision geom of the robot has no name; robosuite names all of them")
            names.append(name)
    return names


def insert_placeholders(task_model, n_body_slots: int = 1) -> list[str]:
    """Add the payload body and ``n_body_slots`` body slots to robosuite's ``task_model`` (its
    ``ManipulationTask``, before compilation). Returns the robot collision geoms paired with the slots."""
    if not isinstance(n_body_slots, int) or n_body_slots < 1:
        raise ValueError(f"n_body_slots must be a positive integer, got {n_body_slots!r}")
    worldbody = task_model.worldbody
    root = worldbody.find(f".//body[@name='{PREFIX}base']")
    flange = worldbody.find(f".//body[@name='{FLANGE}']")
    if root is None or flange is None:
        raise ValueError(
            f"robosuite model has no {PREFIX}base / {FLANGE} body: one single-arm robot is needed"
        )
    payload = ET.SubElement(flange, "body", name=PAYLOAD_BODY, pos="0 0 0")
    ET.SubElement(payload, "inertial", pos="0 0 0", mass="0", diaginertia="0 0 0")
    geoms = collision_geom_names(root)
    for i in range(n_body_slots):
        park = PARK_POSITION + np.array([i, 0.0, 0.0])
        base = ET.SubElement(worldbody, "body", name=_slot(i) + "_base", mocap="true", pos=_fmt(park))
        part = ET.SubElement(base, "body", name=_slot(i), gravcomp="1")
        ET.SubElement(part, "inertial", pos="0 0 0", mass="1", diaginertia="1e-3 1e-3 1e-3")
        ET.SubElement(
            part,
            "joint",
            name=_slot(i) + "_slide",
            type="slide",
            axis="1 0 0",
            limited="false",
            armature="0",
            damping="0",
            frictionloss="0",
            stiffness="0",
        )
        ET.SubElement(
            part,
            "geom",
            name=_slot(i) + "_geom",
            type="sphere",
            size="0.05",
            contype="0",
            conaffinity="0",
            group="1",
            rgba="0.9 0.6 0.5 1",
        )
        for geom in geoms:
            ET.SubElement(
                task_model.contact,
                "pair",
                name=f"{_slot(i)}_{geom}",
                geom1=geom,
                geom2=_slot(i) + "_geom",
                condim="1",
                solref="-10000 0",
                solimp=_fmt(CONTACT_SOLIMP),
            )
    return geoms


def robosuite_scene(robot: Robot, model: mujoco.MjModel, geoms: list[str], n_body_slots: int = 1) -> Scene:
    """The `Scene` view of robosuite's compiled ``model`` for the catalogue arm ``robot``.

    Link bodies (what the model error scales and contacts touch) are the arm's own bodies below its first
    joint; the gripper is part of the nominal model (`gripper_tool`) and of the collision geoms."""

    def id_of(kind, name: str) -> int:
        i = mujoco.mj_name2id(model, kind, name)
        if i < 0:
            raise ValueError(f"robosuite model has no {kind.name[6:].lower()} {name!r}")
        return i

    joints = [id_of(mujoco.mjtObj.mjOBJ_JOINT, PREFIX + n) for n in robot.joint_names]
    first_link = int(model.jnt_bodyid[joints[0]])
    payload = id_of(mujoco.mjtObj.mjOBJ_BODY, PAYLOAD_BODY)
    links = [
        b
        for b in range(model.nbody)
        if b != payload and model.body(b).name.startswith(PREFIX) and is_below(model, b, first_link)
    ]
    geom_ids = tuple(id_of(mujoco.mjtObj.mjOBJ_GEOM, g) for g in geoms)
    slots = []
    for i in range(n_body_slots):
        body = id_of(mujoco.mjtObj.mjOBJ_BODY, _slot(i))
        joint = id_of(mujoco.mjtObj.mjOBJ_JOINT, _slot(i) + "_slide")
        slots.append(
            BodySlot(
                mocap_id=int(model.body_mocapid[model.body_parentid[body]]),
                body_id=body,
                geom_id=id_of(mujoco.mjtObj.mjOBJ_GEOM, _slot(i) + "_geom"),
                joint_id=joint,
                qpos_adr=int(model.jnt_qposadr[joint]),
                dof_adr=int(model.jnt_dofadr[joint]),
                pair_ids=tuple(id_of(mujoco.mjtObj.mjOBJ_PAIR, f"{_slot(i)}_{g}") for g in geoms),
                pair_geoms=geom_ids,
            )
        )
    return Scene(
        robot=robot,
        model=model,
        qpos_adr=model.jnt_qposadr[joints].copy(),
        dof_adr=model.jnt_dofadr[joints].copy(),
        actuator_ids=np.array(
            [
                next(
                    a
                    for a in range(model.nu)
                    if model.actuator_trnid[a, 0] == j and model.actuator_trntype[a] == 0
                )
                for j in joints
            ]
        ),
        link_body_ids=np.array(links),
        robot_geom_ids=np.array(geom_ids, dtype=int),
        payload_body_id=payload,
        flange_body_id=id_of(mujoco.mjtObj.mjOBJ_BODY, FLANGE),
        slots=tuple(slots),
    )


def gripper_tool(model: mujoco.MjModel, data: mujoco.MjData, flange: int, payload: int) -> ToolInertia:
    """Mass, centre of mass and inertia of everything rigidly below ``flange`` that the catalogue arm
    lacks (robosuite's gripper, fingers where ``data`` holds them), in the flange frame.

    Parallel-axis sum over the bodies: I = sum R_b I_b R_b^T + m_b (|r_b|^2 1 - r_b r_b^T), r_b from the
    tool's centre of mass (``data`` must hold the kinematics, e.g. after ``mj_forward``)."""
    bodies = [
        b
        for b in range(model.nbody)
        if b not in (flange, payload)
        and is_below(model, b, flange)
        and not model.body(b).name.startswith(PREFIX)
    ]
    R_f, p_f = data.xmat[flange].reshape(3, 3), data.xpos[flange]
    masses = model.body_mass[bodies]
    mass = float(masses.sum())
    if mass <= 0:
        return ToolInertia(0.0, np.zeros(3), np.zeros((3, 3)))
    coms = (data.xipos[bodies] - p_f) @ R_f  # in the flange frame
    com = masses @ coms / mass
    inertia = np.zeros((3, 3))
    for b, m, c in zip(bodies, masses, coms, strict=True):
        R = R_f.T @ data.ximat[b].reshape(3, 3)
        r = c - com
        inertia += R @ np.diag(model.body_inertia[b]) @ R.T + m * (r @ r * np.eye(3) - np.outer(r, r))
    return ToolInertia(mass, com, inertia)
