"""Physics in an MJCF file that the nominal model cannot see, refused when the file loads
(`bdob_gym.robots.from_mjcf`, so `resolve`, ``--robot``, suite files and the environments), in one line
naming the element.

The nominal model (`bdob_gym.nominal`) is

    M(q) q'' + C(q, q') q' + G(q) + D q' + F_c tanh(q' / v_eps) = tau_J + tau_ext

with gravity from ``<option gravity>``, the armature in M, the joint ``damping`` and ``frictionloss`` as D
and F_c, and in G the two passive forces a real arm can have: a linear joint spring (``stiffness`` and
``springref``) and a body's ``gravcomp`` (gravity compensation). Any other force MuJoCo applies reads, on
the exact model, as an external torque without a contact (before springs were modelled, a 50 N m/rad
joint spring on planar2 made the exact-model momentum observer read 150 N m, and the benchmark's
thresholds rose from about 2 N m to 187-302 N m). `refuse_unmodelled` refuses, from the compiled model (so
an ``<include>``d file that sets one is refused as well):

- MuJoCo's nonlinear joint stiffness and damping terms;
- a tendon with ``stiffness``, ``damping``, ``frictionloss``, ``armature`` or a ``range`` (a tendon
  without them applies no force and is accepted);
- an active ``<equality>`` constraint (an inactive one is accepted: bdob-gym never activates it);
- a joint's ``actuatorgravcomp`` where a body it moves has ``gravcomp`` (the compensation then passes
  through the actuator and is clamped with its force, which the nominal model does not model);
- ``<option density>`` or ``viscosity`` (fluid forces);
- a joint ``range`` whose lower end is not below its upper one, which MuJoCo (with the default
  ``limited="auto"``) compiles as an unlimited joint.

A torque limit beyond any arm's (a ``ctrlrange`` of 1e30) is refused with the actuators
(`bdob_gym.robots.actuators`). Then `verify_dynamics` compares MuJoCo's inverse dynamics (``mj_inverse``,
which subtracts every passive force: the springs and the gravity compensation too), mass matrix and
gravity with Pinocchio's at `LOAD_STATES` random states, the comparison ``check-robot`` makes
(`bdob_gym.robot_check`), and refuses a file where they disagree, naming the joint: it catches what the
list above misses (a disabled gravity flag, a parser difference). It takes 10-30 ms per file (measured on
the catalogue arms) once MuJoCo, Pinocchio and numba are imported; the first load of a process imports
them (about 0.45 s), as any simulation or detector does anyway.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from bdob_gym.robots.robot import Robot, is_below

if TYPE_CHECKING:  # MuJoCo and Pinocchio are imported on first use: ``import bdob_gym`` stays light
    import mujoco

    from bdob_gym.nominal import NominalModel
    from bdob_gym.simulation.plant import Plant

INVERSE_DYNAMICS_TOL = 1e-6
"""Largest Pinocchio-MuJoCo difference, per unit of the largest value compared (plus 1): N m for torques,
kg m^2 for M. Agreeing models differ by rounding (about 1e-13); a wrong inertia or axis by far more."""
LOAD_STATES = 3
"""Random states of the comparison at load (``check-robot`` uses 20): a spring, a constraint or a fluid
force shows at any state, and three keep the load within milliseconds."""

_NOT_MODELLED = "which the nominal model (Pinocchio) does not model, so the detectors would read its"


def random_states(robot: Robot, rng: np.random.Generator, count: int) -> Iterator[tuple[np.ndarray, ...]]:
    """``count`` states (q, q', q''), each of shape (n,), inside the joint limits (unlimited joints: within
    +-pi of home); speeds up to the speed limits, accelerations up to 5 rad/s^2."""
    low = np.maximum(robot.q_min, robot.home - np.pi)
    high = np.minimum(robot.q_max, robot.home + np.pi)
    for _ in range(count):
        q = low + (high - low) * rng.uniform(0.05, 0.95, robot.dof)
        yield q, rng.uniform(-1, 1, robot.dof) * robot.dq_max, rng.uniform(-5, 5, robot.dof)


COMPARISONS = {
    "tau": ("inverse dynamics tau = M q'' + C q' + G + friction", "N m"),
    "M": ("mass matrix M(q)", "kg m^2"),
    "G": ("gravity G(q)", "N m"),
}
"""What `differences` compares: key -> (what, unit)."""


def differences(
    plant: Plant, nominal: NominalModel, states: int, seed: int
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Pinocchio against MuJoCo at ``states`` random states (`random_states`, seeded with ``seed``), for
    each key of `COMPARISONS`: ``(difference, scale)``, where ``difference`` (states x n) is
    |Pinocchio - MuJoCo| per joint (for M the largest of the joint's row) and ``scale`` (states,) the
    largest |MuJoCo| value at that state.

    MuJoCo's side is ``mj_inverse`` on the plant (everything MuJoCo applies: passive forces and
    constraints included) plus the plant's explicit Coulomb friction; Pinocchio's is the nominal model's
    RNEA plus its friction, and G its RNEA at rest (the value ``computeGeneralizedGravity`` gives, without
    `NominalModel.terms`, whose first call compiles numba kernels for about a second)."""
    import mujoco

    from bdob_gym.friction import coulomb_friction
    from bdob_gym.simulation.mujoco_versions import full_inertia

    robot, model, data, dofs = plant.robot, plant.model, plant.data, plant.scene.dof_adr
    full = np.zeros((model.nv, model.nv))
    zero = np.zeros(robot.dof)
    out = {key: (np.zeros((states, robot.dof)), np.zeros(states)) for key in COMPARISONS}
    for k, (q, dq, ddq) in enumerate(random_states(robot, np.random.default_rng(seed), states)):
        plant.reset(q, dq)
        data.qacc[:] = 0.0
        data.qacc[dofs] = ddq
        mujoco.mj_inverse(model, data)
        tau_mj = data.qfrc_inverse[dofs] + coulomb_friction(plant.coulomb, dq)
        full_inertia(model, data, full)
        M_mj = full[np.ix_(dofs, dofs)]
        plant.reset(q)
        data.qacc[:] = 0.0
        mujoco.mj_inverse(model, data)
        G_mj = data.qfrc_inverse[dofs].copy()
        nominal_values = {
            "tau": nominal.inverse_dynamics(q, dq, ddq),
            "M": nominal.mass_matrix(q),
            "G": nominal.inverse_dynamics(q, zero, zero),
        }
        for key, mj in (("tau", tau_mj), ("M", M_mj), ("G", G_mj)):
            diff = np.abs(nominal_values[key] - mj)
            out[key][0][k] = diff.max(axis=1) if diff.ndim == 2 else diff
            out[key][1][k] = np.max(np.abs(mj))
    return out


