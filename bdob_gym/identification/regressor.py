"""Identifying an arm's inertial parameters, rotor inertias, friction and torque offsets from
collision-free logs, by constrained least squares on the stacked joint torque regressor.

Model (linear in the parameters x; one row per sample and joint j):

    tau_j = Y_j(q, q', q'') pi + a_j q''_j + D_j q'_j + F_c,j tanh(q'_j / v_eps) + o_j

with Y = ``pinocchio.computeJointTorqueRegressor(model, data, q, q', q'')`` (n x 10n: tau = Y pi, pi the
stacked ``model.inertias[i].toDynamicParameters()`` = [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz,
I_yz, I_zz] of every moving link, I about the joint frame's origin; Pinocchio's documentation of
``computeJointTorqueRegressor`` and ``Inertia.toDynamicParameters``), a the rotor inertia (armature, not in
Y), D and F_c the viscous and smooth Coulomb friction of `bdob_gym.nominal` (v_eps = `COULOMB_VELOCITY`)
and o a constant torque-sensor offset. q'' comes from the Savitzky-Golay derivative of q'
(`bdob_gym.identification.signals`).

Fit (`identify`): weighted least squares with physical-consistency constraints and a prior,

    min_x  (1/N) sum_k sum_j ((tau_kj - phi_kj x) / sigma_j)^2 + lambda sum_i ((x_i - x0_i) / s_i)^2
    subject to  J_i(pi_i) > 0 for every link,  a > 0,  D > 0,  F_c > 0

- J_i is link i's pseudo-inertia, linear in pi_i (`bdob_gym.identification.inertia`; Wensing, Kim &
  Slotine 2018): J_i > 0 is m > 0, I_C > 0 and the triangle inequalities of I_C's principal moments. The
  problem is convex (a quadratic over LMIs and bounds); `bdob_gym.identification.lmi` solves it with a
  log-barrier interior-point method, so every iterate and the answer are strictly consistent;
- sigma_j is joint j's residual RMS of a first, unconstrained ridge fit weighted by the torque RMS per
  joint: the second fit weights each joint by its noise level (weighted least squares, Gautier & Poignet
  2001);
- the prior pulls x toward the nominal model x0 (offsets toward 0) with weight lambda = `PRIOR_WEIGHT`
  = 1e-3 per parameter, each in its own scale s_i: a link's mass m for m; m l for m c, with l the larger of
  |c| and the distance to the next joint, at least 5 cm; m l^2 for the inertia entries; the larger of the
  nominal armature and m l^2 for a; joint j's torque RMS for F_c and o, and that over its speed RMS for
  D. Against the noise-normalised data term it decides only the directions the log does not excite (the
  unidentifiable combinations of a rigid-body regressor: e.g. a_1 against link 1's inertia about joint 1,
  or the mass of a link whose origin never moves) and leaves any direction that changes the torque by
  more than sqrt(lambda) ~ 3 % of the noise level practically where the data put it;
- the data term is kept per joint in normal-equation form (A_j^T A_j, A_j^T b_j), so that the fit costs
  (14 n)^3 per Newton step, not the number of rows.

Held-out rows: the last ``holdout`` fraction of each log's time span (a contiguous block, never random rows;
training rows stop one Savitzky-Golay window before it, so no derivative straddles the split).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from bdob_gym.friction import COULOMB_VELOCITY
from bdob_gym.identification import inertia as inertia_mod
from bdob_gym.identification.identified import HoldoutReport, Identified
from bdob_gym.identification.lmi import NormalEquations, lmi_least_squares, ridge
from bdob_gym.identification.signals import Rows, prepare
from bdob_gym.nominal import NominalModel
from bdob_gym.robots.robot import Robot
from bdob_gym.truth import Recording

PRIOR_WEIGHT = 1e-3
"""lambda: weight of the prior toward the nominal parameters, per parameter in its own scale."""
MAX_SAMPLES = 4000
"""Training samples used at most (drawn without replacement, seeded): beyond a few thousand the
Savitzky-Golay-smoothed rows are strongly correlated and add cost, not information."""
MIN_LENGTH_M = 0.05
"""Floor of the length scale l of a link's prior, m."""


def parameter_names(robot: Robot) -> tuple[str, ...]:
    """Names of the entries of the parameter vector x, in order: per joint's link Pinocchio's 10, then
    armature, damping, coulomb and offset per joint."""
    pin_names = ("m", "mc_x", "mc_y", "mc_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")
    names = [f"{joint}.{p}" for joint in robot.joint_names for p in pin_names]
    for group in ("armature", "damping", "coulomb", "offset"):
        names += [f"{joint}.{group}" for joint in robot.joint_names]
    return tuple(names)


