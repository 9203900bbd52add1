"""The true plant: MuJoCo with the true (model-error) parameters, driven by joint torques.

    M_true(q) q'' + C_true q' + G_true + D_true q' + F_c,true tanh(q'/v_eps) = tau_J + tau_ext

- Viscous friction uses MuJoCo's ``dof_damping`` (catalogue value plus error); Coulomb friction is applied
  as the explicit smooth force ``-F_c tanh(q'/v_eps)`` through ``qfrc_applied``, because MuJoCo's
  ``frictionloss`` is a constraint, not a force law that a nominal model can state. The catalogue
  ``frictionloss`` is therefore moved into that explicit law and zeroed in the MuJoCo model.
- ``tau_J`` (what a joint torque sensor measures before its own errors) is the actuator torque, the
  commanded torque clipped to the robot's torque limits, held constant over the physics substeps of one
  control step (zero-order hold).
- ``tau_ext`` (ground truth, for scoring only) is the generalized force of contacts and of applied external
  wrenches on the robot joints, J^T F.
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np

from bdob_gym.friction import COULOMB_VELOCITY, coulomb_friction, coulomb_midpoint
from bdob_gym.robots.scene import Scene
from bdob_gym.simulation.model_error import CatalogueValues, ModelError
from bdob_gym.simulation.mujoco_versions import DISABLE_CONTACT, copy_data

RUNTIME_FIELD_BYTES = 1 << 18
"""Model arrays up to this size (every per-body, per-geom, per-joint field) are saved with the plant's
state (`Plant.save_state`): the contact driver changes some at run time. Larger ones (meshes, BVH) never
change."""
_CONTACT_TYPES = (
    int(mujoco.mjtConstraint.mjCNSTR_CONTACT_FRICTIONLESS),
    int(mujoco.mjtConstraint.mjCNSTR_CONTACT_PYRAMIDAL),
    int(mujoco.mjtConstraint.mjCNSTR_CONTACT_ELLIPTIC),
)


class Plant:
    """One simulated arm (its own copy of the scene's MuJoCo model and data, or another simulator's)."""

    def __init__(self, scene: Scene, data: mujoco.MjData | None = None) -> None:
        """``data``: run in place on this existing ``MjData`` of ``scene.model`` (another simulator's, e.g.
        robosuite's, which then steps it) instead of on a private copy of the model."""
        self.scene = scene
        self.robot = scene.robot
        self.model = copy.copy(scene.model) if data is None else scene.model
        self.data = mujoco.MjData(self.model) if data is None else data
        self._scratch = mujoco.MjData(self.model)
        self._dofs = scene.dof_adr
        self._qpos = scene.qpos_adr
        self._catalogue_coulomb = self.model.dof_frictionloss[self._dofs].copy()
        self.model.dof_frictionloss[self._dofs] = 0.0
        self.catalogue = CatalogueValues.of(self.model)
        self.coulomb = self._catalogue_coulomb.copy()
        self.tau_J = np.zeros(self.robot.dof)
        self._fresh = True
        self._jacp = np.zeros((3, self.model.nv))
        self._jacr = np.zeros((3, self.model.nv))
        self._efc = np.zeros(0)
        self._qfrc = np.zeros(self.model.nv)
        self._wrench = np.zeros(6)
        self._slot_geoms = {slot.geom_id for slot in scene.slots}
        self.peak_contact_force = 0.0
        self._slot_of_geom = {slot.geom_id: slot for slot in scene.slots}
        self.reset_contact_log()
        self._xfrc_set = False
        self.fine_dt = float(self.model.opt.timestep)
        self.watch = False  # a body part is placed: coarse steps keep collision detection on
        self._bind_views()

    def _bind_views(self) -> None:
        """Views of the robot's entries (contiguous in every catalogue scene) for the substep loop."""
        dofs = self._dofs
        if not np.array_equal(dofs, np.arange(dofs[0], dofs[0] + len(dofs))):
            raise ValueError("robot joints must occupy contiguous dof addresses")
        span = slice(int(dofs[0]), int(dofs[0]) + len(dofs))
        self._qvel, self._qacc = self.data.qvel[span], self.data.qacc[span]
        self._applied = self.data.qfrc_applied[span]
        actuators = np.asarray(self.scene.actuator_ids)
        if not np.array_equal(actuators, np.arange(actuators[0], actuators[0] + len(actuators))):
            raise ValueError("robot actuators must occupy contiguous ctrl addresses")
        self._ctrl = self.data.ctrl[int(actuators[0]) : int(actuators[0]) + len(actuators)]

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for name in ("_qvel", "_qacc", "_applied", "_ctrl"):
            del state[name]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_views()

    def save_state(self) -> tuple:
        """Everything that stepping or the contact driver changes: the whole ``MjData``, the model's
        run-time fields (arrays up to `RUNTIME_FIELD_BYTES`, options, statistics) and the plant's own
        attributes; `restore_state` puts it back in place (views stay bound). A fraction of a
        millisecond, against tens of ms for a deep copy of a mesh model."""
        model = self.model
        if getattr(self, "_runtime_fields", None) is None:
            self._runtime_fields = tuple(
                name
                for name in dir(model)
                if not name.startswith("_")
                and isinstance(value := getattr(model, name), np.ndarray)
                and value.nbytes <= RUNTIME_FIELD_BYTES
            )
        fields = tuple(getattr(model, name).copy() for name in self._runtime_fields)
        options = {name: np.copy(getattr(model.opt, name)) for name in _OPTION_FIELDS}
        stat = {name: np.copy(getattr(model.stat, name)) for name in _STAT_FIELDS}
        own = saved_attributes(self, skip=("model", "data"))
        return copy.copy(self.data), fields, options, stat, own

    def restore_state(self, saved: tuple) -> None:
        """Put back a state from `save_state` (which stays reusable)."""
        data, fields, options, stat, own = saved
        model = self.model
        copy_data(self.data, model, data)
        for name, value in zip(self._runtime_fields, fields, strict=True):
            getattr(model, name)[...] = value
        for target, values in ((model.opt, options), (model.stat, stat)):
            for name, value in values.items():
                if value.ndim:
                    getattr(target, name)[...] = value
                else:
                    setattr(target, name, value.item())
        restore_attributes(self, own)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    def set_model_error(self, error: ModelError) -> None:
        """Make the plant the true arm: catalogue values changed by ``error`` (no recompiling)."""
        error.apply(self.scene, self.model, self.catalogue)
        self.coulomb = self._catalogue_coulomb + error.coulomb
        self.refresh_constants()

    def refresh_constants(self) -> None:
        """Recompute MuJoCo's derived constants after a change of masses or inertias (no recompiling).

        MuJoCo caches, among others, the joint-space inertia of "simple" bodies (``dof_M0``); without this,
        a runtime change of ``body_mass`` does not reach the dynamics. Runs on a scratch ``MjData`` so the
        simulation state is untouched."""
        mujoco.mj_setConst(self.model, self._scratch)

    def reset(self, q: np.ndarray, dq: np.ndarray | None = None) -> None:
        """Start at joint positions ``q`` (rad) and speeds ``dq`` (rad/s)."""
        mujoco.mj_resetData(self.model, self.data)
        self._xfrc_set = False
        self.data.qpos[self._qpos] = q
        self.data.qvel[self._dofs] = 0.0 if dq is None else dq
        self.tau_J[:] = 0.0
        self._fresh = True
        mujoco.mj_forward(self.model, self.data)

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self._qpos].copy()

    @property
    def dq(self) -> np.ndarray:
        return self.data.qvel[self._dofs].copy()

    @property
    def time(self) -> float:
        return float(self.data.time)

    def restart_friction(self) -> None:
        """The next `apply_coulomb` uses the current speed (after a reset of the state from outside, when
        the last acceleration is not the arm's own)."""
        self._fresh = True

    def apply_coulomb(self, h: float) -> None:
        """Set the applied Coulomb friction for one physics step of ``h`` s from outside this class's own
        stepping (a host simulator that calls ``mj_step`` itself: robosuite): the law of `step`, at the
        step's midpoint speed, ``-F_c tanh((q' + h/2 q'') / v_eps)``."""
        if not np.any(self.coulomb):
            self._applied[:] = 0.0
        else:
            factor = 0.0 if self._fresh else 0.5 * h / COULOMB_VELOCITY
            coulomb_midpoint(self._qvel, self._qacc, factor, COULOMB_VELOCITY, -self.coulomb, self._applied)
        self._fresh = False

    def step(self, tau_cmd: np.ndarray, n_substeps: int) -> np.ndarray:
        """Apply ``tau_cmd`` (N m, clipped to the torque limits) for ``n_substeps`` physics steps.

        Returns tau_J, the joint torque that acted (the clipped command).
        """
        tau = np.clip(tau_cmd, -self.robot.tau_max, self.robot.tau_max)
        self.tau_J[:] = tau
        data, model = self.data, self.model
        model.opt.timestep = self.fine_dt
        model.opt.disableflags &= ~DISABLE_CONTACT
        data.ctrl[self.scene.actuator_ids] = tau
        half_h = 0.5 * model.opt.timestep
        self.peak_contact_force = 0.0
        self.step_impulse = {}
        qvel, qacc, applied = self._qvel, self._qacc, self._applied
        coulomb = -self.coulomb
        frictionless = not np.any(coulomb)
        if frictionless:
            applied[:] = 0.0
        midpoint = half_h / COULOMB_VELOCITY
        for _ in range(n_substeps):
            if not frictionless:
                # Coulomb friction at the substep's midpoint speed (predicted with the last acceleration),
                # so that holding it over the substep errs by O(h^2), not O(h). Right after a reset the last
                # acceleration is that of the unactuated arm, so the first substep uses the current speed.
                coulomb_midpoint(
                    qvel, qacc, 0.0 if self._fresh else midpoint, COULOMB_VELOCITY, coulomb, applied
                )
            self._fresh = False
            mujoco.mj_step(model, data)
            if data.ncon:
                self._log_contacts(model.opt.timestep)
        return tau

    def reset_contact_log(self) -> None:
        """Forget the labels of the last contact (call when a body part is placed)."""
        self.step_impulse: dict[int, float] = {}
        self.step_force = np.zeros(3)
        self.step_point = np.zeros(3)
        self.approach_speed: float | None = None

    def _log_contacts(self, h: float) -> None:
        """Labels of one physics step in contact: the peak force, the normal impulse per robot body
        (``step_impulse``, N s), the force and its point at the step's peak, the approach speed at the first
        touch (along the normal, m/s)."""
        model, data = self.model, self.data
        total, point, weight = np.zeros(3), np.zeros(3), 0.0
        first = None
        for i in range(data.ncon):
            contact = data.contact[i]
            if contact.efc_address < 0:
                continue
            mujoco.mj_contactForce(model, data, i, self._wrench)
            robot_is_geom1 = contact.geom1 not in self._slot_geoms
            sign = -1.0 if robot_is_geom1 else 1.0
            f_n = float(self._wrench[0])
            total += sign * contact.frame[:3] * f_n
            point += f_n * contact.pos
            weight += f_n
            robot_geom = contact.geom1 if robot_is_geom1 else contact.geom2
            body = int(model.geom_bodyid[robot_geom])
            self.step_impulse[body] = self.step_impulse.get(body, 0.0) + f_n * h
            if first is None:
                first = (
                    body,
                    contact.pos.copy(),
                    sign * contact.frame[:3],
                    contact.geom2 if robot_is_geom1 else contact.geom1,
                )
        # a plain sum of squares, as the compiled path (fastcontact) writes it: numpy's norm goes through
        # OpenBLAS, whose dot product rounds by CPU kernel (AVX-512 against AVX2)
        magnitude = math.sqrt(float(total[0] * total[0] + total[1] * total[1] + total[2] * total[2]))
        if magnitude > self.peak_contact_force:
            self.peak_contact_force = magnitude
            self.step_force = total
            self.step_point = point / weight if weight > 0 else point
        if first is not None and self.approach_speed is None:
            body, pos, push, slot_geom = first
            slot = self._slot_of_geom[int(slot_geom)]
            v_part = data.qvel[slot.dof_adr] * data.xaxis[slot.joint_id]
            mujoco.mj_jac(model, data, self._jacp, None, pos, body)
            self.approach_speed = float((v_part - self._jacp @ data.qvel) @ push)

    def contact_kernel_arrays(self) -> dict[str, np.ndarray]:
        """What `bdob_gym.simulation.compiled.contact.contact_block` needs of this plant: per geom its slot
        index (-1 for robot geoms), per slot its dof and joint, the geoms' bodies, scratch arrays, and a
        view of ``model.opt.timestep`` (made anew each time: it holds the model's address)."""
        from bdob_gym.simulation.compiled.contact import timestep_view

        model, slots = self.model, self.scene.slots
        slot_geom_of = np.full(model.ngeom, -1, dtype=np.int64)
        for i, slot in enumerate(slots):
            slot_geom_of[slot.geom_id] = i
        return {
            "slot_geom_of": slot_geom_of,
            "slot_dof": np.array([s.dof_adr for s in slots], dtype=np.int64),
            "slot_joint": np.array([s.joint_id for s in slots], dtype=np.int64),
            "geom_bodyid": model.geom_bodyid.astype(np.int64),
            "wrench": self._wrench,
            "jacp": np.zeros((3, model.nv)),
            "qfrc": np.zeros(model.nv),
            "impulse": np.zeros(model.nbody),
            "timestep": timestep_view(model),
        }

    def step_coarse(self, tau_cmd: np.ndarray, dt: float) -> np.ndarray:
        """One physics step of ``dt`` (the whole control step) with ``tau_cmd`` held, compiled
        (`bdob_gym.simulation.compiled.free.coarse_physics`); collision detection is off unless a body part is
        placed (``watch``). Returns tau_J."""
        from bdob_gym.simulation.compiled.free import coarse_physics

        tau = np.clip(tau_cmd, -self.robot.tau_max, self.robot.tau_max)
        self.tau_J[:] = tau
        model, data = self.model, self.data
        model.opt.timestep = dt
        if self.watch:
            model.opt.disableflags &= ~DISABLE_CONTACT
        else:
            model.opt.disableflags |= DISABLE_CONTACT
        self.peak_contact_force = 0.0
        self.step_impulse = {}
        coulomb = -self.coulomb
        coarse_physics(
            model._address,
            data._address,
            tau,
            self._ctrl,
            self._qvel,
            self._qacc,
            self._applied,
            coulomb,
            0.0 if self._fresh else 0.5 * dt / COULOMB_VELOCITY,
            COULOMB_VELOCITY,
            not np.any(coulomb),
        )
        self._fresh = False
        if data.ncon:
            self._log_contacts(dt)
        return tau

    def contact_force(self) -> np.ndarray:
        """World-frame force (N) that body parts exert on the arm, summed over the current contacts."""
        total = np.zeros(3)
        data = self.data
        for i in range(data.ncon):
            contact = data.contact[i]
            if contact.efc_address < 0:
                continue
            mujoco.mj_contactForce(self.model, data, i, self._wrench)
            # The normal points from geom1 to geom2 (MuJoCo may order a pair's geoms by type): the push
            # on the robot is along +normal if the robot geom is geom2, else along -normal.
            sign = 1.0 if contact.geom1 in self._slot_geoms else -1.0
            total += sign * contact.frame[:3] * self._wrench[0]
        return total

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """True joint torque for (q, q', q'') with no contact, N m: MuJoCo's inverse dynamics (with the
        true masses, damping and armature) plus the true Coulomb friction, at the given (q, q'), whatever
        the plant's state. Leaves the state as it was."""
        data, dofs = self.data, self._dofs
        saved = data.qpos.copy(), data.qvel.copy(), data.qacc.copy()
        data.qpos[self._qpos] = q
        data.qvel[dofs] = dq
        data.qacc[:] = 0.0
        data.qacc[dofs] = ddq
        mujoco.mj_inverse(self.model, data)
        tau = data.qfrc_inverse[dofs] + coulomb_friction(self.coulomb, np.asarray(dq, dtype=float))
        data.qpos[:], data.qvel[:], data.qacc[:] = saved
        mujoco.mj_forward(self.model, data)
        return tau.copy()

    def external_torque(self) -> np.ndarray:
        """True external joint torque tau_ext = sum J^T F over contacts and applied wrenches, N m."""
        model, data = self.model, self.data
        if not data.ncon and not self._xfrc_set:
            return np.zeros(len(self._dofs))  # no contact and no applied wrench: nothing external
        qfrc = self._qfrc
        qfrc[:] = 0.0
        if data.ncon:
            if self._efc.shape != (data.nefc,):
                self._efc = np.zeros(data.nefc)
            np.copyto(self._efc, data.efc_force)
            self._efc[~np.isin(data.efc_type, _CONTACT_TYPES)] = 0.0
            mujoco.mj_mulJacTVec(model, data, qfrc, self._efc)
        for body in np.flatnonzero(np.any(data.xfrc_applied != 0, axis=1)):
            mujoco.mj_jacBodyCom(model, data, self._jacp, self._jacr, body)
            qfrc += self._jacp.T @ data.xfrc_applied[body, :3] + self._jacr.T @ data.xfrc_applied[body, 3:]
        return qfrc[self._dofs].copy()

    def apply_force(self, body: int, point: np.ndarray, force: np.ndarray) -> None:
        """Apply a world-frame force (N) at a world point (m) on ``body`` until changed."""
        torque = np.cross(np.asarray(point) - self.data.xipos[body], force)
        self.data.xfrc_applied[body, :3] = force
        self.data.xfrc_applied[body, 3:] = torque
        self._xfrc_set = True

    def clear_forces(self) -> None:
        self.data.xfrc_applied[:] = 0.0
        self._xfrc_set = False


