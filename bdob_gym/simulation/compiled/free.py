"""The compiled fast path of the simulation: whole control steps with no Python between physics, sensors,
nominal model and controller.

Away from contacts (no body part placed, so no contact can happen) one control step is one MuJoCo step of
``control_dt`` (RK4) with collision detection off; `free_block` runs many such steps in one compiled call
(numba calling libmujoco through ctypes). Around contacts the simulation takes the fine reference steps
(`bdob_gym.simulation.loop`), compiled in blocks by `bdob_gym.simulation.compiled.contact`.

The controller's nominal terms on the fast path come from a second MuJoCo model holding the catalogue
parameters (`bdob_gym.simulation.compiled.mj_nominal.MjNominal`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from bdob_gym.friction import coulomb_midpoint
from bdob_gym.kernels import computed_torque, reference_sample
from bdob_gym.simulation.compiled.libmujoco import mj_step
from bdob_gym.simulation.compiled.mj_nominal import nominal_terms
from bdob_gym.simulation.sensors import _add_settled_drift, _measure


@njit
def coarse_physics(
    m_addr, d_addr, tau, ctrl, qvel, qacc, applied, neg_coulomb, acc_factor, v_eps, frictionless
):
    """One physics step with ``tau`` held (already clipped): the plant's Coulomb law at the step's midpoint
    speed (`bdob_gym.friction.coulomb_midpoint`), then ``mj_step``."""
    n = tau.shape[0]
    for i in range(n):
        ctrl[i] = tau[i]
    if frictionless:
        for i in range(n):
            applied[i] = 0.0
    else:
        coulomb_midpoint(qvel, qacc, acc_factor, v_eps, neg_coulomb, applied)
    mj_step(m_addr, d_addr)


@njit
def free_block(
    steps,
    k0,
    dt,
    t_last,
    has_t_last,
    m_addr,
    d_addr,
    ctrl,
    qpos,
    qvel,
    qacc,
    applied,
    neg_coulomb,
    acc_factor,
    v_eps,
    frictionless,
    kind,
    waypoints,
    starts,
    durations,
    cycle,
    wn,
    tau_max,
    integral,
    nm_addr,
    nd_addr,
    n_qpos,
    n_qvel,
    n_fm,
    dense,
    bias,
    damping,
    coulomb,
    noise,
    row,
    scales,
    mode,
    drift_where,
    drift_value,
    q_m,
    dq_m,
    M,
    h,
    fr,
    out_q,
    out_dq,
    out_tau,
    out_tau_cmd,
    out_true_q,
    out_true_dq,
):  # pragma: no cover - compiled
    """``steps`` free control steps from sample ``k0`` (the state in ``q_m``, ``dq_m``, ``M``, ``h``,
    ``fr``): reference, computed torque, one physics step, sensors (plus the settled drifts' constants,
    `bdob_gym.simulation.sensors.Sensors.settled_drift`), nominal terms; writes sample
    ``k0 + j + 1`` to row ``j`` of the outputs and leaves the last sample's state in the inputs. Returns the
    time of the last controller call (the controller's integral clock)."""
    n = q_m.shape[0]
    q_ref, dq_ref, ddq_ref = np.empty(n), np.empty(n), np.empty(n)
    zero = np.zeros(n)
    tau = np.empty(n)
    meas = np.empty((3, n))
    q_prev = q_m.copy()
    for j in range(steps):
        t = (k0 + j) * dt
        reference_sample(kind, waypoints, starts, durations, cycle, t, q_ref, dq_ref, ddq_ref)
        dt_int = t - t_last if has_t_last else 0.0
        has_t_last = True
        t_last = t
        computed_torque(q_ref, dq_ref, ddq_ref, q_m, dq_m, M, h, zero, fr, integral, dt_int, wn, tau_max, tau)
        coarse_physics(
            m_addr, d_addr, tau, ctrl, qvel, qacc, applied, neg_coulomb, acc_factor, v_eps, frictionless
        )
        _measure(tau, qpos[:n], qvel[:n], noise, row + j, scales, q_prev, mode, meas)
        _add_settled_drift(meas, drift_where, drift_value)
        for i in range(n):
            q_m[i] = meas[0, i]
            dq_m[i] = meas[1, i]
            q_prev[i] = meas[0, i]
            out_q[j, i] = meas[0, i]
            out_dq[j, i] = meas[1, i]
            out_tau[j, i] = meas[2, i]
            out_tau_cmd[j, i] = tau[i]
            out_true_q[j, i] = qpos[i]
            out_true_dq[j, i] = qvel[i]
        nominal_terms(
            nm_addr, nd_addr, n_qpos, n_qvel, n_fm, dense, bias, q_m, dq_m, damping, coulomb, v_eps, M, h, fr
        )
    return t_last


__all__ = ["coarse_physics", "free_block"]