def regressor(nominal: NominalModel, rows: Rows) -> np.ndarray:
    """The stacked regressor A (T n x 14 n) of the module docstring's model: row k n + j is joint j at
    sample k; columns as `parameter_names`. ``nominal`` gives the kinematics and gravity (its inertias,
    armature and friction are not used)."""
    import pinocchio as pin

    model, data = nominal.model, nominal.data
    T, n = rows.q.shape
    Y = np.empty((T, n, 10 * n))
    for k in range(T):
        Y[k] = pin.computeJointTorqueRegressor(model, data, rows.q[k], rows.dq[k], rows.ddq[k])
    eye = np.eye(n)
    joint_terms = [
        rows.ddq[:, :, None] * eye,
        rows.dq[:, :, None] * eye,
        np.tanh(rows.dq / COULOMB_VELOCITY)[:, :, None] * eye,
        np.broadcast_to(eye, (T, n, n)),
    ]
    return np.concatenate([Y, *joint_terms], axis=2).reshape(T * n, 14 * n)


def nominal_parameters(nominal: NominalModel) -> np.ndarray:
    """x of ``nominal``: its link parameters, armature, damping, Coulomb friction and zero offsets."""
    pis = [nominal.model.inertias[i].toDynamicParameters() for i in range(1, nominal.model.njoints)]
    n = nominal.dof
    return np.concatenate(
        [*pis, nominal.model.armature, nominal.damping, nominal.coulomb, np.zeros(n)]
    ).astype(float)


def _split(rows: Rows, holdout: float) -> tuple[np.ndarray, np.ndarray]:
    """Boolean masks (training, held-out) of one log's rows: held out from (1 - holdout) of its time span
    on; training up to one Savitzky-Golay window before that."""
    t0, t1 = float(rows.t[0]), float(rows.t[-1])
    split = t0 + (1.0 - holdout) * (t1 - t0)
    held = rows.t >= split if holdout > 0 else np.zeros(len(rows), dtype=bool)
    train = rows.t < split - rows.window * rows.dt if holdout > 0 else np.ones(len(rows), dtype=bool)
    return train, held


def _prior_scales(
    nominal: NominalModel, x0: np.ndarray, tau_rms: np.ndarray, dq_rms: np.ndarray
) -> np.ndarray:
    """s_i of the prior (see the module docstring)."""
    model, n = nominal.model, nominal.dof
    total_mass = sum(model.inertias[i].mass for i in range(1, model.njoints))
    scales = np.empty_like(x0)
    for i in range(n):
        inertia = model.inertias[i + 1]
        m = max(float(inertia.mass), 1e-3 * total_mass, 1e-6)
        reach = (
            float(np.linalg.norm(model.jointPlacements[i + 2].translation)) if i + 2 < model.njoints else 0.0
        )
        length = max(float(np.linalg.norm(inertia.lever)), reach, MIN_LENGTH_M)
        scales[10 * i] = m
        scales[10 * i + 1 : 10 * i + 4] = m * length
        scales[10 * i + 4 : 10 * i + 10] = m * length**2
        scales[10 * n + i] = max(float(x0[10 * n + i]), m * length**2)
    torque = np.maximum(tau_rms, 1e-3 * max(float(tau_rms.max()), 1e-9))
    scales[11 * n : 12 * n] = torque / np.maximum(dq_rms, 1e-3)
    scales[12 * n : 13 * n] = torque
    scales[13 * n : 14 * n] = torque
    return scales


