"""The nominal dynamic model: what the controller and the detectors believe about the arm (Pinocchio).

Built from the robot's catalogue MJCF, so it holds the catalogue values and none of the model error that
`bdob_gym.simulation.model_error` applies to the plant. Equation (docs/design.md):

    M(q) q'' + C(q, q') q' + G(q) + tau_f(q') = tau_J + tau_ext

with the catalogue armature in M and the nominal friction ``tau_f(q') = D q' + F_c tanh(q' / v_eps)`` from
the catalogue ``damping`` and ``frictionloss`` (the smooth Coulomb law the plant applies too).

`NominalModel.terms` computes, once per control step, every term a detector needs (M, C, G, the
generalized momentum p = M q' and C^T q'), so that several detectors share one evaluation.

Gravity is the MJCF's ``<option gravity="...">`` (MuJoCo's default (0, 0, -9.81) m/s^2 where the file sets
none), read with MuJoCo's parser, because Pinocchio's MJCF parser ignores that option and always uses
(0, 0, -9.81). ``armature=False`` leaves the rotor inertia out of M (the model a link-side joint torque
sensor sees: it measures the torque after the gear, which does not accelerate the rotor).

G(q) also carries the two configuration-dependent passive forces MuJoCo applies that a real arm can have
(read from MuJoCo's compile of the MJCF, `mjcf_passive`; Pinocchio's parser reads neither):

    G(q) = sum_b (1 - gravcomp_b) m_b J_b(q)^T (-g) + K (q - q_spring)

- a body's ``gravcomp`` (a counterweight or a compensating spring): MuJoCo applies the upward force
  gravcomp_b m_b |g| at the body's centre of mass, so the joints carry only (1 - gravcomp_b) of its weight;
- a linear joint spring (joint ``stiffness`` k and ``springref``, MuJoCo's ``qpos_spring``): MuJoCo
  applies the passive torque -k (q - q_spring), which the joints hold like gravity.

The energy observer's potential is the matching U(q) = U_g(q) (weights scaled by 1 - gravcomp_b)
+ 1/2 (q - q_spring)^T K (q - q_spring), so that dU/dq = G. An arm with neither (every catalogue arm) takes
the gravity-only code path unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from bdob_gym.friction import COULOMB_VELOCITY, coulomb_friction
from bdob_gym.kernels import nominal_products
from bdob_gym.robots.robot import Robot

_pin = None


def _pinocchio():
    """Pinocchio, imported on first use (``import bdob_gym`` stays light) and kept for the hot path."""
    global _pin
    import pinocchio

    _pin = pinocchio
    return pinocchio


class NominalTerms(NamedTuple):
    """Nominal-model terms at one sample (q, q'), all in SI units (N m, kg m^2, N m s).

    Attributes:
        q, dq: the state they were evaluated at.
        M: joint-space inertia matrix M(q), symmetric, armature included (unless ``armature=False``).
        C: Coriolis matrix C(q, q') with M' - 2C skew-symmetric (Pinocchio ``computeCoriolisMatrix``).
        G: generalized gravity G(q), gravity compensation and joint springs included (see the module).
        p: generalized momentum M(q) q'.
        Cdq: C(q, q') q'.
        CTdq: C(q, q')^T q' (the momentum observer's term, De Luca & Mattone 2005).
        friction: nominal friction torque tau_f(q').
        potential: potential energy U(q), J (gravity, gravity compensation and joint springs; the energy
            observer's term, dU/dq = G).
    """

    q: np.ndarray
    dq: np.ndarray
    M: np.ndarray
    C: np.ndarray
    G: np.ndarray
    p: np.ndarray
    Cdq: np.ndarray
    CTdq: np.ndarray
    friction: np.ndarray
    potential: float


@dataclass(frozen=True)
class TermsBatch:
    """`NominalTerms` of a whole recording, stacked along the first axis (T samples)."""

    M: np.ndarray
    C: np.ndarray
    G: np.ndarray
    p: np.ndarray
    Cdq: np.ndarray
    CTdq: np.ndarray
    friction: np.ndarray
    potential: np.ndarray

    def __len__(self) -> int:
        return len(self.G)

    def at(self, k: int, q: np.ndarray, dq: np.ndarray) -> NominalTerms:
        """Sample ``k`` as `NominalTerms` (for online replay of a recording)."""
        return NominalTerms(
            q=q,
            dq=dq,
            M=self.M[k],
            C=self.C[k],
            G=self.G[k],
            p=self.p[k],
            Cdq=self.Cdq[k],
            CTdq=self.CTdq[k],
            friction=self.friction[k],
            potential=float(self.potential[k]),
        )


@dataclass(frozen=True)
class ToolInertia:
    """A rigid tool at the flange that the nominal model knows (e.g. a gripper), in the flange body's frame.

    Attributes:
        mass: kg.
        com: centre of mass, m (flange frame).
        inertia: rotational inertia about the centre of mass, kg m^2 (3 x 3, flange frame axes).
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def __post_init__(self) -> None:
        com, inertia = np.asarray(self.com, dtype=float), np.asarray(self.inertia, dtype=float)
        if not (np.isfinite(self.mass) and self.mass >= 0):
            raise ValueError(f"tool mass must be a non-negative number of kg, got {self.mass!r}")
        if com.shape != (3,) or not np.all(np.isfinite(com)):
            raise ValueError(f"tool com must be 3 finite numbers (m), got {self.com!r}")
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
            raise ValueError(f"tool inertia must be a finite 3 x 3 matrix (kg m^2), got {inertia.shape}")
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "inertia", 0.5 * (inertia + inertia.T))


def mjcf_gravity(path: str | Path) -> np.ndarray:
    """The gravity vector of an MJCF file's ``<option gravity>``, m/s^2 (world frame; MuJoCo's default
    (0, 0, -9.81) where the file sets none), read with MuJoCo's parser (includes resolved, no compiling)."""
    import mujoco

    return np.array(mujoco.MjSpec.from_file(str(path)).option.gravity, dtype=float)


class PassiveElements(NamedTuple):
    """The configuration-dependent passive forces of an MJCF file that the nominal model puts into G (see
    the module), from MuJoCo's compile of the file (`mjcf_passive`).

    Attributes:
        stiffness: (n,) linear joint stiffness k, N m/rad, in ``robot.joint_names`` order.
        spring_ref: (n,) spring rest angle q_spring, rad (MuJoCo's ``qpos_spring``, from ``springref``).
        body_joint: (b,) for each body the joints move, the robot joint whose link carries it.
        body_mass: (b,) kg.
        body_gravcomp: (b,) the share of the body's weight MuJoCo compensates (``gravcomp``).
        body_com: (b, 3) the body's centre of mass at q = 0, m (world frame).
    """

    stiffness: np.ndarray
    spring_ref: np.ndarray
    body_joint: tuple[str, ...]
    body_mass: np.ndarray
    body_gravcomp: np.ndarray
    body_com: np.ndarray


def mjcf_passive(robot: Robot) -> PassiveElements:
    """Joint springs and body gravity compensation of ``robot``'s MJCF, read from MuJoCo's compile of it
    (defaults, ``<include>``s and ``springdamper`` resolved), with the robot's armature written in as the
    plant's scene does (``springdamper`` derives the stiffness from the joint inertia)."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(robot.mjcf_path))
    for name, armature in zip(robot.joint_names, robot.armature, strict=True):
        spec.joint(name).armature = float(armature)
    model = spec.compile()
    joints = [model.joint(name).id for name in robot.joint_names]
    data = mujoco.MjData(model)
    data.qpos[:] = 0.0
    mujoco.mj_kinematics(model, data)
    moving = [b for b in range(1, model.nbody) if model.body_weldid[b] != 0]
    carrier = []
    for b in moving:
        owner = b
        while model.body_jntnum[owner] == 0:  # a body without a joint rides on its parent's
            owner = model.body_parentid[owner]
        carrier.append(model.joint(model.body_jntadr[owner] + model.body_jntnum[owner] - 1).name)
    return PassiveElements(
        stiffness=np.array(model.jnt_stiffness[joints], dtype=float),
        spring_ref=np.array(model.qpos_spring[model.jnt_qposadr[joints]], dtype=float),
        body_joint=tuple(carrier),
        body_mass=np.array(model.body_mass[moving], dtype=float),
        body_gravcomp=np.array(model.body_gravcomp[moving], dtype=float),
        body_com=np.array(data.xipos[moving], dtype=float).reshape(len(moving), 3),
    )


def _compensated_gravity_model(model, passive: PassiveElements):
    """A copy of Pinocchio ``model`` whose links weigh what the joints carry: each link that carries a body
    with ``gravcomp`` gets the mass sum_b (1 - gravcomp_b) m_b and its centre of mass (from MuJoCo's bodies;
    no rotational inertia, which gravity does not see). Used for G and the potential only."""
    import pinocchio as pin

    gravity_model = pin.Model(model)
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))  # MuJoCo's q = 0, where body_com was taken
    for name in sorted({j for j, g in zip(passive.body_joint, passive.body_gravcomp, strict=True) if g}):
        joint = model.getJointId(name)
        mass, moment = 0.0, np.zeros(3)
        for j, m, g, com in zip(
            passive.body_joint, passive.body_mass, passive.body_gravcomp, passive.body_com, strict=True
        ):
            if j == name:
                mass += (1.0 - g) * m
                moment += (1.0 - g) * m * data.oMi[joint].actInv(com)
        lever = moment / mass if mass else np.zeros(3)
        gravity_model.inertias[joint] = pin.Inertia(mass, lever, np.zeros((3, 3)))
    return gravity_model


class NominalModel:
    """Pinocchio model of a catalogue `Robot` with its catalogue parameters.

    Pinocchio keeps model (constant) and data (workspace) apart; one `NominalModel` owns one data object
    and is not thread-safe. Joint order follows ``robot.joint_names``. ``tool``, if given, is a rigid body
    the model carries at ``robot.flange_body`` (a gripper the integrator has configured), added to the
    inertia of the last joint's link.

    Args:
        robot: the arm; its ``armature``, ``damping`` and ``frictionloss`` override the MJCF's values.
        tool: a rigid tool at the flange that the model knows, or None.
        armature: include the rotor inertia ``robot.armature`` in M (default: a motor-side torque, what
            the plant's actuator applies); False for a link-side torque sensor, which does not see it.

    Gravity is the MJCF's ``<option gravity>`` (`mjcf_gravity`), written into Pinocchio's
    ``model.gravity``; for the default (0, 0, -9.81) this equals Pinocchio's own value bit for bit. Joint
    springs (``stiffness``, ``spring_ref``) and body ``gravcomp`` (`mjcf_passive`) enter G and the
    potential (see the module): ``gravity_model`` is the model G is computed on, ``model`` itself unless a
    body has ``gravcomp``.
    """

    def __init__(self, robot: Robot, tool: ToolInertia | None = None, *, armature: bool = True) -> None:
        import pinocchio as pin

        self.robot = robot
        self.model = pin.buildModelFromMJCF(str(robot.mjcf_path))
        names = tuple(self.model.names[i] for i in range(1, self.model.njoints))
        if names != robot.joint_names or self.model.nv != robot.dof:
            raise ValueError(
                f"robot {robot.name!r}: Pinocchio reads joints {names} from {robot.mjcf_path}, "
                f"expected {robot.joint_names}"
            )
        # Pinocchio's MJCF parser ignores <option gravity>; MuJoCo's parser reads it
        self.model.gravity = pin.Motion(mjcf_gravity(robot.mjcf_path), np.zeros(3))
        passive = mjcf_passive(robot)
        self.stiffness, self.spring_ref = passive.stiffness, passive.spring_ref
        self._sprung = bool(np.any(self.stiffness))
        compensated = bool(np.any(passive.body_gravcomp))
        self.gravity_model = _compensated_gravity_model(self.model, passive) if compensated else self.model
        self.armature = robot.armature.copy() if armature else np.zeros(robot.dof)
        self.model.armature = self.armature.copy()
        self.model.damping = robot.damping.copy()
        self.model.friction = robot.frictionloss.copy()
        self.tool = tool
        if tool is not None:
            frame = self.model.frames[self.model.getFrameId(robot.flange_body)]
            inertia = pin.Inertia(tool.mass, tool.com, tool.inertia)
            self.model.inertias[frame.parentJoint] += frame.placement.act(inertia)
            if compensated:  # the tool's weight is carried by the joints
                self.gravity_model.inertias[frame.parentJoint] += frame.placement.act(inertia)
        self.data = self.model.createData()
        self.damping = robot.damping.copy()
        self.coulomb = robot.frictionloss.copy()
        self._frictionless = not (np.any(self.damping) or np.any(self.coulomb))
        self._lower = np.tril_indices(robot.dof, -1)

    @property
    def dof(self) -> int:
        return self.robot.dof

    def friction(self, dq: np.ndarray) -> np.ndarray:
        """Nominal friction tau_f(q') = D q' + F_c tanh(q' / v_eps), N m."""
        if self._frictionless:
            return np.zeros_like(dq, dtype=float)
        return self.damping * dq + coulomb_friction(self.coulomb, dq)

    def spring_torque(self, q: np.ndarray) -> np.ndarray:
        """K (q - q_spring), N m: the torque the joints hold against the joint springs (MuJoCo's passive
        torque is its negative); zero for an arm without springs."""
        return self.stiffness * (np.asarray(q, dtype=float) - self.spring_ref)

    def spring_energy(self, q: np.ndarray) -> np.ndarray | float:
        """1/2 (q - q_spring)^T K (q - q_spring), J, for one q (n,) or each row of q (T x n)."""
        stretch = np.asarray(q, dtype=float) - self.spring_ref
        return 0.5 * np.sum(self.stiffness * stretch * stretch, axis=-1)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q), N m: gravity (with the gravity compensation) plus the joint springs (see the module)."""
        import pinocchio as pin

        q = np.ascontiguousarray(q, dtype=float)
        G = pin.computeGeneralizedGravity(self.gravity_model, self.data, q)
        return G + self.spring_torque(q) if self._sprung else G

    def _symmetric(self, M: np.ndarray) -> np.ndarray:
        M = np.array(M)
        M[self._lower] = M.T[self._lower]  # CRBA fills the upper triangle only
        return M

    def terms(self, q: np.ndarray, dq: np.ndarray) -> NominalTerms:
        """All nominal terms at (q, q'): CRBA for M, ``computeCoriolisMatrix`` for C, gravity for G."""
        pin = _pin if _pin is not None else _pinocchio()
        model, data = self.model, self.data
        if not (type(q) is np.ndarray and q.dtype == np.float64 and q.flags.c_contiguous):
            q = np.ascontiguousarray(q, dtype=float)
        if not (type(dq) is np.ndarray and dq.dtype == np.float64 and dq.flags.c_contiguous):
            dq = np.ascontiguousarray(dq, dtype=float)
        n = len(dq)
        M, p, Cdq, CTdq, friction = np.empty((n, n)), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        upper = pin.crba(model, data, q)  # upper triangle only; Pinocchio returns new arrays
        C = pin.computeCoriolisMatrix(model, data, q, dq)
        # computeCoriolisMatrix leaves the forward kinematics of q in data: the potential energy from there
        gravity_model = self.gravity_model
        potential = pin.computePotentialEnergy(gravity_model, data)
        G = pin.computeGeneralizedGravity(gravity_model, data, q)
        if self._sprung:
            G = G + self.spring_torque(q)
            potential += float(self.spring_energy(q))
        nominal_products(
            upper, C, dq, self.damping, self.coulomb, COULOMB_VELOCITY, M, p, Cdq, CTdq, friction
        )
        return NominalTerms(q, dq, M, C, G, p, Cdq, CTdq, friction, potential)

    def terms_batch(self, q: np.ndarray, dq: np.ndarray) -> TermsBatch:
        """`terms` for every row of ``q`` and ``dq`` (T x n), computed once for all detectors.

        Rows that are not finite (sensor faults) get NaN terms; detectors treat those samples as faults.
        """
        q, dq = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
        T, n = q.shape
        M, C = np.full((T, n, n), np.nan), np.full((T, n, n), np.nan)
        G, potential = np.full((T, n), np.nan), np.full(T, np.nan)
        import pinocchio as pin

        model, data, gravity_model = self.model, self.data, self.gravity_model
        finite = np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(dq), axis=1)
        for k in np.flatnonzero(finite):
            M[k] = pin.crba(model, data, q[k])
            C[k] = pin.computeCoriolisMatrix(model, data, q[k], dq[k])
            G[k] = pin.computeGeneralizedGravity(gravity_model, data, q[k])
            potential[k] = pin.computePotentialEnergy(gravity_model, data, q[k])
        if self._sprung:  # rows left NaN stay NaN
            G += self.spring_torque(q)
            potential += self.spring_energy(q)
        M = np.triu(M) + np.transpose(np.triu(M, 1), (0, 2, 1))
        return TermsBatch(
            M=M,
            C=C,
            G=G,
            p=np.einsum("tij,tj->ti", M, dq),
            Cdq=np.einsum("tij,tj->ti", C, dq),
            CTdq=np.einsum("tji,tj->ti", C, dq),
            friction=self.friction(dq),
            potential=potential,
        )

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """tau = M q'' + C q' + G + tau_f (RNEA plus nominal friction), N m; G with the gravity compensation
        and the joint springs (see the module)."""
        import pinocchio as pin

        q = np.ascontiguousarray(q, dtype=float)
        tau = np.array(pin.rnea(self.model, self.data, q, np.asarray(dq, float), ddq))
        if self.gravity_model is not self.model:  # RNEA's gravity is the full weight's
            tau += pin.computeGeneralizedGravity(self.gravity_model, self.data, q)
            tau -= pin.computeGeneralizedGravity(self.model, self.data, q)
        if self._sprung:
            tau += self.spring_torque(q)
        return tau + self.friction(np.asarray(dq, float))

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q), symmetric."""
        import pinocchio as pin

        return self._symmetric(pin.crba(self.model, self.data, np.asarray(q, float)))
