"""The compiled contact phase: control steps from a body part's placement until its event ends, in one
numba call per block, with the same arithmetic as the per-step Python path.

Each control step of a block does what `bdob_gym.envs.stop_signal.StopSignalEnv.step` does with action 0
while a contact event is active: the spring reference of a quasi-static drive (precomputed by
`bdob_gym.contacts.driver.ContactDriver.spring_references`), the choice of fine or coarse physics
(`ContactDriver.needs_fine`), the computed-torque law, the physics (``n_sub`` RK4 substeps with the
Coulomb law at each substep's midpoint speed, or one coarse step), after every physics step in contact the
labels of `bdob_gym.simulation.plant.Plant._log_contacts` (peak force, normal impulse per robot body, force
and its point at the peak, the data for the approach speed at the first touch), the sensors, tau_ext = J^T f
over the contact rows (`Plant.external_torque`) and the nominal terms.

Contacts live in MuJoCo's arena, whose arrays move as the number of contacts changes: the kernel reads
``ncon``, ``nefc`` and the arena pointers from the ``mjData`` struct at offsets laid out from
`mujoco.introspect` and checked against the Python bindings at import
(`bdob_gym.simulation.compiled.libmujoco._layout`): where they disagree (a MuJoCo whose
layout this module does not know) the import raises `LayoutError`, in one line, rather than let the kernels
read wrong memory.
"""

from __future__ import annotations

import ctypes
import math

import mujoco
import numpy as np
from numba import njit

from bdob_gym.friction import coulomb_midpoint
from bdob_gym.kernels import computed_torque, reference_sample
from bdob_gym.simulation.compiled.free import coarse_physics
from bdob_gym.simulation.compiled.libmujoco import (
    LayoutError,  # noqa: F401  (re-exported: importing this module raises it)
    _layout,
    _load_f64,
    _load_i32,
    _load_i64,
    mj_contactForce,
    mj_geomDistance,
    mj_jac,
    mj_mulJacTVec,
    mj_step,
)
from bdob_gym.simulation.compiled.mj_nominal import nominal_terms
from bdob_gym.simulation.sensors import _add_settled_drift, _measure

CONTACT_TYPES = np.array(
    [
        int(mujoco.mjtConstraint.mjCNSTR_CONTACT_FRICTIONLESS),
        int(mujoco.mjtConstraint.mjCNSTR_CONTACT_PYRAMIDAL),
        int(mujoco.mjtConstraint.mjCNSTR_CONTACT_ELLIPTIC),
    ],
    dtype=np.int64,
)

LAYOUT = _layout()
AVAILABLE = True  # an unknown layout raises LayoutError at import


