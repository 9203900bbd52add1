"""The compiled fast path of the simulation: whole control steps with no Python between physics, sensors,
nominal model and controller.

Away from contacts (no body part placed, so no contact can happen) one control step is one MuJoCo step of
``control_dt`` (RK4) with collision detection off; `free_block` runs many such steps in one compiled call
(numba calling libmujoco through ctypes). Around contacts the simulation takes the fine reference steps
(`bdob_gym.simulation`), compiled in blocks by `bdob_gym.fastcontact`.

The controller's nominal terms on the fast path come from a second MuJoCo model holding the catalogue
parameters (`MjNominal`): M(q) from ``mj_makeM``/``mj_fullM`` and C(q, q') q' + G(q) from ``mj_rne``. On the
same MJCF these equal Pinocchio's (`bdob_gym.nominal.NominalModel`) to about 1e-12 (tested).
"""

from __future__ import annotations

import ctypes
import glob
import math
import os

import mujoco
import numpy as np
from numba import njit

from bdob_gym.mjcompat import fullm_pointers
from bdob_gym.plant_kernels import computed_torque, reference_sample
from bdob_gym.robots.robot import Robot
from bdob_gym.robots.scene import build_scene
from bdob_gym.sensors import NOISE_BLOCK, _add_settled_drift, _measure


def _load_lib() -> ctypes.CDLL:
    paths = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    if not paths:
        raise ImportError("libmujoco shared library not found next to the mujoco package")
    return ctypes.CDLL(paths[-1])


_lib = _load_lib()
_vp = ctypes.c_void_p


def _fn(name: str, argtypes: list, restype=None):
    f = getattr(_lib, name)
    f.argtypes, f.restype = argtypes, restype
    return f


mj_step = _fn("mj_step", [_vp, _vp])
mj_kinematics = _fn("mj_kinematics", [_vp, _vp])
mj_comPos = _fn("mj_comPos", [_vp, _vp])
mj_makeM = _fn("mj_makeM", [_vp, _vp])
mj_comVel = _fn("mj_comVel", [_vp, _vp])
mj_rne = _fn("mj_rne", [_vp, _vp, ctypes.c_int, _vp])
mj_fullM = _fn("mj_fullM", [_vp, _vp, _vp])  # (m, dst, qM) to 3.9, (m, d, dst) from 3.10: bdob_gym.mjcompat

DISABLE_CONTACT = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)


@njit
def nominal_terms(m_addr, d_addr, qpos, qvel, fullm, dense, bias, q, dq, damping, coulomb, v_eps, M, h, fr):
    """Nominal M(q) (into ``M``), C(q, q') q' + G(q) (into ``h``) and friction D q' + F_c tanh(q'/v_eps)
    (into ``fr``) from the nominal MuJoCo copy whose ``qpos``/``qvel`` views are given; ``fullm`` is
    `bdob_gym.mjcompat.fullm_pointers` of its data and ``dense`` (the arguments of this MuJoCo's
    ``mj_fullM``)."""
    n = q.shape[0]
    for i in range(n):
        qpos[i] = q[i]
        qvel[i] = dq[i]
    mj_kinematics(m_addr, d_addr)
    mj_comPos(m_addr, d_addr)
    mj_makeM(m_addr, d_addr)  # CRB plus armature
    mj_fullM(m_addr, fullm[0], fullm[1])  # into dense
    mj_comVel(m_addr, d_addr)
    mj_rne(m_addr, d_addr, 0, bias.ctypes.data)
    for i in range(n):
        for j in range(n):
            M[i, j] = dense[i, j]
        h[i] = bias[i]
        fr[i] = damping[i] * dq[i] + coulomb[i] * math.tanh(dq[i] / v_eps)


@njit
def coarse_physics(
    m_addr, d_addr, tau, ctrl, qvel, qacc, applied, neg_coulomb, acc_factor, v_eps, frictionless
):
    """One physics step with ``tau`` held (already clipped): the plant's Coulomb law at the step's midpoint
    speed (`bdob_gym.plant_kernels.coulomb_midpoint`), then ``mj_step``."""
    n = tau.shape[0]
    for i in range(n):
        ctrl[i] = tau[i]
    for i in range(n):
        if frictionless:
            applied[i] = 0.0
        else:
            applied[i] = neg_coulomb[i] * math.tanh(qacc[i] * acc_factor + qvel[i] / v_eps)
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
    `bdob_gym.sensors.Sensors.settled_drift`), nominal terms; writes sample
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


class MjNominal:
    """The nominal model as a MuJoCo copy of the catalogue scene (no model error, no body slots): the
    controller's M, C q' + G and friction on the fast path."""

    def __init__(self, robot: Robot) -> None:
        from bdob_gym.nominal import COULOMB_VELOCITY

        self.scene = build_scene(robot, n_body_slots=0)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        nv = self.model.nv
        if nv != robot.dof or not np.array_equal(self.scene.dof_adr, np.arange(nv)):
            raise ValueError("the nominal scene must hold the robot's joints only, in order")
        self.dense = np.zeros((nv, nv))
        self.bias = np.zeros(nv)
        self.damping = robot.damping.astype(float).copy()
        self.coulomb = robot.frictionloss.astype(float).copy()
        self.v_eps = COULOMB_VELOCITY
        self._bind()

    def _bind(self) -> None:
        self.args = (
            self.model._address,
            self.data._address,
            self.data.qpos,
            self.data.qvel,
            fullm_pointers(self.data, self.dense),
            self.dense,
            self.bias,
        )

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["args"]  # raw addresses: rebound to the copy's own model and data
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind()

    def terms(self, q: np.ndarray, dq: np.ndarray, M: np.ndarray, h: np.ndarray, fr: np.ndarray) -> None:
        """M(q), C q' + G and the nominal friction at (q, q') into ``M``, ``h``, ``fr``."""
        nominal_terms(
            *self.args,
            np.ascontiguousarray(q, dtype=float),
            np.ascontiguousarray(dq, dtype=float),
            self.damping,
            self.coulomb,
            self.v_eps,
            M,
            h,
            fr,
        )


__all__ = ["NOISE_BLOCK", "MjNominal", "coarse_physics", "free_block", "nominal_terms"]
