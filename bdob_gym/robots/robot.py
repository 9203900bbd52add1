"""The `Robot` description: what bdob-gym knows about an arm before any simulation runs.

A `Robot` is the catalogue entry (the *nominal* arm): its MJCF file, joint names, limits and home pose.
Both the true plant (MuJoCo, `bdob_gym.simulation.plant`) and the nominal model (Pinocchio,
`bdob_gym.nominal`) are built from the same file, so that the only difference between them is the stated
model error.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Robot:
    """A serial arm with revolute joints and joint-torque actuators.

    Attributes:
        name: catalogue name, e.g. ``"keti7"``.
        mjcf_path: MJCF file holding the arm (kinematics, inertias, torque actuators).
        joint_names: the arm's hinge joints, base to flange.
        actuator_names: the torque actuator (MuJoCo ``motor``, gear 1) driving each joint, same order.
        flange_body: body at the tool flange, where a payload attaches.
        home: home configuration, rad.
        q_min, q_max: joint position limits, rad.
        tau_max: symmetric joint torque limits, N m.
        dq_max: joint speed limits, rad/s (datasheet values, or a stated default).
        armature: reflected rotor inertia per joint, kg m^2 (part of M in MuJoCo and Pinocchio).
        damping: viscous joint friction, N m s/rad.
        frictionloss: Coulomb joint friction, N m.
        description: where the model comes from.

    ``armature``, ``damping`` and ``frictionloss`` are the catalogue values: they override the MJCF file in
    both the plant and the nominal model, so that the two are built from one description.
    """

    name: str
    mjcf_path: Path
    joint_names: tuple[str, ...]
    actuator_names: tuple[str, ...]
    flange_body: str
    home: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    tau_max: np.ndarray
    dq_max: np.ndarray
    armature: np.ndarray
    damping: np.ndarray
    frictionloss: np.ndarray
    description: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        if n == 0:
            raise ValueError(f"robot {self.name!r}: joint_names is empty")
        if len(self.actuator_names) != n:
            raise ValueError(
                f"robot {self.name!r}: actuator_names has {len(self.actuator_names)} entries, expected {n}"
            )
        for attr in ("home", "q_min", "q_max", "tau_max", "dq_max", "armature", "damping", "frictionloss"):
            value = np.asarray(getattr(self, attr), dtype=float)
            if value.shape != (n,):
                raise ValueError(f"robot {self.name!r}: {attr} has shape {value.shape}, expected ({n},)")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"robot {self.name!r}: {attr} must be finite, got {value}")
            value.setflags(write=False)
            object.__setattr__(self, attr, value)
        if np.any(self.tau_max <= 0):
            raise ValueError(f"robot {self.name!r}: tau_max must be positive, got {self.tau_max}")
        if np.any(self.dq_max <= 0):
            raise ValueError(f"robot {self.name!r}: dq_max must be positive, got {self.dq_max}")
        for attr in ("armature", "damping", "frictionloss"):
            if np.any(getattr(self, attr) < 0):
                raise ValueError(
                    f"robot {self.name!r}: {attr} must be non-negative, got {getattr(self, attr)}"
                )
        if np.any(self.q_min >= self.q_max):
            raise ValueError(f"robot {self.name!r}: q_min must be below q_max")
        if np.any(self.home < self.q_min) or np.any(self.home > self.q_max):
            raise ValueError(f"robot {self.name!r}: home {self.home} lies outside the joint limits")
        object.__setattr__(self, "mjcf_path", Path(self.mjcf_path))

    @property
    def dof(self) -> int:
        """Number of joints n."""
        return len(self.joint_names)


def is_below(model, body: int, ancestor: int) -> bool:
    """Whether MuJoCo body ``body`` is ``ancestor`` or lies in its subtree."""
    while body > 0:
        if body == ancestor:
            return True
        body = model.body_parentid[body]
    return ancestor == 0