@njit
def log_contacts(
    m_addr,
    d_addr,
    layout,
    h,
    slot_geom_of,
    slot_dof,
    slot_joint,
    geom_bodyid,
    qvel_all,
    xaxis,
    wrench,
    jacp,
    state,
    step_force,
    step_point,
    impulse,
    order,
    appr,
    appr_jacp,
    appr_qvel,
):  # pragma: no cover - compiled
    """`bdob_gym.simulation.plant.Plant._log_contacts` of one physics step of ``h`` (s): the impulse
    per body into ``impulse`` (bodies in first-touch order into ``order``, their count in ``state[3]``),
    the peak in ``state[1]`` with ``step_force``/``step_point``; at the first contact with ``state[2]``
    set (no approach speed yet), the part's velocity and the push direction into ``appr``, the point
    Jacobian and q' into ``appr_jacp``/``appr_qvel`` (the approach speed is then a numpy expression of
    these)."""
    ncon = _load_i32(d_addr + layout[0])
    con = _load_i64(d_addr + layout[2])
    size = layout[5]
    t0 = t1 = t2 = 0.0
    p0 = p1 = p2 = 0.0
    weight = 0.0
    first = -1
    first_body = 0
    first_sign = 0.0
    first_slot = 0
    for i in range(ncon):
        c = con + i * size
        if _load_i32(c + layout[10]) < 0:
            continue
        mj_contactForce(m_addr, d_addr, i, wrench.ctypes.data)
        g1 = _load_i32(c + layout[8])
        g2 = _load_i32(c + layout[9])
        robot_is_geom1 = slot_geom_of[g1] < 0
        sign = -1.0 if robot_is_geom1 else 1.0
        f_n = wrench[0]
        fr = c + layout[7]
        t0 += sign * _load_f64(fr) * f_n
        t1 += sign * _load_f64(fr + 8) * f_n
        t2 += sign * _load_f64(fr + 16) * f_n
        pos = c + layout[6]
        p0 += f_n * _load_f64(pos)
        p1 += f_n * _load_f64(pos + 8)
        p2 += f_n * _load_f64(pos + 16)
        weight += f_n
        body = geom_bodyid[g1 if robot_is_geom1 else g2]
        seen = False
        for k in range(int(state[3])):
            if order[k] == body:
                seen = True
        if not seen:
            order[int(state[3])] = body
            state[3] += 1
            impulse[body] = 0.0
        impulse[body] = impulse[body] + f_n * h
        if first < 0:
            first, first_body, first_sign = i, body, sign
            first_slot = slot_geom_of[g2 if robot_is_geom1 else g1]
    magnitude = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    if magnitude > state[1]:
        state[1] = magnitude
        step_force[0], step_force[1], step_force[2] = t0, t1, t2
        if weight > 0:
            step_point[0], step_point[1], step_point[2] = p0 / weight, p1 / weight, p2 / weight
        else:
            step_point[0], step_point[1], step_point[2] = p0, p1, p2
    if first >= 0 and state[2] > 0:
        state[2] = 0.0
        c = con + first * size
        v = qvel_all[slot_dof[first_slot]]
        for k in range(3):
            appr[k] = v * xaxis[slot_joint[first_slot], k]
            appr[3 + k] = first_sign * _load_f64(c + layout[7] + 8 * k)
        mj_jac(m_addr, d_addr, jacp.ctypes.data, 0, c + layout[6], first_body)
        for k in range(3):
            for i in range(jacp.shape[1]):
                appr_jacp[k, i] = jacp[k, i]
        for i in range(qvel_all.shape[0]):
            appr_qvel[i] = qvel_all[i]


@njit
def external_torque(m_addr, d_addr, layout, contact_types, qfrc, dof0, out):  # pragma: no cover
    """`bdob_gym.simulation.plant.Plant.external_torque` with contacts only (no applied wrench) into
    ``out``."""
    n = out.shape[0]
    if _load_i32(d_addr + layout[0]) == 0:
        for i in range(n):
            out[i] = 0.0
        return
    nefc = _load_i32(d_addr + layout[1])
    efc_type = _load_i64(d_addr + layout[3])
    efc_force = _load_i64(d_addr + layout[4])
    efc = np.zeros(max(nefc, 1))
    for r in range(nefc):
        kind = _load_i32(efc_type + 4 * r)
        if kind == contact_types[0] or kind == contact_types[1] or kind == contact_types[2]:
            efc[r] = _load_f64(efc_force + 8 * r)
    qfrc[:] = 0.0
    mj_mulJacTVec(m_addr, d_addr, qfrc.ctypes.data, efc.ctypes.data)
    for i in range(n):
        out[i] = qfrc[dof0 + i]