def verify_dynamics(robot: Robot, *, states: int = LOAD_STATES, seed: int = 0, source: object = "") -> None:
    """Refuse ``robot`` when Pinocchio and MuJoCo disagree at ``states`` random states beyond
    ``INVERSE_DYNAMICS_TOL * (1 + largest value)``: ValueError in one line naming the joint (after
    ``source``, e.g. the MJCF file, if given)."""
    from bdob_gym.nominal import NominalModel
    from bdob_gym.robots.scene import build_scene
    from bdob_gym.simulation.plant import Plant

    where = f"{source}: " if source else ""
    plant = Plant(build_scene(robot, n_body_slots=0))
    try:
        nominal = NominalModel(robot)
    except RuntimeError as exc:  # Pinocchio's parser (a C++ exception)
        raise ValueError(f"{where}Pinocchio cannot read the file: {' '.join(str(exc).split())}") from exc
    for key, (difference, scale) in differences(plant, nominal, states, seed).items():
        limit = INVERSE_DYNAMICS_TOL * (1.0 + float(np.max(scale)))
        worst = float(np.max(difference))
        if worst > limit:
            joint = robot.joint_names[int(np.argmax(np.max(difference, axis=0)))]
            what, unit = COMPARISONS[key]
            raise ValueError(
                f"{where}joint {joint!r}: MuJoCo's {what} differs from the nominal model's (Pinocchio) "
                f"by {worst:.3g} {unit} at {states} random states (tolerance {limit:.2g} {unit}): the file "
                "holds physics the nominal model cannot see"
            )


