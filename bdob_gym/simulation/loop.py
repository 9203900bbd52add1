"""One simulated arm in closed loop: plant -> sensors -> nominal terms -> controller (+ stop) -> plant.

Timing (zero-order hold, docs/design.md): the controller runs every ``control_dt`` (default 1 ms), the
physics every ``physics_dt`` (default 0.1 ms). Sample k holds what a real controller has at t_k = k dt:
``q``, ``dq`` and ``tau`` measured at t_k, where ``tau`` is the joint torque that acted over (t_{k-1}, t_k],
and ``tau_cmd``, the torque the controller commanded for that same interval (zero at t_0). The stop
decision taken on sample k acts on the command for (t_k, t_{k+1}]. Ground truth travels beside the
signals in `Truth`, for scoring only.

Physics (``physics``): ``"reference"`` takes ``control_dt / physics_dt`` RK4 substeps every control step.
``"fast"`` takes one RK4 step of the whole control step while no body part is near the arm (``fine`` is
False; the contact driver sets it), with the controller's nominal terms from a MuJoCo copy of the nominal
model (`bdob_gym.simulation.compiled`), and the reference substeps while ``fine`` is True. `advance_free` runs
many free control steps in one compiled call, `advance_contact` those of a contact event
(`bdob_gym.simulation.compiled.contact`), with the same arithmetic as `step`.

The controller needs finite input: when a sensor fault makes a measurement NaN or infinite, the controller
(not the detector, which must see and report the fault) uses the last finite value of that channel.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np

from bdob_gym.control import Controller, ControllerGains, Hold, Trajectory
from bdob_gym.nominal import NominalModel, NominalTerms
from bdob_gym.reactions import Reaction
from bdob_gym.robots import catalogue
from bdob_gym.robots.robot import Robot
from bdob_gym.robots.scene import build_scene
from bdob_gym.simulation import model_error as model_error_mod
from bdob_gym.simulation import sensors as sensors_mod
from bdob_gym.simulation.model_error import CatalogueValues, ModelError, ModelErrorSpec
from bdob_gym.simulation.plant import Plant, restore_attributes, saved_attributes
from bdob_gym.simulation.sensors import Sensors, SensorSpec
from bdob_gym.truth import Signals, Truth

PHYSICS = ("reference", "fast")
CONTROLLER_MODELS = ("nominal", "true")


class Sample(NamedTuple):
    signals: Signals
    truth: Truth
    terms: NominalTerms


class ArmSimulation:
    """A catalogue arm with model error, imperfect sensors and a nominal-model controller.

    Args:
        robot: a `Robot` or a catalogue name.
        model_error: a `ModelErrorSpec` or a preset name (``exact``, ``moderate``, ``paper``, ``paper_sim``).
        sensors: a `SensorSpec` or a preset name (``ideal``, ``realistic``, ``faulty``).
        trajectory: the task reference; default: hold the home pose.
        control_dt: control period, s (default 1 ms).
        physics_dt: physics step, s (default 0.1 ms); ``control_dt`` must be a whole multiple of it.
        gains, controller_mode, stop_time_s, reaction: see `bdob_gym.control.Controller` (``reaction``:
            the stop reaction, a `bdob_gym.reactions` name or a `Reaction`; default ``brake_hold``).
        horizon_s: episode length over which the fault schedule is drawn, s.
        n_body_slots: body-part placeholders in the scene (`bdob_gym.robots.scene`).
        integrator: MuJoCo integrator, ``RK4`` (default; see `bdob_gym.robots.scene.build_scene`),
            ``Euler`` or ``implicitfast``.
        physics: ``"reference"`` (default: ``physics_dt`` substeps always) or ``"fast"`` (one step per
            control step away from contacts; see the module docstring).
        controller_model: the model the computed-torque controller runs on: ``"nominal"`` (default; the
            catalogue values, as a real controller knows them) or ``"true"`` (the plant's own parameters,
            model error included: M, C q' + G, viscous and Coulomb friction; a simulation-study setup in
            which only the observer's model is wrong). The detectors' terms (`Sample.terms`) are the
            nominal model's either way.
    """

    def __init__(
        self,
        robot: Robot | str,
        *,
        model_error: ModelErrorSpec | str = "exact",
        sensors: SensorSpec | str = "ideal",
        trajectory: Trajectory | None = None,
        control_dt: float = 1e-3,
        physics_dt: float = 1e-4,
        gains: ControllerGains | None = None,
        controller_mode: str = "computed_torque",
        stop_time_s: float = 0.2,
        horizon_s: float = 10.0,
        n_body_slots: int = 1,
        integrator: str = "RK4",
        physics: str = "reference",
        reaction: str | Reaction = "brake_hold",
        controller_model: str = "nominal",
    ) -> None:
        if physics not in PHYSICS:
            raise ValueError(f"physics must be one of {', '.join(PHYSICS)}, got {physics!r}")
        if controller_model not in CONTROLLER_MODELS:
            raise ValueError(
                f"controller_model must be one of {', '.join(CONTROLLER_MODELS)}, got {controller_model!r}"
            )
        if controller_model == "true" and controller_mode != "computed_torque":
            raise ValueError("controller_model='true' needs controller_mode='computed_torque'")
        self.robot = catalogue.make(robot) if isinstance(robot, str) else robot
        if not isinstance(self.robot, Robot):
            raise ValueError(f"robot must be a Robot or a catalogue name, got {robot!r}")
        self.error_spec = model_error_mod.resolve(model_error)
        self.sensor_spec = sensors_mod.resolve(sensors)
        for name, value in (("control_dt", control_dt), ("physics_dt", physics_dt), ("horizon_s", horizon_s)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
        ratio = control_dt / physics_dt
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"control_dt ({control_dt}) must be a whole multiple of physics_dt ({physics_dt})"
            )
        self.control_dt, self.physics_dt, self.horizon_s = (
            float(control_dt),
            float(physics_dt),
            float(horizon_s),
        )
        self.n_substeps = round(ratio)
        self.scene = build_scene(
            self.robot, timestep=physics_dt, n_body_slots=n_body_slots, integrator=integrator
        )
        self.plant = Plant(self.scene)
        self.nominal = NominalModel(self.robot)
        self.sensors = Sensors(self.sensor_spec, self.robot.dof, self.control_dt)
        self.controller = Controller(
            self.robot,
            trajectory or Hold(self.robot.home.copy()),
            gains=gains,
            mode=controller_mode,  # type: ignore[arg-type]
            stop_time_s=stop_time_s,
            M_home=self.nominal.mass_matrix(self.robot.home),
            reaction=reaction,
        )
        self.physics = physics
        self.controller_model = controller_model
        self.fine = False  # fast physics: take the reference substeps in this control step
        # the controller's own terms from a MuJoCo copy (fast physics: the compiled steps use it; a true-model
        # controller: the plant's parameters written into it at each reset)
        self._own_terms = physics == "fast" or controller_model == "true"
        if self._own_terms:
            from bdob_gym.simulation.compiled.mj_nominal import MjNominal

            n = self.robot.dof
            self.mj_nominal = MjNominal(self.robot)
            self._cM, self._ch, self._cfr, self._czero = (
                np.zeros((n, n)),
                np.zeros(n),
                np.zeros(n),
                np.zeros(n),
            )
        self.model_error: ModelError | None = None
        self.rng = np.random.default_rng(0)
        self.step_index = 0
        self._sample: Sample | None = None
        self._finite: dict[str, np.ndarray] = {}

    @property
    def time(self) -> float:
        return self.step_index * self.control_dt

    def reset(
        self,
        seed: int | None = None,
        *,
        model_error: ModelError | None = None,
        trajectory: Trajectory | None = None,
        plant_seed: int | None = None,
    ) -> Sample:
        """Draw the true plant and the sensors from ``seed`` and return the first sample (t = 0).

        ``plant_seed``, if given, draws the robot itself (model error, sensor offsets and gains) instead,
        so that episodes with different ``seed`` run on the same physical robot (calibrate on some, test
        on others). ``trajectory`` replaces the task reference from this episode on."""
        self.rng = np.random.default_rng(seed)
        error_rng, sensor_rng = self.rng.spawn(2)
        instance_rng = None
        if plant_seed is not None:
            error_rng, instance_rng = np.random.default_rng(plant_seed).spawn(2)
        if trajectory is not None:
            self.controller.task = trajectory
        self.model_error = model_error or self.error_spec.sample(self.scene, error_rng)
        self.plant.set_model_error(self.model_error)
        if self.controller_model == "true":
            self._controller_knows(self.model_error)
        q0, dq0, ddq0 = self.controller.task.sample(0.0)
        self.plant.reset(q0, dq0)
        self.controller.reset()
        # Steady start: the arm has been following its reference for long, so the torque that acted before
        # t_0 is the true inverse dynamics, and the controller's integral holds what the model lacks.
        tau0 = self.plant.inverse_dynamics(q0, dq0, ddq0)
        self.plant.tau_J[:] = tau0
        terms0 = self.nominal.terms(q0, dq0)
        if self.controller_model == "true":
            terms0 = self._controller_terms(terms0, q0, dq0)
        self.controller.settle(terms0, ddq0, tau0)
        self.sensors.reset(sensor_rng, self.horizon_s, instance_rng)
        self.step_index = 0
        self._finite = {}
        self._sample = self._read(tau_cmd=tau0.copy())
        return self._sample

    def step(self, stop: bool = False, estimate: np.ndarray | None = None) -> Sample:
        """Advance one control step; ``stop=True`` starts (or keeps) the stop reaction; ``estimate`` is the
        detector's latest external-torque estimate (N m per joint) for reactions that follow it, or None."""
        if self._sample is None:
            raise RuntimeError("call reset() before step()")
        t, terms = self._sample.signals.t, self._sample.terms
        if stop:
            self.controller.stop(t, terms, estimate)
        if self._own_terms and self.controller.mode == "computed_torque":
            # the same terms as the compiled free steps use, so both give the same trajectory
            terms = terms._replace(M=self._cM, Cdq=self._ch, G=self._czero, friction=self._cfr)
        tau_cmd = self.controller.torque(t, terms, estimate)
        if self.physics == "fast" and not self.fine:
            self.plant.step_coarse(tau_cmd, self.control_dt)
        else:
            self.plant.step(tau_cmd, self.n_substeps)
        self.step_index += 1
        self._sample = self._read(tau_cmd)
        return self._sample

    def can_advance_free(self) -> bool:
        """Whether `advance_free` applies now: fast physics, a law the compiled steps can run
        (`bdob_gym.control.Controller.tracking_law`: the computed-torque task, or a stop that tracks a
        braking reference), the next sample free of sensor faults (`free_steps`), not right after a reset,
        no body part placed."""
        return self.free_steps(1) == 1

    def free_steps(self, limit: int) -> int:
        """How many of the next ``limit`` control steps `advance_free` may take: 0 unless it applies now,
        else up to the next sample that a sensor fault changes other than by a settled drift's constant
        (`bdob_gym.simulation.sensors.Sensors.clean_samples`)."""
        if self.fine or self.plant.watch:
            return 0
        return self._compiled_steps(limit)

    def contact_steps(self, limit: int) -> int:
        """How many of the next ``limit`` control steps `advance_contact` may take: as `free_steps`, but
        with a body part placed (``plant.watch``) and no applied wrench."""
        from bdob_gym.simulation.compiled import contact as compiled

        if not (compiled.AVAILABLE and self.plant.watch and not self.plant._xfrc_set):
            return 0
        return self._compiled_steps(limit)

    def _compiled_steps(self, limit: int) -> int:
        if not (
            self.physics == "fast"
            and self._sample is not None
            and not self.plant._fresh
            and self.controller.tracking_law() is not None
            and np.isfinite(
                self._sample.signals.q @ self._sample.signals.q
                + self._sample.signals.dq @ self._sample.signals.dq
            )
        ):
            return 0
        return self.sensors.clean_samples(self.step_index, limit)

    def advance_free(self, steps: int, out: dict[str, np.ndarray], row: int) -> Sample:
        """Take ``steps`` control steps with no contact in compiled code
        (`bdob_gym.simulation.compiled.free.free_block`), the same arithmetic as ``steps`` calls of `step` on
        fast physics; sample ``k`` of the run goes to row
        ``row + k - 1`` of ``out``'s arrays ``q``, ``dq``, ``tau``, ``tau_cmd`` (measured) and ``true_q``,
        ``true_dq``. Requires ``free_steps(steps) == steps``: the samples are free of sensor faults but for
        the constants of settled drifts, which the compiled sensor model adds."""
        from bdob_gym.friction import COULOMB_VELOCITY
        from bdob_gym.simulation.compiled.free import free_block
        from bdob_gym.simulation.mujoco_versions import DISABLE_CONTACT
        from bdob_gym.simulation.sensors import NOISE_BLOCK

        if self.free_steps(steps) < steps:
            raise ValueError(f"advance_free({steps}): only {self.free_steps(steps)} free steps from here")
        plant, sensors, controller, nominal = self.plant, self.sensors, self.controller, self.mj_nominal
        model, data = plant.model, plant.data
        model.opt.timestep = self.control_dt
        model.opt.disableflags |= DISABLE_CONTACT
        law = controller.tracking_law()
        neg_coulomb = -plant.coulomb
        frictionless = not np.any(neg_coulomb)
        acc_factor = 0.5 * self.control_dt / COULOMB_VELOCITY
        q_m = np.array(self._sample.signals.q, dtype=float)
        dq_m = np.array(self._sample.signals.dq, dtype=float)
        mode = 0 if sensors._drive else 1
        drift_where, drift_value = sensors.settled_drift(self.step_index + 1)
        t_last = law.t_last
        done = 0
        while done < steps:
            if sensors._row == NOISE_BLOCK:
                if sensors._draws:
                    sensors._rng.standard_normal(out=sensors._noise)
                sensors._row = 0
            m = min(steps - done, NOISE_BLOCK - sensors._row)
            r = row + done
            t_last = free_block(
                m,
                self.step_index + done,
                self.control_dt,
                0.0 if t_last is None else t_last,
                t_last is not None,
                model._address,
                data._address,
                plant._ctrl,
                data.qpos,
                plant._qvel,
                plant._qacc,
                plant._applied,
                neg_coulomb,
                acc_factor,
                COULOMB_VELOCITY,
                frictionless,
                *law.reference_args(),
                controller._tau_max,
                law.integral,
                *nominal.args,
                nominal.damping,
                nominal.coulomb,
                sensors._noise,
                sensors._row,
                sensors._scales,
                mode,
                drift_where,
                drift_value,
                q_m,
                dq_m,
                self._cM,
                self._ch,
                self._cfr,
                out["q"][r : r + m],
                out["dq"][r : r + m],
                out["tau"][r : r + m],
                out["tau_cmd"][r : r + m],
                out["true_q"][r : r + m],
                out["true_dq"][r : r + m],
            )
            sensors._row += m
            done += m
        controller.compiled_to(t_last)
        last = row + steps - 1
        tau_cmd = out["tau_cmd"][last].copy()
        plant.tau_J[:] = tau_cmd
        plant.peak_contact_force = 0.0
        self.step_index += steps
        q_meas, dq_meas, tau_meas = out["q"][last].copy(), out["dq"][last].copy(), out["tau"][last].copy()
        sensors.skipped_to(self.time, q_meas, dq_meas, tau_meas)
        self._finite = {"q": q_meas, "dq": dq_meas}
        signals = Signals(
            t=self.time, dt=self.control_dt, q=q_meas, dq=dq_meas, tau=tau_meas, tau_cmd=tau_cmd
        )
        truth = Truth(
            q=plant.q,
            dq=plant.dq,
            tau_J=tau_cmd.copy(),
            tau_ext=np.zeros(self.robot.dof),
            faults=(),
            stopped=controller.stopped,
        )
        self._sample = Sample(signals=signals, truth=truth, terms=self.nominal.terms(q_meas, dq_meas))
        return self._sample

    def advance_contact(self, steps: int, out: dict[str, np.ndarray], row: int, contact: dict) -> Sample:
        """Take ``steps`` control steps of an active contact event in compiled code
        (`bdob_gym.simulation.compiled.contact.contact_block`), the same arithmetic as ``steps`` calls of
        `step` with the contact driver's ``before_step``/``needs_fine`` between them; ``contact`` holds the
        driver's `block_arrays`. Sample ``k`` of the run goes to row ``row + k - 1`` of ``out``'s arrays as in
        `advance_free`; ``out`` also takes ``tau_ext`` there and, from row 0, the per-step labels that
        `bdob_gym.simulation.plant.Plant._log_contacts` keeps: ``peak``, ``point``, ``force``, ``impulse``
        (per body),
        ``order`` (the bodies in first-touch order, -1 after), ``fine``. Requires
        ``contact_steps(steps) == steps``."""
        from bdob_gym.friction import COULOMB_VELOCITY
        from bdob_gym.simulation.compiled import contact as compiled
        from bdob_gym.simulation.mujoco_versions import DISABLE_CONTACT
        from bdob_gym.simulation.sensors import NOISE_BLOCK

        if self.contact_steps(steps) < steps:
            raise ValueError(f"advance_contact({steps}): only {self.contact_steps(steps)} steps from here")
        plant, sensors, controller, nominal = self.plant, self.sensors, self.controller, self.mj_nominal
        model, data = plant.model, plant.data
        model.opt.disableflags &= ~DISABLE_CONTACT
        law = controller.tracking_law()
        neg_coulomb = -plant.coulomb
        frictionless = not np.any(neg_coulomb)
        q_m = np.array(self._sample.signals.q, dtype=float)
        dq_m = np.array(self._sample.signals.dq, dtype=float)
        mode = 0 if sensors._drive else 1
        drift_where, drift_value = sensors.settled_drift(self.step_index + 1)
        kernel = plant.contact_kernel_arrays()
        state = np.array([float(contact["touched"]), plant.peak_contact_force, 0.0, 0.0, -1.0])
        state[2] = 1.0 if plant.approach_speed is None else 0.0
        nv = model.nv
        appr, appr_jacp, appr_qvel = np.zeros(6), np.zeros((3, nv)), np.zeros(nv)
        t_last = law.t_last
        done = 0
        while done < steps:
            if sensors._row == NOISE_BLOCK:
                if sensors._draws:
                    sensors._rng.standard_normal(out=sensors._noise)
                sensors._row = 0
            m = min(steps - done, NOISE_BLOCK - sensors._row)
            r, refs = row + done, contact["spring_ref"]
            state[4] = -1.0
            t_last = compiled.contact_block(
                m,
                self.step_index + done,
                self.control_dt,
                0.0 if t_last is None else t_last,
                t_last is not None,
                model._address,
                data._address,
                plant._ctrl,
                data.qpos,
                data.qvel,
                plant._qvel,
                plant._qacc,
                plant._applied,
                neg_coulomb,
                0.5 * plant.fine_dt / COULOMB_VELOCITY,
                0.5 * self.control_dt / COULOMB_VELOCITY,
                COULOMB_VELOCITY,
                frictionless,
                kernel["timestep"],
                self.n_substeps,
                plant.fine_dt,
                *law.reference_args(),
                controller._tau_max,
                law.integral,
                *nominal.args,
                nominal.damping,
                nominal.coulomb,
                sensors._noise,
                sensors._row,
                sensors._scales,
                mode,
                drift_where,
                drift_value,
                q_m,
                dq_m,
                self._cM,
                self._ch,
                self._cfr,
                compiled.LAYOUT,
                compiled.CONTACT_TYPES,
                kernel["slot_geom_of"],
                kernel["slot_dof"],
                kernel["slot_joint"],
                kernel["geom_bodyid"],
                data.xaxis,
                int(plant._dofs[0]),
                contact["transient"],
                contact["pair_geoms"],
                contact["slot_geom"],
                contact["watch_m"],
                model.qpos_spring,
                contact["spring_adr"],
                refs[done : done + m],
                state,
                plant.step_force,
                plant.step_point,
                kernel["wrench"],
                kernel["jacp"],
                kernel["qfrc"],
                kernel["impulse"],
                out["q"][r : r + m],
                out["dq"][r : r + m],
                out["tau"][r : r + m],
                out["tau_cmd"][r : r + m],
                out["true_q"][r : r + m],
                out["true_dq"][r : r + m],
                out["tau_ext"][r : r + m],
                out["peak"][done : done + m],
                out["point"][done : done + m],
                out["force"][done : done + m],
                out["impulse"][done : done + m],
                out["order"][done : done + m],
                out["fine"][done : done + m],
                appr,
                appr_jacp,
                appr_qvel,
            )
            if state[4] >= 0:  # the first touch's approach speed, as `Plant._log_contacts` computes it
                plant.approach_speed = float((appr[:3] - appr_jacp @ appr_qvel) @ appr[3:])
            sensors._row += m
            done += m
        controller.compiled_to(t_last)
        last = row + steps - 1
        tau_cmd = out["tau_cmd"][last].copy()
        plant.tau_J[:] = tau_cmd
        plant.peak_contact_force = float(state[1])
        order = out["order"][steps - 1]
        plant.step_impulse = {int(b): float(out["impulse"][steps - 1, b]) for b in order[order >= 0]}
        self.fine = bool(out["fine"][steps - 1])
        self.step_index += steps
        q_meas, dq_meas, tau_meas = out["q"][last].copy(), out["dq"][last].copy(), out["tau"][last].copy()
        sensors.skipped_to(self.time, q_meas, dq_meas, tau_meas)
        self._finite = {"q": q_meas, "dq": dq_meas}
        signals = Signals(
            t=self.time, dt=self.control_dt, q=q_meas, dq=dq_meas, tau=tau_meas, tau_cmd=tau_cmd
        )
        truth = Truth(
            q=plant.q,
            dq=plant.dq,
            tau_J=tau_cmd.copy(),
            tau_ext=out["tau_ext"][last].copy(),
            faults=(),
            stopped=controller.stopped,
        )
        self._sample = Sample(signals=signals, truth=truth, terms=self.nominal.terms(q_meas, dq_meas))
        return self._sample

    def save_state(self) -> tuple:
        """The simulation's whole changing state (plant, controller, sensors and its own); `restore_state`
        continues from it exactly, as often as wanted, on this same simulation."""
        own = saved_attributes(self, skip=("plant", "controller", "sensors"))
        return (
            own,
            self.plant.save_state(),
            saved_attributes(self.controller),
            saved_attributes(self.sensors),
        )

    def _controller_knows(self, error: ModelError) -> None:
        """The plant's true parameters into the controller's MuJoCo copy (``controller_model="true"``)."""
        own = self.mj_nominal
        if not hasattr(own, "catalogue"):
            own.catalogue = CatalogueValues.of(own.model)
        error.apply(own.scene, own.model, own.catalogue)
        mujoco.mj_setConst(own.model, own.data)
        own.damping[:] = own.model.dof_damping[own.scene.dof_adr]
        own.coulomb[:] = self.robot.frictionloss + error.coulomb

    def _controller_terms(self, terms: NominalTerms, q: np.ndarray, dq: np.ndarray) -> NominalTerms:
        """``terms`` as the controller sees them: the nominal model's, or its own copy's (see `step`)."""
        if not (self._own_terms and self.controller.mode == "computed_torque"):
            return terms
        M, h, fr = np.zeros_like(self._cM), np.zeros_like(self._ch), np.zeros_like(self._cfr)
        self.mj_nominal.terms(q, dq, M, h, fr)
        return terms._replace(M=M, Cdq=h, G=np.zeros_like(h), friction=fr)

    def restore_state(self, saved: tuple) -> None:
        own, plant, controller, sensors = saved
        restore_attributes(self, own)
        self.plant.restore_state(plant)
        restore_attributes(self.controller, controller)
        restore_attributes(self.sensors, sensors)

    def _read(self, tau_cmd: np.ndarray) -> Sample:
        t = self.time
        plant = self.plant
        q, dq = plant.q, plant.dq
        meas = self.sensors.read(t, q, dq, plant.tau_J)
        q_c, dq_c = self._last_finite("q", meas["q"]), self._last_finite("dq", meas["dq"])
        terms = self.nominal.terms(q_c, dq_c)
        if self._own_terms:
            self.mj_nominal.terms(q_c, dq_c, self._cM, self._ch, self._cfr)
        signals = Signals(
            t=t, dt=self.control_dt, q=meas["q"], dq=meas["dq"], tau=meas["tau"], tau_cmd=tau_cmd
        )
        truth = Truth(
            q=q,
            dq=dq,
            tau_J=plant.tau_J.copy(),
            tau_ext=plant.external_torque(),
            faults=tuple(self.sensors.active_faults(t)),
            stopped=self.controller.stopped,
        )
        return Sample(signals=signals, truth=truth, terms=terms)

    def _last_finite(self, channel: str, value: np.ndarray) -> np.ndarray:
        if math.isfinite(value @ value):  # the common case: nothing to replace
            self._finite[channel] = value
            return value
        last = self._finite.get(channel)
        if last is None:
            last = np.where(np.isfinite(value), value, 0.0)
        else:
            last = np.where(np.isfinite(value), value, last)
        self._finite[channel] = last
        return last