@njit
def contact_block(
    steps,
    k0,
    dt,
    t_last,
    has_t_last,
    m_addr,
    d_addr,
    ctrl,
    qpos,
    qvel_all,
    qvel,
    qacc,
    applied,
    neg_coulomb,
    fine_factor,
    coarse_factor,
    v_eps,
    frictionless,
    timestep,
    n_sub,
    fine_dt,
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
    layout,
    contact_types,
    slot_geom_of,
    slot_dof,
    slot_joint,
    geom_bodyid,
    xaxis,
    dof0,
    transient,
    pair_geoms,
    slot_geom,
    watch_m,
    spring,
    spring_adr,
    spring_ref,
    state,
    step_force,
    step_point,
    wrench,
    jacp,
    qfrc,
    impulse,
    out_q,
    out_dq,
    out_tau,
    out_tau_cmd,
    out_true_q,
    out_true_dq,
    out_tau_ext,
    out_peak,
    out_point,
    out_force,
    out_impulse,
    out_order,
    out_fine,
    appr,
    appr_jacp,
    appr_qvel,
):  # pragma: no cover - compiled
    """``steps`` control steps of an active contact event from sample ``k0`` (see the module docstring),
    with the state of `bdob_gym.simulation.compiled.free.free_block` plus ``state`` = [touched, last peak
    force, no approach speed yet, bodies this step, step of the approach data or -1]; row ``j`` of the outputs
    holds sample ``k0 + j + 1``: the signals, tau_ext, the step's peak force, force point and vector, impulse
    per body (``out_order``: the bodies in first-touch order, -1 after), and whether it took fine steps.
    Returns the controller's integral clock."""
    n = q_m.shape[0]
    q_ref, dq_ref, ddq_ref = np.empty(n), np.empty(n), np.empty(n)
    zero = np.zeros(n)
    tau = np.empty(n)
    meas = np.empty((3, n))
    order = np.empty(out_order.shape[1], dtype=np.int64)
    q_prev = q_m.copy()
    for j in range(steps):
        t = (k0 + j) * dt
        if spring_ref.shape[0]:
            spring[spring_adr] = spring_ref[j]
        fine = True
        if transient and state[0] > 0 and not state[1] > 0:
            fine = False
            for g in pair_geoms:
                if mj_geomDistance(m_addr, d_addr, g, slot_geom, watch_m, 0) < watch_m:
                    fine = True
                    break
        out_fine[j] = fine
        reference_sample(kind, waypoints, starts, durations, cycle, t, q_ref, dq_ref, ddq_ref)
        dt_int = t - t_last if has_t_last else 0.0
        has_t_last = True
        t_last = t
        computed_torque(q_ref, dq_ref, ddq_ref, q_m, dq_m, M, h, zero, fr, integral, dt_int, wn, tau_max, tau)
        state[1] = 0.0
        state[3] = 0.0
        before = state[2]
        if fine:
            timestep[0] = fine_dt
            for i in range(n):
                ctrl[i] = tau[i]
            if frictionless:
                for i in range(n):
                    applied[i] = 0.0
            for _ in range(n_sub):
                if not frictionless:
                    coulomb_midpoint(qvel, qacc, fine_factor, v_eps, neg_coulomb, applied)
                mj_step(m_addr, d_addr)
                if _load_i32(d_addr + layout[0]):
                    log_contacts(
                        m_addr,
                        d_addr,
                        layout,
                        fine_dt,
                        slot_geom_of,
                        slot_dof,
                        slot_joint,
                        geom_bodyid,
                        qvel_all,
                        xaxis,
                        wrench,
                        jacp,
                        state,
                        step_force,
                        step_point,
                        impulse,
                        order,
                        appr,
                        appr_jacp,
                        appr_qvel,
                    )
        else:
            timestep[0] = dt
            coarse_physics(
                m_addr,
                d_addr,
                tau,
                ctrl,
                qvel,
                qacc,
                applied,
                neg_coulomb,
                coarse_factor,
                v_eps,
                frictionless,
            )
            if _load_i32(d_addr + layout[0]):
                log_contacts(
                    m_addr,
                    d_addr,
                    layout,
                    dt,
                    slot_geom_of,
                    slot_dof,
                    slot_joint,
                    geom_bodyid,
                    qvel_all,
                    xaxis,
                    wrench,
                    jacp,
                    state,
                    step_force,
                    step_point,
                    impulse,
                    order,
                    appr,
                    appr_jacp,
                    appr_qvel,
                )
        if before > 0 and not state[2] > 0:
            state[4] = j
        if state[1] > 0:
            state[0] = 1.0
        count = int(state[3])
        for k in range(out_order.shape[1]):
            out_order[j, k] = order[k] if k < count else -1
        for k in range(count):
            out_impulse[j, order[k]] = impulse[order[k]]
        out_peak[j] = state[1]
        for i in range(3):
            out_point[j, i] = step_point[i]
            out_force[j, i] = step_force[i]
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
        external_torque(m_addr, d_addr, layout, contact_types, qfrc, dof0, out_tau_ext[j])
        nominal_terms(
            nm_addr, nd_addr, n_qpos, n_qvel, n_fm, dense, bias, q_m, dq_m, damping, coulomb, v_eps, M, h, fr
        )
    return t_last


def timestep_view(model: mujoco.MjModel) -> np.ndarray:
    """``model.opt.timestep`` as a one-element array that the kernel writes."""
    return np.ctypeslib.as_array((ctypes.c_double * 1).from_address(model._address + int(LAYOUT[11])))
