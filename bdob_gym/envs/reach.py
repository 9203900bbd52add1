"""Reach environments for reinforcement learning, with people around and an optional safety stop."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from bdob_gym import contacts as contacts_mod
from bdob_gym.contacts import ContactDriver, ContactSpec
from bdob_gym.envs.ledger import SafetyLedger
from bdob_gym.envs.rendering import ArmRenderer, check_render_mode
from bdob_gym.envs.stop_signal import reset_options
from bdob_gym.reactions import Reaction
from bdob_gym.robots import catalogue
from bdob_gym.robots.robot import Robot
from bdob_gym.simulation import ArmSimulation
from bdob_gym.truth import Signals


@dataclass
class VelocityReference:
    """Joint reference from a commanded joint velocity (rad/s), as a robot's velocity interface shapes it.

    The reference velocity v slews toward the command at most ``accel_max`` (rad/s^2) and is limited near
    the joint limits so that it can brake before them, |v| <= sqrt(2 a_max d) with d the distance to the
    limit ahead; q integrates v (trapezoidal) and q'' = dv/dt is the feed-forward. A velocity step would
    ask for an unbounded acceleration and saturate the drives (real arms reject such commands: Franka's
    velocity interface, for one, enforces acceleration and jerk limits)."""

    q: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    accel_max: np.ndarray
    velocity: np.ndarray = field(default=None)
    t_last: float = 0.0

    def __post_init__(self) -> None:
        self.q = np.array(self.q, dtype=float)
        self.velocity = np.zeros_like(self.q) if self.velocity is None else self.velocity
        self.v = np.zeros_like(self.q)
        self.a = np.zeros_like(self.q)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        dt = t - self.t_last
        if dt > 0:
            brake_up = np.sqrt(2.0 * self.accel_max * np.maximum(self.q_max - self.q, 0.0))
            brake_down = np.sqrt(2.0 * self.accel_max * np.maximum(self.q - self.q_min, 0.0))
            target = np.clip(self.velocity, -brake_down, brake_up)
            dv = np.clip(target - self.v, -self.accel_max * dt, self.accel_max * dt)
            self.q = np.clip(self.q + (self.v + 0.5 * dv) * dt, self.q_min, self.q_max)
            self.v, self.a = self.v + dv, dv / dt
            self.t_last = t
        return self.q, self.v, self.a


LIMIT_MARGIN_RAD = 0.05
# share of tau_max for the reference's acceleration: the rest is for gravity, coupling and feedback
ACCEL_TORQUE_SHARE = 0.3


class ReachEnv(gym.Env):
    """Move the flange to a random target while people may touch the arm.

    ## Description
    The arm (true plant with model error, realistic sensors, nominal-model controller at 1 ms) follows a
    joint-velocity command from the agent, held for ``action_repeat`` control steps (20: the agent acts at
    50 Hz while control and any detector run at 1 kHz), shaped as a velocity interface does
    (`VelocityReference`: acceleration at most ``dq_max / ramp_time_s`` and at most what 30 % of the
    torque limit gives the joint's inertia at home, braking before the joint limits). Contacts as in the
    stop-signal environments. A stop monitor (installed by `bdob_gym.envs.SafetyStop`) may stop the arm
    on any control step; while the stop holds the agent's actions are overridden. The physical robot
    (model error, sensor offsets and gains) is drawn once from ``robot_seed``, as a detector is calibrated
    for one robot; targets, contacts and sensor noise are drawn per episode from the reset seed.

    ## Observation
    ``Box(2n + 9)`` float32: ``q`` (rad), ``q'`` (rad/s) as measured, flange position (m), target (m),
    target minus flange (m).

    ## Action
    ``Box(-1, 1, (n,))``: joint velocity command as a share of ``action_scale * dq_max``.

    ## Reward
    ``-distance`` (m) to the target at the end of the agent step, ``+ success_bonus`` on success.

    ## Costs (``info``)
    ``cost`` = ``cost_force_excess`` (peak contact force above the region's ISO/TS 15066 limit, relative,
    summed over control steps) + ``cost_false_stop`` (stops that began with no collision in contact within
    ``false_stop_window_s``); ``cost_interaction_stop`` (stops during a guiding contact, not in ``cost``);
    with the labels of the stop-signal environment (``contact``, ``collision``, ``contact_kind``,
    ``force_limit``, ...). One ledger keeps them in every environment family
    (`bdob_gym.envs.ledger.SafetyLedger`).

    ## Episode statistics (``info``, running totals of the episode)
    ``stops``, ``false_stops``; ``collisions`` (collision contacts that touched the arm),
    ``collisions_stopped`` (of those, the ones during which, or within ``false_stop_window_s`` after
    which, a stop began), ``collisions_within_limit`` (peak force at most the region's limit),
    ``contact_force_max`` (N, largest contact force of the episode), ``time_s``.

    ## Reset options
    ``options={"plant_seed": k}`` runs the episode on the physical robot drawn from ``k`` instead of
    ``robot_seed``'s (None: ``robot_seed``'s), as in the stop-signal environments. ``k`` is a non-negative
    integer; any other key is a ValueError naming it (`bdob_gym.envs.stop_signal.reset_options`).

    ## Episode end
    Terminated on success (distance below ``success_radius_m``, 5 cm as in Gymnasium-Robotics' FetchReach
    and panda-gym's PandaReach); truncated by the time limit.

    ## Arguments
    ``robot``, ``model_error``, ``sensors``, ``contacts`` (preset, spec, or a rate per second of a 70/30
    mix of transient and push contacts), ``robot_seed`` (None: a new robot every episode),
    ``action_repeat``, ``action_scale``, ``ramp_time_s``, ``success_radius_m``, ``success_bonus``,
    ``false_stop_window_s``, ``integrator`` (``Euler`` by default: one dynamics evaluation per step
    against RK4's four; its phantom torque of about 4e-4 N m on an exact-model observer is four orders of
    magnitude below the stop thresholds), ``render_mode`` (``"rgb_array"``), ``render_size``.

    ## Version history
    * v0: initial release.
    """

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        robot: Robot | str = "panda",
        *,
        model_error: str = "moderate",
        sensors: str = "realistic",
        contacts: ContactSpec | str | float = 0.1,
        robot_seed: int | None = 0,
        action_repeat: int = 20,
        action_scale: float = 0.5,
        ramp_time_s: float = 0.2,
        success_radius_m: float = 0.05,
        success_bonus: float = 1.0,
        false_stop_window_s: float = 0.1,
        integrator: str = "Euler",
        reaction: str | Reaction = "brake_hold",
        render_mode: str | None = None,
        render_size: tuple[int, int] = (320, 240),
    ) -> None:
        self.robot = catalogue.make(robot) if isinstance(robot, str) else robot
        if not isinstance(action_repeat, int) or action_repeat < 1:
            raise ValueError(f"action_repeat must be a positive integer, got {action_repeat!r}")
        for name, value in (
            ("action_scale", action_scale),
            ("ramp_time_s", ramp_time_s),
            ("success_radius_m", success_radius_m),
            ("false_stop_window_s", false_stop_window_s),
        ):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if robot_seed is not None and not (isinstance(robot_seed, int) and robot_seed >= 0):
            raise ValueError(f"robot_seed must be a non-negative integer or None, got {robot_seed!r}")
        self.contact_spec = contacts_mod.resolve(contacts, mix={"transient": 0.7, "push": 0.3})
        self.robot_seed = robot_seed
        self.action_repeat, self.action_scale = action_repeat, float(action_scale)
        self.success_radius_m, self.success_bonus = float(success_radius_m), float(success_bonus)
        self.false_stop_window_s = float(false_stop_window_s)
        self.render_size = check_render_mode(render_mode, render_size)
        self.render_mode = render_mode
        self.sim = ArmSimulation(
            self.robot, model_error=model_error, sensors=sensors, integrator=integrator, reaction=reaction
        )
        self.driver = ContactDriver(self.sim.plant)
        self.ledger = SafetyLedger(self.driver, self.false_stop_window_s)
        # acceleration limits of the velocity interface: full speed within ramp_time_s, and at most the
        # acceleration a share of the drive's torque limit gives the joint's own inertia (armature included)
        home = self.sim.nominal.terms(self.robot.home, np.zeros(self.robot.dof))
        self.accel_max = np.minimum(
            np.asarray(self.robot.dq_max, dtype=float) / float(ramp_time_s),
            ACCEL_TORQUE_SHARE * np.asarray(self.robot.tau_max, dtype=float) / np.diag(home.M),
        )
        # the reference stays this far inside the joint limits, so that the arm never meets its end stops
        # (their constraint torque would be an external torque to every detector)
        margin = np.minimum(LIMIT_MARGIN_RAD, 0.25 * (self.robot.q_max - self.robot.q_min))
        self._soft_limits = (self.robot.q_min + margin, self.robot.q_max - margin)
        n = self.robot.dof
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(2 * n + 9,), dtype=np.float32)
        self.stop_monitor = None  # callable(Signals) -> bool with reset(Signals): `set_stop_monitor`
        self.hold_s = 0.5
        self.target = np.zeros(3)
        self._flange = self.sim.scene.flange_body_id
        self._renderer: ArmRenderer | None = None

    def _flange_position(self) -> np.ndarray:
        return self.sim.plant.data.xpos[self._flange].copy()

    def _sample_target(self, rng: np.random.Generator) -> np.ndarray:
        """A flange position reached by a random joint configuration near home (reachable by construction)."""
        robot, plant = self.robot, self.sim.plant
        q = np.clip(robot.home + rng.uniform(-0.8, 0.8, robot.dof), *self._soft_limits)
        data = mujoco.MjData(plant.model)
        data.qpos[plant.scene.qpos_adr] = q
        mujoco.mj_kinematics(plant.model, data)
        return data.xpos[self._flange].copy()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        plant_seed = reset_options(options).get("plant_seed")
        super().reset(seed=seed)
        target_rng, contact_rng = self.np_random.spawn(2)
        self.target = self._sample_target(target_rng)
        robot = self.robot
        self.reference = VelocityReference(robot.home, *self._soft_limits, self.accel_max)
        horizon = 60.0
        self.sim.horizon_s = horizon
        self._sample = self.sim.reset(
            int(self.np_random.integers(2**63)),
            trajectory=self.reference,
            plant_seed=self.robot_seed if plant_seed is None else plant_seed,
        )
        self.driver.start(self.contact_spec.schedule(contact_rng, horizon, self.driver.links))
        self._stop_until = -math.inf
        self.ledger.reset()
        self._alarm = False
        if self.stop_monitor is not None:
            self.stop_monitor.reset(self._sample.signals)
        return self._observation(), self._info(False)

    def set_stop_monitor(self, monitor, hold_s: float = 0.5) -> None:
        """Run ``monitor`` (``monitor(signals) -> alarm``, with ``reset(signals)``; e.g. a
        `bdob_gym.envs.safety.DetectorMonitor`) on every control step; its alarm starts the stop reaction,
        which overrides the policy for ``hold_s`` seconds. None: no monitor."""
        if not (isinstance(hold_s, (int, float)) and math.isfinite(hold_s) and hold_s > 0):
            raise ValueError(f"hold_s must be a positive number of seconds, got {hold_s!r}")
        self.stop_monitor, self.hold_s = monitor, float(hold_s)

    def step(self, action):
        action = np.asarray(action, dtype=float)
        # a NaN would reach MuJoCo, which zeroes the torques: the arm would fall limp without a word
        if action.shape != self.action_space.shape or not np.all(np.isfinite(action)):
            raise ValueError(f"action must be finite with shape {self.action_space.shape}, got {action!r}")
        velocity = np.clip(action, -1.0, 1.0) * self.action_scale * self.robot.dq_max
        sim, plant, driver, ledger = self.sim, self.sim.plant, self.driver, self.ledger
        overridden = False
        for _ in range(self.action_repeat):
            t = self._sample.signals.t
            stopping = t < self._stop_until
            if not stopping and sim.controller.stopped:  # the hold is over: hand control back
                self.reference = VelocityReference(
                    np.clip(self._sample.signals.q, *self._soft_limits),
                    *self._soft_limits,
                    self.accel_max,
                    t_last=t,
                )
                sim.controller.resume(self.reference)
            if stopping:
                overridden = True
            else:
                self.reference.velocity = velocity
            driver.before_step(t)
            # the detector's verdict on the latest sample acts on this control step (it runs on every
            # sample, also while a stop holds, as on a real arm; alarms during a hold are ignored)
            alarm, self._alarm = self._alarm and not stopping, False
            if alarm:
                self._stop_until = t + self.hold_s
                ledger.stop(t, touching=plant.peak_contact_force > 0)
            # a reaction that follows the detector's estimate gets the monitor's latest (None without one)
            self._sample = sim.step(
                stop=alarm or stopping, estimate=getattr(self.stop_monitor, "estimate", None)
            )
            if self.stop_monitor is not None:
                self._alarm = self.stop_monitor(self._sample.signals)
            driver.after_step(self._sample.signals.t)
            ledger.observe(self._sample.signals.t, plant.peak_contact_force, driver.active)
            ledger.end_control_step()
        distance = float(np.linalg.norm(self.target - self._flange_position()))
        success = distance < self.success_radius_m
        reward = -distance + (self.success_bonus if success else 0.0)
        info = self._info(overridden, distance)
        return self._observation(), reward, success, False, info

    def _observation(self) -> np.ndarray:
        s: Signals = self._sample.signals
        flange = self._flange_position()
        return np.concatenate([s.q, s.dq, flange, self.target, self.target - flange]).astype(np.float32)

    def _info(self, overridden: bool, distance: float | None = None) -> dict:
        if distance is None:
            distance = float(np.linalg.norm(self.target - self._flange_position()))
        return {
            **self.ledger.step_info(),
            "distance": distance,
            "is_success": distance < self.success_radius_m,
            "stopped": self.sim.controller.stopped,
            "action_overridden": overridden,
            **self.ledger.totals(),
            "time_s": self._sample.signals.t,
        }

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = ArmRenderer(self.sim.plant.model, self.render_size)
        goal = (self.target, self.success_radius_m, (0.1, 0.8, 0.1, 0.6))
        return self._renderer.render(self.sim.plant.data, markers=(goal,))

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()
