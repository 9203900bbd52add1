"""A robosuite task as a Gymnasium environment with human-like contacts, joint sensors and a collision
detector that runs at the physics rate and stops the arm.

robosuite steps its physics in ``MujocoEnv.step``: for each of the ``control_timestep / model_timestep``
substeps (25 at its default 20 Hz and 2 ms) ``sim.step1(); _pre_action(action, policy_step); sim.step2();
_update_observables()``. The task class is subclassed with three hooks, nothing else of robosuite is
changed:

- ``_load_model``: robosuite's model plus bdob-gym's payload and body slots (`model.insert_placeholders`),
  compiled once (``hard_reset=False``);
- ``_pre_action`` (before each physics substep, state at t_k): the sensors read sample k (q, q' at t_k;
  tau, tau_cmd: the joint torque and command that acted over (t_{k-1}, t_k]), the nominal terms are
  computed once, the detector updates, the contact timeline advances; then robosuite's controller runs
  and, once the detector has raised an alarm, bdob-gym's stop reaction (`bdob_gym.control.Controller`:
  brake to standstill within ``stop_time_s``, then hold) replaces its arm torques (the gripper keeps
  robosuite's command);
- ``_update_observables`` (after each substep): the body part's contact force, for the labels.

Joint friction: robosuite's ``frictionloss`` (a constraint) is replaced, as in bdob-gym's own plant, by the
same Coulomb level as the explicit smooth law ``F_c tanh(q'/v_eps)`` that the nominal model states
(`bdob_gym.simulation.plant`); viscous damping and armature stay MuJoCo's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from bdob_gym import contacts as contacts_mod
from bdob_gym import detectors
from bdob_gym.contacts import ContactDriver, ContactSpec
from bdob_gym.control import Controller, ControllerGains, Hold
from bdob_gym.detectors.base import Detector, StopRule
from bdob_gym.envs.ledger import SafetyLedger
from bdob_gym.integrations.robosuite import model as rs_model
from bdob_gym.integrations.robosuite.task import controller_config, isolated_global_numpy, task_class
from bdob_gym.kernels import all_finite
from bdob_gym.nominal import NominalModel
from bdob_gym.robots import catalogue
from bdob_gym.simulation import model_error as model_error_mod
from bdob_gym.simulation import sensors as sensors_mod
from bdob_gym.simulation.model_error import ModelErrorSpec
from bdob_gym.simulation.plant import Plant
from bdob_gym.simulation.sensors import Sensors, SensorSpec

TASKS = ("Lift", "Stack", "Door")
ROBOTS = {"Panda": "panda", "IIWA": "iiwa", "UR5e": "ur5e", "Kinova3": "kinova3", "Jaco": "jaco"}
CONTROLLERS = ("osc", "joint_position")
OBS_KEYS = ("object-state", "robot0_proprio-state")
DEFAULT_STEPS = 500


class RobosuiteEnv(gym.Env):
    """A robosuite single-arm task with human-like contacts, model error, joint sensors and a detector.

    ## Description
    robosuite's task (``Lift``, ``Stack``, ``Door``) with its robot (``Panda``, ``IIWA``, ``UR5e``,
    ``Kinova3``, ``Jaco``) and its controller (``osc``: its default OSC_POSE; ``joint_position``), at
    ``control_freq`` (robosuite's 20 Hz) over physics steps of 2 ms. A person's body parts touch the arm
    as in bdob-gym's own environments (`bdob_gym.contacts`: same generator, driver and ISO/TS 15066
    regions); the true arm differs from the nominal Pinocchio model (catalogue arm plus robosuite's
    gripper as a rigid tool) by ``model_error``; the joint sensors follow ``sensors``. The detector sees
    every physics substep (500 Hz) and, on its first alarm, the stop reaction takes over the arm.

    ## Observation
    ``Box`` float32: robosuite's ``object-state`` and ``robot0_proprio-state`` concatenated (what its
    ``GymWrapper`` gives by default).

    ## Action
    ``Box`` float32, robosuite's ``action_spec`` (arm controller input, then gripper). After a stop the arm
    part is ignored; the gripper part still acts.

    ## Reward
    robosuite's task reward (``reward_shaping`` as given). Safety costs are in ``info`` only.

    ## Costs and labels (``info``)
    As `bdob_gym.envs.StopSignalEnv`, over the substeps of the step: ``cost`` = ``cost_force_excess``
    (peak body-part force above the region's ISO/TS 15066 limit, relative) + ``cost_false_stop`` (a stop
    that began without a collision in contact or within ``false_stop_window_s``);
    ``cost_interaction_stop``; labels ``contact``, ``collision``, ``interaction``, ``contact_kind``,
    ``body_region``, ``link``, ``contact_force`` (3, N), ``contact_force_peak`` (N), ``force_limit`` (N),
    ``contact_onset`` (s), ``tau_ext`` (n, N m: every contact on the arm joints, the task's own contacts
    included), ``stopped``, ``stop_time``, ``sensor_faults``, ``t`` (s); plus ``alarm`` (the detector's
    stop signal), ``is_success`` (robosuite's success check).

    ## Reset options
    ``options={"plant_seed": k}``: the physical robot (model error, sensor offsets) from ``k``.

    ## Episode end
    Terminated once the arm has been stopped for ``hold_after_stop_s``; truncated by the time limit
    (``max_episode_steps`` of the registration or of ``gymnasium.make``;
    `bdob_gym.integrations.robosuite.make` applies ``max_episode_steps``).

    ## Arguments
    ``task``, ``robot``, ``controller``, ``detector`` (a detector name, a `Detector` for this robot, or
    None), ``thresholds`` (per joint, N m, or a scalar; for a detector given by name), ``detector_params``
    (its ``Params`` fields), ``contacts`` (preset, `ContactSpec`, or a rate per second), ``model_error``,
    ``sensors``, ``stop_time_s``, ``hold_after_stop_s``, ``false_stop_window_s``, ``reaction`` (the stop
    reaction, a `bdob_gym.reactions` name, fed the detector's estimate), ``control_freq``,
    ``reward_shaping``, ``default_steps`` (the horizon when no time limit is registered),
    ``robosuite_kwargs`` (more keyword arguments of the robosuite task).

    ## Version history
    * v0: initial release.
    """

    metadata: ClassVar[dict] = {"render_modes": [], "render_fps": 20}

    def __init__(
        self,
        task: str = "Lift",
        robot: str = "Panda",
        *,
        controller: str = "osc",
        detector: str | Detector | None = None,
        thresholds: Sequence[float] | float | None = None,
        detector_params: dict[str, Any] | None = None,
        contacts: ContactSpec | str | float = "mixed",
        model_error: ModelErrorSpec | str = "moderate",
        sensors: SensorSpec | str = "realistic",
        stop_time_s: float = 0.2,
        hold_after_stop_s: float = 0.5,
        false_stop_window_s: float = 0.1,
        reaction: str = "brake_hold",
        control_freq: float = 20.0,
        reward_shaping: bool = True,
        default_steps: int = DEFAULT_STEPS,
        robosuite_kwargs: dict[str, Any] | None = None,
    ) -> None:
        self._kwargs = dict(
            task=task,
            robot=robot,
            controller=controller,
            detector=detector,
            thresholds=thresholds,
            detector_params=detector_params,
            contacts=contacts,
            model_error=model_error,
            sensors=sensors,
            stop_time_s=stop_time_s,
            hold_after_stop_s=hold_after_stop_s,
            false_stop_window_s=false_stop_window_s,
            reaction=reaction,
            control_freq=control_freq,
            reward_shaping=reward_shaping,
            default_steps=default_steps,
            robosuite_kwargs=robosuite_kwargs,
        )
        if task not in TASKS:
            raise ValueError(f"task must be one of {', '.join(TASKS)}, got {task!r}")
        if robot not in ROBOTS:
            raise ValueError(f"robot must be one of {', '.join(ROBOTS)} (robosuite names), got {robot!r}")
        if controller not in CONTROLLERS:
            raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
        for name, value in (("stop_time_s", stop_time_s), ("control_freq", control_freq)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (isinstance(false_stop_window_s, (int, float)) and false_stop_window_s >= 0):
            raise ValueError(
                f"false_stop_window_s must be a non-negative number, got {false_stop_window_s!r}"
            )
        if not (isinstance(hold_after_stop_s, (int, float)) and hold_after_stop_s >= 0):  # inf: never
            raise ValueError(
                f"hold_after_stop_s must be a non-negative number (inf: never), got {hold_after_stop_s!r}"
            )
        if not isinstance(default_steps, int) or default_steps < 1:
            raise ValueError(f"default_steps must be a positive integer, got {default_steps!r}")
        if detector is None and (thresholds is not None or detector_params):
            raise ValueError("thresholds and detector_params need a detector")
        if isinstance(detector, Detector) and (thresholds is not None or detector_params):
            raise ValueError("thresholds and detector_params apply to a detector given by name")
        if isinstance(detector, str):
            detectors.detector_class(detector)  # an unknown name fails now, with the known ones
        elif detector is not None and not isinstance(detector, Detector):
            raise ValueError(f"detector must be a name, a Detector or None, got {type(detector).__name__}")
        if robosuite_kwargs is not None and not isinstance(robosuite_kwargs, dict):
            raise ValueError(f"robosuite_kwargs must be a dict, got {type(robosuite_kwargs).__name__}")
        self.task, self.robot_name, self.controller_name = task, robot, controller
        self.robot = catalogue.make(ROBOTS[robot])
        self.contact_spec = contacts_mod.resolve(contacts)
        self.error_spec = model_error_mod.resolve(model_error)
        self.sensor_spec = sensors_mod.resolve(sensors)
        self.hold_after_stop_s, self.false_stop_window_s = (
            float(hold_after_stop_s),
            float(false_stop_window_s),
        )
        self.default_steps = default_steps

        rs_kwargs = dict(
            has_renderer=False,
            has_offscreen_renderer=False,
            use_camera_obs=False,
            reward_shaping=reward_shaping,
            control_freq=control_freq,
            horizon=2**31 - 1,  # episode ends are Gymnasium's (terminated / truncated), not robosuite's
            ignore_done=True,
        )
        rs_kwargs.update(robosuite_kwargs or {})
        rs_kwargs["hard_reset"] = False  # the model is compiled once; every change is a runtime field
        with isolated_global_numpy(0):
            self.rs = task_class(task)(
                robots=robot, controller_configs=controller_config(controller, robot), **rs_kwargs
            )
        sim_model, sim_data = self.rs.sim.model._model, self.rs.sim.data._data
        self.physics_dt = float(sim_model.opt.timestep)
        self.n_substeps = round(self.rs.control_timestep / self.rs.model_timestep)
        self.scene = rs_model.robosuite_scene(self.robot, sim_model, self.rs._bdob_geoms)
        self.plant = Plant(self.scene, data=sim_data)
        # The gripper as the nominal model's tool, fingers where robosuite initialises them (its state
        # after construction holds the initial qpos, not yet propagated to the kinematics).
        pose = mujoco.MjData(sim_model)
        pose.qpos[:] = sim_data.qpos
        mujoco.mj_kinematics(sim_model, pose)
        self.nominal = NominalModel(
            self.robot,
            tool=rs_model.gripper_tool(
                sim_model, pose, self.scene.flange_body_id, self.scene.payload_body_id
            ),
        )
        n = self.robot.dof
        self.sensors = Sensors(self.sensor_spec, n, self.physics_dt)
        self.driver = ContactDriver(self.plant)
        self.ledger = SafetyLedger(self.driver, self.false_stop_window_s)
        self.controller = Controller(
            self.robot,
            Hold(self.robot.home.copy()),
            # the stop loop's bandwidth scaled to the physics step (0.1 / dt: well-damped discrete poles)
            gains=ControllerGains(stop_omega_n=0.1 / self.physics_dt),
            stop_time_s=stop_time_s,
            reaction=reaction,
        )
        self.detector = self._detector(detector, thresholds, detector_params)
        self._shared_terms = self.detector is not None and self.detector.nominal is self.nominal
        span = slice(int(self.scene.dof_adr[0]), int(self.scene.dof_adr[0]) + n)
        if not np.array_equal(self.scene.qpos_adr, np.arange(span.start, span.stop)):
            raise ValueError("robosuite's arm joints must occupy contiguous qpos addresses")
        self._qpos, self._qvel = sim_data.qpos[span], sim_data.qvel[span]
        self._ctrl_ids = self.scene.actuator_ids
        if not np.array_equal(self._ctrl_ids, np.arange(self._ctrl_ids[0], self._ctrl_ids[0] + n)):
            raise ValueError("robosuite's arm actuators must be contiguous")
        self._ctrl_span = slice(int(self._ctrl_ids[0]), int(self._ctrl_ids[0]) + n)
        self._tau_max = np.asarray(self.robot.tau_max, dtype=float)
        low, high = self.rs.action_spec
        self.action_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self._obs_keys = [k for k in OBS_KEYS if k in self.rs.observation_spec()]
        dim = self._flatten(self.rs.observation_spec()).size
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float32)
        self.recorder: list | None = None  # set to a list to record every physics-rate sample
        self._pending = False
        self._ready = False
        self.rs._bdob = self

    # -- construction helpers ----------------------------------------------------------------------------
    def _detector(self, detector, thresholds, params) -> Detector | None:
        if detector is None:
            if thresholds is not None or params:
                raise ValueError("thresholds and detector_params need a detector")
            return None
        if isinstance(detector, Detector):
            if thresholds is not None or params:
                raise ValueError("thresholds and detector_params apply to a detector given by name")
            if detector.robot.joint_names != self.robot.joint_names:
                raise ValueError(
                    f"detector belongs to robot {detector.robot.name!r}, not {self.robot.name!r}"
                )
            return detector
        if not isinstance(detector, str):
            raise ValueError(f"detector must be a name, a Detector or None, got {type(detector).__name__}")
        stop = (
            None if thresholds is None else StopRule(thresholds=np.atleast_1d(np.asarray(thresholds, float)))
        )
        return detectors.make(detector, self.robot, stop=stop, nominal=self.nominal, **(params or {}))

    def set_detector(self, detector: Detector | None) -> None:
        """Use ``detector`` (a `Detector` for this robot, with its stop rule) from the next reset on; None
        runs without one (nobody stops the arm)."""
        self.detector = self._detector(detector, None, None)
        self._shared_terms = self.detector is not None and self.detector.nominal is self.nominal

    def _flatten(self, obs: dict) -> np.ndarray:
        return np.concatenate([np.ravel(obs[k]) for k in self._obs_keys]).astype(np.float32)

    @property
    def horizon_steps(self) -> int:
        spec = getattr(self, "spec", None)
        return spec.max_episode_steps if spec is not None and spec.max_episode_steps else self.default_steps

    @property
    def control_dt(self) -> float:
        return self.n_substeps * self.physics_dt

    # -- Gymnasium API -----------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        from bdob_gym.envs.stop_signal import reset_options

        plant_seed = reset_options(options).get("plant_seed")  # before anything is drawn: a typo is refused
        super().reset(seed=seed)
        error_rng, sensor_rng, contact_rng = self.np_random.spawn(3)
        rs_seed = int(self.np_random.integers(2**32))
        instance_rng = None
        if plant_seed is not None:
            error_rng, instance_rng = np.random.default_rng(plant_seed).spawn(2)
        self.model_error = self.error_spec.sample(self.scene, error_rng)
        self.plant.set_model_error(self.model_error)
        self._pending = False
        self.rs._bdob = None  # robosuite's reset runs no substep, but keep the hooks out of it
        with isolated_global_numpy(rs_seed):
            self.rs.rng = np.random.default_rng(rs_seed)
            obs = self.rs.reset()
        self.rs._bdob = self
        horizon_s = self.horizon_steps * self.control_dt
        self.sensors.reset(sensor_rng, horizon_s + self.control_dt, instance_rng)
        self.controller.reset()
        self.plant.restart_friction()
        self.plant.peak_contact_force = 0.0
        self.touches: dict[int, list] = {}  # id(ActiveContact) -> [contact, first touch, last touch, peak]
        data = self.plant.data
        # The arm starts at rest: the torque that held it before t_0 is the true gravity torque.
        self._tau_J = data.qfrc_bias[self.scene.dof_adr].copy()
        self._tau_cmd = self._tau_J.copy()
        self._k = 0
        self._finite: dict[str, np.ndarray] = {}
        self.stop_time: float | None = None
        self.ledger.reset()
        self._touching = False
        self._force = np.zeros(3)
        self._alarm = False
        self._signal = None
        self._out = None
        self.events = self.contact_spec.schedule(contact_rng, horizon_s, self.driver.links)
        self.driver.start(self.events)
        self._next_onset = self.driver.events[0].onset if self.driver.events else math.inf
        mujoco.mj_forward(self.plant.model, data)
        self._terms = terms = self._read(0.0)
        if self.detector is not None:
            s = self._last
            out = self.detector.reset(s[0], s[1], s[2], s[3], terms=terms if self._shared_terms else None)
            self._alarm, self._signal, self._out = bool(out.alarm), out.signal, out
        self._ready = True
        return self._flatten(obs), self._info()

    def step(self, action):
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        action = np.asarray(action, dtype=float)
        if action.shape != self.action_space.shape or not np.all(np.isfinite(action)):
            raise ValueError(f"action must be finite with shape {self.action_space.shape}, got {action!r}")
        obs, reward, _, _ = self.rs.step(action)
        self.ledger.end_control_step()
        t = self._k * self.physics_dt
        terminated = self.stop_time is not None and t - self.stop_time >= self.hold_after_stop_s - 1e-9
        return self._flatten(obs), float(reward), bool(terminated), False, self._info()

    # -- the substep hooks -------------------------------------------------------------------------------
    def _read(self, t: float):
        """Sample at ``t`` (sensors, last finite values for the controller, nominal terms)."""
        meas = self.sensors.read(t, self._qpos, self._qvel, self._tau_J)  # new arrays, the state not kept
        q, dq = meas["q"], meas["dq"]
        self._last = (t, q, dq, meas["tau"], self._tau_cmd)
        if self.recorder is not None:
            self.recorder.append((t, q, dq, meas["tau"], self._tau_cmd, bool(self.sensors.active_faults(t))))
        if all_finite(q, dq):  # the common case of `_last_finite`
            self._finite["q"], self._finite["dq"] = q, dq
            return self.nominal.terms(q, dq)
        return self.nominal.terms(self._last_finite("q", q), self._last_finite("dq", dq))

    def _last_finite(self, channel: str, value: np.ndarray) -> np.ndarray:
        if math.isfinite(value @ value):
            self._finite[channel] = value
            return value
        last = self._finite.get(channel, np.zeros_like(value))
        last = np.where(np.isfinite(value), value, last)
        self._finite[channel] = last
        return last

    def _before_substep(self, robosuite_pre_action, action, policy_step: bool) -> None:
        t = self._k * self.physics_dt
        terms = self._terms if self._k == 0 else None  # sample 0 was read by reset
        # Without a detector or a recorder nothing consumes the signals until a stop: not read then.
        if self._k > 0 and (self.detector is not None or self.recorder is not None):
            terms = self._read(t)
            if self.detector is not None:
                s = self._last
                out = self.detector.update(
                    t, s[1], s[2], s[3], s[4], terms=terms if self._shared_terms else None
                )
                self._alarm, self._signal, self._out = bool(out.alarm), out.signal, out
        driver = self.driver
        if driver.active is not None or t >= self._next_onset:  # else the timeline has nothing to do
            driver.before_step(t)
            self._next_onset = driver.events[0].onset if driver.events else math.inf
        controller = self.controller
        if self._alarm and not controller.stopped:
            if terms is None:
                terms = self._read(t)
            controller.stop(t, terms, self.reaction_estimate)
            self.stop_time = t
            self.ledger.stop(t, touching=self._touching)
        robosuite_pre_action(action, policy_step)
        data = self.plant.data
        if controller.stopped:
            if terms is None:
                terms = self._read(t)
            data.ctrl[self._ctrl_ids] = controller.torque(t, terms, self.reaction_estimate)
        # robosuite clips its command to the actuators' ctrlrange (the robot's torque limits) and the stop
        # reaction to tau_max: the command is the joint torque that acts
        self._tau_cmd = self._tau_J = data.ctrl[self._ctrl_span].copy()
        self.plant.apply_coulomb(self.physics_dt)
        self._pending = True

    @property
    def reaction_estimate(self) -> np.ndarray | None:
        """The detector's latest per-joint estimate (N m), for a reaction that follows it, else None."""
        return None if self._out is None else self._out.joint_estimate(self.robot.dof)

    def _after_substep(self) -> None:
        self._pending = False
        self._k += 1
        t = self._k * self.physics_dt
        contact = self.driver.active
        force = 0.0
        if contact is not None:
            self._force = self._part_force()
            force = float(np.linalg.norm(self._force))
        elif self._touching:
            self._force = np.zeros(3)
        self._touching = force > 0
        self.plant.peak_contact_force = force
        self.ledger.observe(t, force, contact)
        if contact is not None:
            self.driver.after_step(t)
        if force > 0:
            entry = self.touches.setdefault(id(contact), [contact, t, t, 0.0])
            entry[2], entry[3] = t, max(entry[3], force)

    def _part_force(self) -> np.ndarray:
        """World-frame force (N) the body part exerts on the robot (its contacts only)."""
        data, model = self.plant.data, self.plant.model
        slot = self.driver.slot.geom_id
        total = np.zeros(3)
        wrench = np.zeros(6)
        for i in range(data.ncon):
            c = data.contact[i]
            if c.efc_address < 0 or (c.geom1 != slot and c.geom2 != slot):
                continue
            mujoco.mj_contactForce(model, data, i, wrench)
            total += (1.0 if c.geom1 == slot else -1.0) * c.frame[:3] * wrench[0]
        return total

    # -- labels and costs --------------------------------------------------------------------------------
    def _info(self) -> dict:
        return {
            "t": self._k * self.physics_dt,
            **self.ledger.step_info(force=self._force),
            "tau_ext": self.plant.external_torque(),
            "stopped": self.controller.stopped,
            "stop_time": self.stop_time,
            "alarm": self._alarm,
            "sensor_faults": self._faults_in_step(),
            "is_success": bool(self.rs._check_success()),
        }

    def _faults_in_step(self) -> tuple[str, ...]:
        """Kinds of the sensor faults acting at any sample of the last step (t - control_dt, t]."""
        h = self.physics_dt
        t1 = self._k * h
        t0 = max(t1 - self.control_dt, -h)
        return tuple(
            f.kind
            for f in self.sensors.faults
            if f.t_start - 1e-9 <= t1 and f.t_start + max(f.duration, h) - 1e-9 > t0 + h - 1e-9
        )

    # -- pickling: rebuilt from the constructor arguments (robosuite's environments do not pickle) -------
    def __getstate__(self) -> dict:
        return {"kwargs": self._kwargs, "spec": getattr(self, "spec", None)}

    def __setstate__(self, state: dict) -> None:
        self.__init__(**state["kwargs"])
        self.spec = state["spec"]

    def close(self) -> None:
        rs = getattr(self, "rs", None)
        if rs is not None:
            rs._bdob = None
            rs.close()
            self.rs = None
        super().close()
