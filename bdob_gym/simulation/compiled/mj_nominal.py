"""The controller's nominal terms on the fast path from a second MuJoCo model holding the catalogue
parameters (`MjNominal`): M(q) from ``mj_makeM``/``mj_fullM`` and C(q, q') q' + G(q) from ``mj_rne``
(`nominal_terms`, compiled). On the same MJCF these equal Pinocchio's (`bdob_gym.nominal.NominalModel`) to
about 1e-12 (tested)."""

from __future__ import annotations

import mujoco
import numpy as np
from numba import njit

from bdob_gym.friction import COULOMB_VELOCITY, friction_torque
from bdob_gym.robots.robot import Robot
from bdob_gym.robots.scene import build_scene
from bdob_gym.simulation.compiled.libmujoco import (
    mj_comPos,
    mj_comVel,
    mj_fullM,
    mj_kinematics,
    mj_makeM,
    mj_rne,
)
from bdob_gym.simulation.mujoco_versions import fullm_pointers


@njit
def nominal_terms(m_addr, d_addr, qpos, qvel, fullm, dense, bias, q, dq, damping, coulomb, v_eps, M, h, fr):
    """Nominal M(q) (into ``M``), C(q, q') q' + G(q) (into ``h``) and friction D q' + F_c tanh(q'/v_eps)
    (into ``fr``) from the nominal MuJoCo copy whose ``qpos``/``qvel`` views are given; ``fullm`` is
    `bdob_gym.simulation.mujoco_versions.fullm_pointers` of its data and ``dense`` (the arguments of this
    MuJoCo's ``mj_fullM``)."""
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
        fr[i] = friction_torque(damping[i], coulomb[i], dq[i], v_eps)


class MjNominal:
    """The nominal model as a MuJoCo copy of the catalogue scene (no model error, no body slots): the
    controller's M, C q' + G and friction on the fast path."""

    def __init__(self, robot: Robot) -> None:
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


__all__ = ["MjNominal", "nominal_terms"]