def refuse_unmodelled(model: mujoco.MjModel, source: str | Path = "") -> None:
    """Refuse physics in compiled ``model`` that the nominal model does not model (see the module):
    ValueError in one line naming the element, its attribute and why (after ``source``, if given)."""
    problem = next(_problems(model), None)
    if problem is not None:
        raise ValueError(f"{source}: {problem}" if source else problem)


def _name(model: mujoco.MjModel, kind: str, i: int) -> str:
    name = getattr(model, kind)(i).name
    return repr(name) if name else f"#{i}"


def _poly(model: mujoco.MjModel, field: str, i: int) -> bool:
    """Whether element ``i`` has a nonlinear term in ``field`` (stiffnesspoly, dampingpoly); MuJoCo 3.3.7
    has no such fields (and no such terms)."""
    values = getattr(model, field, None)
    return values is not None and bool(np.any(values[i]))


def _problems(model: mujoco.MjModel) -> Iterator[str]:
    """Each unmodelled element, in one line (joints first, then tendons, equalities, options)."""
    import mujoco

    for j in range(model.njnt):
        joint = f"joint {_name(model, 'joint', j)}"
        low, high = (float(v) for v in model.jnt_range[j])
        if not model.jnt_limited[j] and low >= high and (low, high) != (0.0, 0.0):
            yield (
                f"{joint} has range {low:g} {high:g} rad (its lower end not below its upper one), which "
                f'MuJoCo compiles as an unlimited joint: write range="{high:g} {low:g}", or remove it for '
                "an unlimited joint"
            )
        if model.jnt_actgravcomp[j] and any(
            model.body_gravcomp[b] for b in range(1, model.nbody) if is_below(model, b, model.jnt_bodyid[j])
        ):
            yield (
                f'{joint} has actuatorgravcomp="true" (the gravity compensation of the bodies it moves '
                f"passes through its actuator, clamped with its force), {_NOT_MODELLED} clamped torque as a "
                "collision: remove it (gravcomp as a passive force is modelled)"
            )
        if _poly(model, "jnt_stiffnesspoly", j):
            yield f"{joint} has a nonlinear stiffness, {_NOT_MODELLED} torque as a collision: remove it"
        if _poly(model, "dof_dampingpoly", model.jnt_dofadr[j]):
            yield (
                f"{joint} has a nonlinear damping (more than one damping value), {_NOT_MODELLED} torque as "
                "a collision: keep the linear term (the nominal friction is D q' + F_c tanh(q' / v_eps))"
            )
    for t in range(model.ntendon):
        valued = [(a, getattr(model, f"tendon_{a}")[t]) for a in ("stiffness", "damping", "frictionloss")]
        valued.append(("armature", model.tendon_armature[t]))
        shown = [f"{attr} {value:g}" for attr, value in valued if value]
        flags = (
            ("a nonlinear stiffness", _poly(model, "tendon_stiffnesspoly", t)),
            ("a nonlinear damping", _poly(model, "tendon_dampingpoly", t)),
            ("a range", model.tendon_limited[t]),
        )
        shown += [what for what, present in flags if present]
        if shown:
            yield (
                f"tendon {_name(model, 'tendon', t)} has {shown[0]} (a passive tendon), {_NOT_MODELLED} "
                "force as a collision: remove it (a tendon without stiffness, damping, friction, armature "
                "or range is accepted)"
            )
    for e in range(model.neq):
        if model.eq_active0[e]:
            kind = mujoco.mjtEq(int(model.eq_type[e])).name.removeprefix("mjEQ_").lower()
            yield (
                f"equality {_name(model, 'equality', e)} (a {kind} constraint) couples the arm, "
                f'{_NOT_MODELLED} constraint force as a collision: remove it (or give it active="false")'
            )
    for attr in ("density", "viscosity"):
        value = float(getattr(model.opt, attr))
        if value:
            yield (
                f'<option {attr}="{value:g}"> (fluid forces on the moving links), {_NOT_MODELLED} force '
                "as a collision: remove it"
            )
