"""Which actuator drives each joint of an arm, found by its joint (never by its name), and whether it is a
torque motor that bdob-gym can command.

A joint is driven when exactly one actuator acts on it through a joint transmission, and that actuator is
a plain torque motor: joint torque = ``scale * ctrl`` with ``scale = gear[0] * gainprm[0]`` (MuJoCo's
``<motor>``, or a ``<general>`` with fixed gain, no bias, no activation dynamics, no delay, no actuator
armature or damping), ``scale`` finite and nonzero, and a torque limit: the tightest of the control range
(times ``scale``), the actuator's force range (times ``gear``) and the joint's ``actuatorfrcrange``. The
limit bdob-gym uses is symmetric: ``tau_max = min(-low, high)``, so the range must hold both signs, and
at most `TAU_MAX_BOUND` (a ``ctrlrange`` of 1e30 is a missing limit, not a motor).

An arm that fails is refused at load (`bdob_gym.robots.from_mjcf`) and when its scene is built
(`bdob_gym.robots.scene.build_scene`), with one line naming the joint, instead of being simulated with
an actuator that never receives the torque the controller commands.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # MuJoCo is imported on first use: ``import bdob_gym`` stays light
    import mujoco


TAU_MAX_BOUND = 1e6
"""Largest joint torque limit accepted, N m. The base axes of the heaviest industrial arms (2.3 t payload)
stay below about 1e5 N m. MuJoCo takes a control above 1e10 for a diverged one and applies no actuator
force at all (measured: a command of 2e10 N m reaches the joints as 0, on every joint)."""


@dataclass(frozen=True)
class JointMotor:
    """The torque motor of one joint in a compiled model.

    Attributes:
        joint: the joint's name.
        actuator_id: the actuator's index in the model (``ctrl`` entry).
        name: the actuator's name, ``""`` for an unnamed one.
        scale: joint torque per unit of ``ctrl``, N m (``gear[0] * gainprm[0]``; 1 when ``ctrl`` is the
            torque).
        tau_max: the symmetric torque limit at the joint, N m.
    """

    joint: str
    actuator_id: int
    name: str
    scale: float
    tau_max: float

    @property
    def canonical(self) -> bool:
        """Whether ``ctrl`` is the joint torque itself (``scale`` 1)."""
        return self.scale == 1.0


def _plain_torque_problem(model: mujoco.MjModel, a: int) -> str | None:
    """Why actuator ``a`` is not a plain torque motor, or None."""
    import mujoco

    if int(model.actuator_biastype[a]) != int(mujoco.mjtBias.mjBIAS_NONE):
        return "has a bias (a position or velocity servo), not a torque <motor>"
    if int(model.actuator_gaintype[a]) != int(mujoco.mjtGain.mjGAIN_FIXED):
        return "has a non-constant gain, not a torque <motor>"
    if int(model.actuator_dyntype[a]) != int(mujoco.mjtDyn.mjDYN_NONE):
        return "has activation dynamics, not a torque <motor>"
    for attr, what in (("actuator_delay", "a delay"), ("actuator_armature", "armature")):
        values = getattr(model, attr, None)  # fields of recent MuJoCo releases
        if values is not None and np.any(np.asarray(values[a]) != 0):
            return f"has {what}, which the nominal model cannot see"
    damping = getattr(model, "actuator_damping", None)
    if damping is not None and np.any(np.asarray(damping[a]) != 0):
        return "has damping, which the nominal model cannot see (put it on the joint instead)"
    return None


def _torque_range(model: mujoco.MjModel, a: int, j: int, scale: float) -> tuple[float, float, str] | None:
    """The joint torque range that actuator ``a`` on joint ``j`` can apply, N m, and the attribute that
    sets its tighter end, or None without a limit."""
    gear = float(model.actuator_gear[a, 0])
    candidates = []
    if model.actuator_ctrllimited[a]:
        candidates.append(("its ctrlrange", scale * model.actuator_ctrlrange[a]))
    if model.actuator_forcelimited[a]:
        candidates.append(("its forcerange", gear * model.actuator_forcerange[a]))
    if model.jnt_actfrclimited[j]:
        candidates.append(("the joint's actuatorfrcrange", np.asarray(model.jnt_actfrcrange[j])))
    if not candidates:
        return None
    low, high, source, tightest = -math.inf, math.inf, "", math.inf
    for what, bounds in candidates:
        lo, hi = sorted(float(b) for b in bounds)
        low, high = max(low, lo), min(high, hi)
        if min(-lo, hi) < tightest:
            source, tightest = what, min(-lo, hi)
    return low, high, source


def joint_motors(model: mujoco.MjModel, joints: Sequence[int], source: object = "") -> tuple[JointMotor, ...]:
    """The torque motor of each joint in ``joints`` (ids in ``model``), in the same order.

    Raises ValueError, in one line naming the joint (after ``source``, e.g. the MJCF file, if given), when a
    joint has no actuator or several, or its actuator is not a usable torque motor (see the module)."""
    import mujoco

    where = f"{source}: " if source else ""
    # ints: on MuJoCo 4 a numpy integer is never `in` a tuple of enum members
    # (bdob_gym.simulation.mujoco_versions)
    transmissions = (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT))
    motors = []
    for j in joints:
        joint = model.joint(j).name or f"#{j}"
        found = [
            a
            for a in range(model.nu)
            if int(model.actuator_trntype[a]) in transmissions and model.actuator_trnid[a, 0] == j
        ]
        if not found:
            raise ValueError(
                f"{where}joint {joint!r} needs exactly one torque actuator and has none: "
                f'add <motor joint="{joint}" ctrlrange="-tau_max tau_max"/>'
            )
        if len(found) > 1:
            listed = ", ".join(
                repr(model.actuator(a).name) if model.actuator(a).name else f"#{a}" for a in found
            )
            raise ValueError(
                f"{where}joint {joint!r} needs exactly one torque actuator and has {len(found)} ({listed})"
            )
        a = found[0]
        name = model.actuator(a).name
        label = f"{where}joint {joint!r}: its actuator{f' {name!r}' if name else ''}"
        problem = _plain_torque_problem(model, a)
        if problem:
            raise ValueError(f"{label} {problem}")
        scale = float(model.actuator_gear[a, 0] * model.actuator_gainprm[a, 0])
        if not math.isfinite(scale) or scale == 0.0:
            gear, gain = model.actuator_gear[a, 0], model.actuator_gainprm[a, 0]
            raise ValueError(
                f"{label} has gear {gear:g} (times gain {gain:g}) = {scale:g}: no torque reaches the joint; "
                "use gear 1 to command N m"
            )
        bounds = _torque_range(model, a, j, scale)
        if bounds is None:
            raise ValueError(f"{label} has no torque limit: give it a ctrlrange (N m at gear 1)")
        tau_max = min(-bounds[0], bounds[1])
        if not (math.isfinite(tau_max) and tau_max > 0):
            raise ValueError(
                f"{label} can apply joint torques in [{bounds[0]:g}, {bounds[1]:g}] N m only; "
                "a range around 0 (-tau_max to tau_max) is needed"
            )
        if tau_max > TAU_MAX_BOUND:
            raise ValueError(
                f"{label} limits the torque to {tau_max:g} N m ({bounds[2]}), beyond the {TAU_MAX_BOUND:g} "
                "N m of any arm's joint (MuJoCo drops every control once one passes 1e10): give the motor's "
                "torque limit"
            )
        motors.append(JointMotor(joint=joint, actuator_id=a, name=name, scale=scale, tau_max=tau_max))
    return tuple(motors)


def in_joint_order(motors: Sequence[JointMotor]) -> bool:
    """Whether the motors occupy consecutive ``ctrl`` entries in joint order (what `bdob_gym.simulation.plant`
    needs to write every joint's torque in one slice)."""
    ids = [m.actuator_id for m in motors]
    return ids == list(range(ids[0], ids[0] + len(ids)))
