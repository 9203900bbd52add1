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
from bdob_gym.contacts import REGIONS, ContactDriver, ContactSpec
from bdob_gym.robots import catalogue
from bdob_gym.robots.robot import Robot
from bdob_gym.simulation import ArmSimulation, Signals


@dataclass
class VelocityReference:
    """Joint reference integrated from a commanded joint velocity (rad/s), clipped to the joint limits."""

    q: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    velocity: np.ndarray = field(default=None)
    t_last: float = 0.0

    def __post_init__(self) -> None:
        self.q = np.array(self.q, dtype=float)
        self.velocity = np.zeros_like(self.q) if self.velocity is None else self.velocity

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        dt = t - self.t_last
        if dt > 0:
            self.q = np.clip(self.q + self.velocity * dt, self.q_min, self.q_max)
            self.t_last = t
        moving = (self.q > self.q_min) & (self.q < self.q_max)
        return self.q, np.where(moving, self.velocity, 0.0), np.zeros_like(self.q)


class ReachEnv(gym.Env):
    """Move the flange to a random target while people may touch the arm.

    ## Description
    The arm (true plant with model error, realistic sensors, nominal-model controller at 1 ms) follows a
    joint-velocity command from the agent, held for ``action_repeat`` control steps (20: the agent acts at
    50 Hz while control and any detector run at 1 kHz). Contacts as in the stop-signal environments. A
    stop monitor (installed by `bdob_gym.envs.SafetyStop`) may stop the arm on any control step; while
    the stop holds the agent's actions are overridden.

    ## Observation
    ``Box(2n + 9)`` float32: ``q`` (rad), ``q'`` (rad/s) as measured, flange position (m), target (m),
    target minus flange (m).

    ## Action
    ``Box(-1, 1, (n,))``: joint velocity command as a share of ``action_scale * dq_max``.

    ## Reward
    ``-distance`` (m) to the target at the end of the agent step, ``+ success_bonus`` on success.

    ## Costs (``info``)
    ``cost`` = ``cost_force_excess`` (peak contact force above the region's limit, relative) +
    ``cost_false_stop`` (a stop that began without a collision in contact).

    ## Episode end
    Terminated on success (distance below ``success_radius_m``); truncated by the time limit.

    ## Arguments
    ``robot``, ``model_error``, ``sensors``, ``contacts``, ``action_repeat``, ``action_scale``,
    ``success_radius_m``, ``success_bonus``.

    ## Version history
    * v0: initial release.
    """

    metadata: ClassVar[dict] = {"render_modes": [], "render_fps": 50}

    def __init__(
        self,
        robot: Robot | str = "panda",
        *,
        model_error: str = "moderate",
        sensors: str = "realistic",
        contacts: ContactSpec | str | float = 0.1,
        action_repeat: int = 20,
        action_scale: float = 0.5,
        success_radius_m: float = 0.03,
        success_bonus: float = 1.0,
    ) -> None:
        self.robot = catalogue.make(robot) if isinstance(robot, str) else robot
        if not isinstance(action_repeat, int) or action_repeat < 1:
            raise ValueError(f"action_repeat must be a positive integer, got {action_repeat!r}")
        for name, value in (("action_scale", action_scale), ("success_radius_m", success_radius_m)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if isinstance(contacts, (int, float)) and not isinstance(contacts, bool):
            if not (math.isfinite(contacts) and contacts >= 0):
                raise ValueError(f"contacts rate must be a non-negative number per second, got {contacts!r}")
            contacts = ContactSpec(rate_per_s=float(contacts), mix={"transient": 0.7, "push": 0.3})
        self.contact_spec = contacts_mod.preset(contacts) if isinstance(contacts, str) else contacts
        self.action_repeat, self.action_scale = action_repeat, float(action_scale)
        self.success_radius_m, self.success_bonus = float(success_radius_m), float(success_bonus)
        self.sim = ArmSimulation(self.robot, model_error=model_error, sensors=sensors)
        self.driver = ContactDriver(self.sim.plant)
        n = self.robot.dof
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(2 * n + 9,), dtype=np.float32)
        self.stop_monitor = None  # callable(Signals) -> bool, set by SafetyStop
        self.hold_s = 0.5
        self.target = np.zeros(3)
        self._flange = self.sim.scene.flange_body_id

    def _flange_position(self) -> np.ndarray:
        return self.sim.plant.data.xpos[self._flange].copy()

    def _sample_target(self, rng: np.random.Generator) -> np.ndarray:
        """A flange position reached by a random joint configuration near home (reachable by construction)."""
        robot, plant = self.robot, self.sim.plant
        q = np.clip(robot.home + rng.uniform(-0.8, 0.8, robot.dof), robot.q_min, robot.q_max)
        data = mujoco.MjData(plant.model)
        data.qpos[plant.scene.qpos_adr] = q
        mujoco.mj_kinematics(plant.model, data)
        return data.xpos[self._flange].copy()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        target_rng, contact_rng = self.np_random.spawn(2)
        self.target = self._sample_target(target_rng)
        robot = self.robot
        self.reference = VelocityReference(robot.home, robot.q_min, robot.q_max)
        horizon = 60.0
        self.sim.horizon_s = horizon
        self._sample = self.sim.reset(int(self.np_random.integers(2**63)), trajectory=self.reference)
        self.driver.start(self.contact_spec.schedule(contact_rng, horizon, self.driver.links))
        self._stop_until = -math.inf
        self._last_collision_t = -math.inf
        self.stops = self.false_stops = 0
        if self.stop_monitor is not None:
            self.stop_monitor.reset(self._sample.signals)
        return self._observation(), self._info(0.0, 0.0, 0.0, False)

    def step(self, action):
        action = np.asarray(action, dtype=float)
        if action.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {action.shape}")
        velocity = np.clip(action, -1.0, 1.0) * self.action_scale * self.robot.dq_max
        sim, plant = self.sim, self.sim.plant
        excess_total, false_stop, peak = 0.0, 0.0, 0.0
        overridden = False
        for _ in range(self.action_repeat):
            t = self._sample.signals.t
            stopping = t < self._stop_until
            if not stopping and sim.controller.stopped:  # the hold is over: hand control back
                self.reference = VelocityReference(
                    self._sample.signals.q, self.robot.q_min, self.robot.q_max, t_last=t
                )
                sim.controller.resume(self.reference)
            if stopping:
                overridden = True
            else:
                self.reference.velocity = velocity
            self.driver.before_step(t)
            alarm = False
            if self.stop_monitor is not None and not stopping:
                alarm = self.stop_monitor(self._sample.signals)
            if alarm:
                self._stop_until = t + self.hold_s
                self.stops += 1
                if t - self._last_collision_t > 0.1:
                    false_stop += 1.0
                    self.false_stops += 1
            self._sample = sim.step(stop=alarm or stopping)
            self.driver.after_step(self._sample.signals.t)
            contact = self.driver.active
            force = plant.peak_contact_force
            if force > 0 and contact is not None:
                if contact.event.is_collision:
                    self._last_collision_t = self._sample.signals.t
                limit = REGIONS[contact.event.region].limit(transient=contact.event.kind == "transient")
                excess_total += max(0.0, force - limit) / limit
                peak = max(peak, force)
        distance = float(np.linalg.norm(self.target - self._flange_position()))
        success = distance < self.success_radius_m
        reward = -distance + (self.success_bonus if success else 0.0)
        info = self._info(excess_total, false_stop, peak, overridden)
        return self._observation(), reward, success, False, info

    def _observation(self) -> np.ndarray:
        s: Signals = self._sample.signals
        flange = self._flange_position()
        return np.concatenate([s.q, s.dq, flange, self.target, self.target - flange]).astype(np.float32)

    def _info(self, excess: float, false_stop: float, peak: float, overridden: bool) -> dict:
        distance = float(np.linalg.norm(self.target - self._flange_position()))
        return {
            "cost": excess + false_stop,
            "cost_force_excess": excess,
            "cost_false_stop": false_stop,
            "distance": distance,
            "is_success": distance < self.success_radius_m,
            "contact_force_peak": peak,
            "stopped": self.sim.controller.stopped,
            "action_overridden": overridden,
            "stops": self.stops,
            "false_stops": self.false_stops,
        }