def identify(
    robot: Robot,
    recordings: Recording | Sequence[Recording],
    *,
    holdout: float = 0.2,
    friction: bool = True,
    offset: bool = True,
    armature: bool = True,
    prior_weight: float = PRIOR_WEIGHT,
    max_samples: int = MAX_SAMPLES,
    seed: int = 0,
    nominal: NominalModel | None = None,
) -> Identified:
    """Fit ``robot``'s link inertial parameters (and rotor inertia, friction, torque offsets) to
    collision-free logs; see the module docstring for the model, constraints and prior.

    Args:
        robot: the arm (its MJCF gives the kinematics, gravity and the starting point).
        recordings: one or more collision-free logs with exciting motion (rows that are not finite, and gaps,
            are left out).
        holdout: fraction of each log's time span, at its end, held out to report the fit, in [0, 1).
        friction: fit viscous and Coulomb friction per joint (else they stay at the catalogue values).
        offset: fit a constant torque offset per joint (else zero).
        armature: fit the rotor inertia per joint (else it stays at the catalogue value).
        prior_weight: lambda, the weight of the prior toward the nominal values.
        max_samples: training samples used at most (a seeded draw without replacement beyond it).
        seed: seeds that draw.
        nominal: the model to start from; default ``NominalModel(robot)``. Its kinematics and gravity
            make the regressor; its parameters are the starting point, the prior's centre and the held-out
            report's baseline.
    """
    if not (isinstance(holdout, (int, float)) and 0.0 <= holdout < 1.0):
        raise ValueError(f"holdout must be a fraction in [0, 1), got {holdout!r}")
    if not (math.isfinite(prior_weight) and prior_weight > 0):
        raise ValueError(
            f"prior_weight must be a positive number (the prior decides the directions no log excites), "
            f"got {prior_weight!r}"
        )
    if not (isinstance(max_samples, int) and max_samples > 0):
        raise ValueError(f"max_samples must be a positive integer, got {max_samples!r}")
    recs = [recordings] if isinstance(recordings, Recording) else list(recordings)
    if not recs:
        raise ValueError("identify needs at least one recording")
    nominal = NominalModel(robot) if nominal is None else nominal
    n = robot.dof
    train_parts, held_parts = [], []
    for rec in recs:
        if rec.q.shape[1] != n:
            raise ValueError(f"a log has {rec.q.shape[1]} joints, robot {robot.name!r} has {n}")
        rows = prepare(rec)
        train, held = _split(rows, holdout)
        train_parts.append(rows.take(train))
        held_parts.append(rows.take(held))
    rng = np.random.default_rng(seed)
    train_seconds = sum(len(r) * r.dt for r in train_parts)
    total = sum(len(r) for r in train_parts)
    if total < 2 * n:
        raise ValueError(f"only {total} training rows: the logs are too short for {robot.name!r}")
    if total > max_samples:
        keep = np.sort(rng.choice(total, size=max_samples, replace=False))
        bounds = np.cumsum([0] + [len(r) for r in train_parts])
        train_parts = [
            r.take(keep[(keep >= lo) & (keep < hi)] - lo)
            for r, lo, hi in zip(train_parts, bounds[:-1], bounds[1:], strict=True)
        ]
    A = np.vstack([regressor(nominal, r) for r in train_parts if len(r)])
    b = np.concatenate([r.tau.ravel() for r in train_parts if len(r)])
    N = len(b) // n
    x0 = nominal_parameters(nominal)
    x0[: 10 * n] = np.concatenate(
        [inertia_mod.nearest_consistent(x0[10 * i : 10 * i + 10]) for i in range(n)]
    )
    tau_rms = np.sqrt(np.mean(b.reshape(N, n) ** 2, axis=0))
    dq_rms = np.sqrt(np.mean(np.vstack([r.dq for r in train_parts]) ** 2, axis=0))
    scales = _prior_scales(nominal, x0, tau_rms, dq_rms)
    free = np.ones(14 * n, dtype=bool)
    fitted = ["inertia"]
    for group, on, k in (("armature", armature, 10), ("friction", friction, 11), ("offset", offset, 13)):
        if on:
            fitted.append(group)
        else:
            free[k * n : (k + (2 if group == "friction" else 1)) * n] = False

    normal = NormalEquations.of(A, b, n)
    # first pass: unconstrained ridge fit, weighted by the torque RMS, for the noise level per joint
    x_ls = ridge(*normal.weighted(np.maximum(tau_rms, 1e-9)), x0, scales, free, prior_weight)
    sigma = np.sqrt(np.mean((A @ x_ls - b).reshape(N, n) ** 2, axis=0))
    sigma = np.maximum(sigma, max(1e-6 * float(tau_rms.max()), 1e-9))
    # second pass: noise-weighted, consistent links, bounded joint terms
    G, h = normal.weighted(sigma)
    fit = lmi_least_squares(G, h, x0, scales, free, prior_weight, ridge(G, h, x0, scales, free, prior_weight))
    x = fit.x
    training_rms = np.sqrt(np.mean((A @ x - b).reshape(N, n) ** 2, axis=0))

    held = [r for r in held_parts if len(r)]
    if held:
        A_h = np.vstack([regressor(nominal, r) for r in held])
        tau_h = np.concatenate([r.tau.ravel() for r in held])
        x_nom = nominal_parameters(nominal)
        err_nom = (tau_h - A_h @ x_nom).reshape(-1, n)
        err_id = (tau_h - A_h @ x).reshape(-1, n)
        report = HoldoutReport(
            rows=len(err_nom),
            seconds=sum(len(r) * r.dt for r in held),
            rms_nominal=tuple(float(v) for v in np.sqrt(np.mean(err_nom**2, axis=0))),
            rms_identified=tuple(float(v) for v in np.sqrt(np.mean(err_id**2, axis=0))),
        )
    else:
        report = HoldoutReport(
            rows=0, seconds=0.0, rms_nominal=(math.nan,) * n, rms_identified=(math.nan,) * n
        )
    return Identified(
        robot=robot,
        parameters=x,
        holdout=report,
        training_rows=N,
        training_seconds=train_seconds,
        sigma=tuple(float(v) for v in sigma),
        prior_weight=float(prior_weight),
        fitted=tuple(fitted),
        training_rms=tuple(float(v) for v in training_rms),
        newton_steps=fit.newton_steps,
    )
