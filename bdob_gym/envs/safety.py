"""Collision-safe stops for the reach environments: a detector runs on every control step (1 kHz) inside
the environment, and its alarm starts the stop reaction, which overrides the policy while it holds.

`calibrate_stop` sets a detector's thresholds for one environment configuration the way the benchmark
does (`bdob_gym.detectors.calibrate`: 25 % above the collision-free peak), from collision-free episodes
of exploratory motion on the same physical robot (same ``robot_seed``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from bdob_gym import detectors
from bdob_gym.detectors.base import Detector, DetectorOutput, Recording, StopRule
from bdob_gym.envs.reach import ReachEnv
from bdob_gym.truth import Signals


class DetectorMonitor:
    """A detector run on every control step inside an environment; ``monitor(signals) -> alarm``.

    ``last`` is the latest `DetectorOutput`; ``faults`` counts the samples of the episode the detector
    flagged as sensor faults (each also raises the alarm: fail-safe)."""

    def __init__(self, detector: Detector) -> None:
        self.detector = detector
        self.last: DetectorOutput | None = None
        self.faults = 0

    def reset(self, signals: Signals) -> None:
        self.last = self.detector.reset(signals.t, signals.q, signals.dq, signals.tau)
        self.faults = 0

    def __call__(self, signals: Signals) -> bool:
        self.last = self.detector.update(signals.t, signals.q, signals.dq, signals.tau, signals.tau_cmd)
        self.faults += bool(self.last.fault)
        return bool(self.last.alarm)

    @property
    def estimate(self) -> np.ndarray | None:
        """The detector's latest per-joint external-torque estimate (N m), for a stop reaction that
        follows it; None for a scalar detector or before the first sample."""
        return None if self.last is None else self.last.joint_estimate(self.detector.robot.dof)


@dataclass
class SignalRecorder:
    """A monitor that never stops the arm and keeps every control step's signals (for calibration)."""

    rows: list[Signals] = field(default_factory=list)
    recordings: list[Recording] = field(default_factory=list)

    def reset(self, signals: Signals) -> None:
        self._flush()
        self.rows = [signals]

    def __call__(self, signals: Signals) -> bool:
        self.rows.append(signals)
        return False

    def _flush(self) -> None:
        if len(self.rows) > 1:
            self.recordings.append(
                Recording(
                    t=np.array([s.t for s in self.rows]),
                    q=np.array([s.q for s in self.rows]),
                    dq=np.array([s.dq for s in self.rows]),
                    tau=np.array([s.tau for s in self.rows]),
                    tau_cmd=np.array([s.tau_cmd for s in self.rows]),
                )
            )
        self.rows = []

    def finish(self) -> list[Recording]:
        self._flush()
        return self.recordings


class SafetyStop(gym.Wrapper):
    """Run ``detector`` on every control step of a `ReachEnv`; on alarm the stop reaction takes over for
    ``hold_s`` seconds (the policy's actions are overridden), then control returns to the policy.

    ``info`` carries ``cost`` (Safety-Gymnasium's convention, in the standard 5-tuple step), ``stops`` and
    ``false_stops`` of the episode, and ``action_overridden``.
    """

    def __init__(self, env: gym.Env, detector: Detector, hold_s: float = 0.5) -> None:
        super().__init__(env)
        if not isinstance(env.unwrapped, ReachEnv):
            raise ValueError("SafetyStop wraps a ReachEnv (bdob_gym/PandaReach-v0, bdob_gym/Keti7Reach-v0)")
        if not isinstance(detector, Detector):
            raise ValueError(f"detector must be a bdob_gym Detector, got {type(detector).__name__}")
        if not (isinstance(hold_s, (int, float)) and math.isfinite(hold_s) and hold_s > 0):
            raise ValueError(f"hold_s must be a positive number of seconds, got {hold_s!r}")
        self.detector, self.hold_s = detector, float(hold_s)
        self.monitor = DetectorMonitor(detector)
        env.unwrapped.set_stop_monitor(self.monitor, self.hold_s)

    def close(self) -> None:
        self.env.unwrapped.set_stop_monitor(None)
        super().close()


def exploration_actions(rng: np.random.Generator, steps: int, dof: int) -> np.ndarray:
    """Exploratory joint-velocity commands (steps, dof) in [-1, 1], each held for 1 to 25 agent steps:
    half of the segments a uniform draw, half saturated (every joint at full commanded speed, random
    sign), so that the calibration covers both abrupt changes and the fastest motions a trained policy
    makes (policies often saturate their actions)."""
    actions = np.empty((steps, dof))
    k = 0
    while k < steps:
        hold = int(rng.integers(1, 26))
        draw = rng.uniform(-1.0, 1.0, dof)
        actions[k : k + hold] = np.sign(draw) if rng.random() < 0.5 else draw
        k += hold
    return actions


def calibration_recordings(
    env_id: str = "bdob_gym/PandaReach-v0", episodes: int = 8, seed: int = 0, **env_kwargs
) -> list[Recording]:
    """Collision-free recordings of ``env_id`` (contacts off, otherwise ``env_kwargs``) under
    `exploration_actions`, each a full episode of the environment's time limit."""
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    env = gym.make(env_id, **{**env_kwargs, "contacts": "off"})
    recorder = SignalRecorder()
    base: ReachEnv = env.unwrapped
    base.set_stop_monitor(recorder)
    steps = env.spec.max_episode_steps or 200
    for i, rng in enumerate(np.random.default_rng(seed).spawn(episodes)):
        env.reset(seed=seed * 1000 + i)
        for action in exploration_actions(rng, steps, base.robot.dof):
            if env.step(action.astype(np.float32))[2]:
                break
    env.close()
    return recorder.finish()


def calibrate_stop(
    detector_name: str,
    env_id: str = "bdob_gym/PandaReach-v0",
    episodes: int = 8,
    seed: int = 0,
    **env_kwargs,
) -> Detector:
    """Detector ``detector_name`` for ``env_id``'s robot, with thresholds calibrated on
    `calibration_recordings` (margin 25 %, as in the benchmark)."""
    env_kwargs_robot = gym.spec(env_id).kwargs.get("robot")
    robot = env_kwargs.get("robot", env_kwargs_robot)
    detector = detectors.make(detector_name, robot)
    detectors.calibrate(detector, calibration_recordings(env_id, episodes, seed, **env_kwargs))
    return detector


def detector_with_thresholds(detector_name: str, robot: str, thresholds) -> Detector:
    """Detector ``detector_name`` for ``robot`` with saved ``thresholds`` (e.g. from a training run)."""
    return detectors.make(detector_name, robot, stop=StopRule(thresholds=np.asarray(thresholds, dtype=float)))