_OPTION_FIELDS = tuple(n for n in dir(mujoco.MjOption) if not n.startswith("_"))
_STAT_FIELDS = tuple(n for n in dir(mujoco.MjStatistic) if not n.startswith("_"))


def _copied(value):
    """A copy of a saved attribute's value deep enough that stepping cannot change it: arrays that own
    their memory, dicts, lists, sets and generators are copied; everything else (views into an
    ``MjData``, which is restored in place, frozen data, models) is shared."""
    if isinstance(value, np.ndarray):
        return value.copy() if value.base is None else value
    if isinstance(value, dict):
        return {k: _copied(v) for k, v in value.items()}
    if isinstance(value, (list, set)):
        return type(value)(value)
    if isinstance(value, np.random.Generator):
        return copy.deepcopy(value)
    return value


def saved_attributes(obj: object, skip: tuple[str, ...] = ()) -> dict:
    """The attributes of ``obj`` (but ``skip``) as `restore_attributes` puts them back: a copy of what
    stepping changes in place, the rest shared (see `_copied`)."""
    return {k: _copied(v) for k, v in vars(obj).items() if k not in skip}


def restore_attributes(obj: object, saved: dict) -> None:
    """Put back attributes saved by `saved_attributes` (copied again: a state can be restored often)."""
    vars(obj).update({k: _copied(v) for k, v in saved.items()})