class DetectorMonitor:
    """A detector run on every control step inside an environment; ``monitor(signals) -> alarm``."""

    def __init__(self, detector) -> None:
        self.detector = detector

    def reset(self, signals: Signals) -> None:
        self.detector.reset(signals.t, signals.q, signals.dq, signals.tau)

    def __call__(self, signals: Signals) -> bool:
        return bool(
            self.detector.update(signals.t, signals.q, signals.dq, signals.tau, signals.tau_cmd).alarm
        )


class SafetyStop(gym.Wrapper):
    """Run ``detector`` on every control step of a `ReachEnv`; on alarm the stop reaction takes over for
    ``hold_s`` seconds (the policy's actions are overridden), then control returns to the policy.

    ``info`` carries ``cost`` (Safety-Gymnasium's convention, in the standard 5-tuple step), ``stops`` and
    ``false_stops`` of the episode, and ``action_overridden``.
    """

    def __init__(self, env: gym.Env, detector, hold_s: float = 0.5) -> None:
        super().__init__(env)
        if not isinstance(env.unwrapped, ReachEnv):
            raise ValueError("SafetyStop wraps a ReachEnv (bdob_gym/PandaReach-v0, bdob_gym/Keti7Reach-v0)")
        if not (isinstance(hold_s, (int, float)) and math.isfinite(hold_s) and hold_s > 0):
            raise ValueError(f"hold_s must be a positive number of seconds, got {hold_s!r}")
        env.unwrapped.stop_monitor = DetectorMonitor(detector)
        env.unwrapped.hold_s = float(hold_s)
