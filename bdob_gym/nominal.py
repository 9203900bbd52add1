"""The nominal dynamic model: what the controller and the detectors believe about the arm (Pinocchio).

Built from the robot's catalogue MJCF, so it holds the catalogue values and none of the model error that
`bdob_gym.model_error` applies to the plant. Equation (docs/design.md):

    M(q) q'' + C(q, q') q' + G(q) + tau_f(q') = tau_J + tau_ext

with the catalogue armature in M and the nominal friction ``tau_f(q') = D q' + F_c tanh(q' / v_eps)`` from
the catalogue ``damping`` and ``frictionloss`` (the smooth Coulomb law the plant applies too).

`NominalModel.terms` computes, once per control step, every term a detector needs (M, C, G, the
generalized momentum p = M q' and C^T q'), so that several detectors share one evaluation.

Gravity is the MJCF's ``<option gravity="...">`` (MuJoCo's default (0, 0, -9.81) m/s^2 where the file sets
none), read with MuJoCo's parser, because Pinocchio's MJCF parser ignores that option and always uses
(0, 0, -9.81). ``armature=False`` leaves the rotor inertia out of M (the model a link-side joint torque
sensor sees: it measures the torque after the gear, which does not accelerate the rotor).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from bdob_gym.plant_kernels import nominal_products
from bdob_gym.robots.robot import Robot

COULOMB_VELOCITY = 0.05
"""v_eps (rad/s) of the smooth Coulomb friction F_c tanh(q' / v_eps), shared by plant and nominal model.

0.05 rad/s (about 3 deg/s) is the width of the Stribeck zone of identified harmonic-drive friction models;
it is also resolved by 1 kHz samples, so that a momentum observer with the exact model stays below
1e-6 N m (a narrower zone puts its curvature beyond what 1 ms samples can integrate)."""


_pin = None


def _pinocchio():
    """Pinocchio, imported on first use (``import bdob_gym`` stays light) and kept for the hot path."""
    global _pin
    import pinocchio

    _pin = pinocchio
    return pinocchio


def coulomb_friction(coulomb: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Smooth Coulomb friction torque F_c tanh(q' / v_eps), N m."""
    return coulomb * np.tanh(dq / COULOMB_VELOCITY)


class NominalTerms(NamedTuple):
    """Nominal-model terms at one sample (q, q'), all in SI units (N m, kg m^2, N m s).

    Attributes:
        q, dq: the state they were evaluated at.
        M: joint-space inertia matrix M(q), symmetric, armature included (unless ``armature=False``).
        C: Coriolis matrix C(q, q') with M' - 2C skew-symmetric (Pinocchio ``computeCoriolisMatrix``).
        G: generalized gravity G(q).
        p: generalized momentum M(q) q'.
        Cdq: C(q, q') q'.
        CTdq: C(q, q')^T q' (the momentum observer's term, De Luca & Mattone 2005).
        friction: nominal friction torque tau_f(q').
        potential: gravitational potential energy U_g(q), J (the energy observer's term).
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
    ``model.gravity``; for the default (0, 0, -9.81) this equals Pinocchio's own value bit for bit.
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
        self.armature = robot.armature.copy() if armature else np.zeros(robot.dof)
        self.model.armature = self.armature.copy()
        self.model.damping = robot.damping.copy()
        self.model.friction = robot.frictionloss.copy()
        self.tool = tool
        if tool is not None:
            frame = self.model.frames[self.model.getFrameId(robot.flange_body)]
            inertia = pin.Inertia(tool.mass, tool.com, tool.inertia)
            self.model.inertias[frame.parentJoint] += frame.placement.act(inertia)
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
        potential = pin.computePotentialEnergy(model, data)
        G = pin.computeGeneralizedGravity(model, data, q)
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

        model, data = self.model, self.data
        finite = np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(dq), axis=1)
        for k in np.flatnonzero(finite):
            M[k] = pin.crba(model, data, q[k])
            C[k] = pin.computeCoriolisMatrix(model, data, q[k], dq[k])
            G[k] = pin.computeGeneralizedGravity(model, data, q[k])
            potential[k] = pin.computePotentialEnergy(model, data, q[k])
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
        """tau = M q'' + C q' + G + tau_f (RNEA plus nominal friction), N m."""
        import pinocchio as pin

        tau = pin.rnea(self.model, self.data, np.asarray(q, float), np.asarray(dq, float), ddq)
        return np.array(tau) + self.friction(np.asarray(dq, float))

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q), symmetric."""
        import pinocchio as pin

        return self._symmetric(pin.crba(self.model, self.data, np.asarray(q, float)))
