"""A collision detector as the agent of a stop-signal environment."""

from __future__ import annotations

import numpy as np

from bdob_gym.detectors.base import Detector, DetectorOutput
from bdob_gym.envs.stop_signal import split_observation


class DetectorPolicy:
    """Turn a `Detector` into a stop-signal policy: ``action = policy(obs)`` (1 on alarm, latched).

    The time stamp is rebuilt from the observation's ``dt``; call `reset` with the first observation of
    every episode. `estimate` is the detector's latest per-joint external-torque estimate, for a stop
    reaction that follows it (``env.unwrapped.reaction_estimate = policy.estimate``).
    """

    def __init__(self, detector: Detector) -> None:
        self.detector = detector
        self.t = 0.0
        self.last: DetectorOutput | None = None
        self.stopped = False

    def reset(self, obs: np.ndarray) -> int:
        parts = split_observation(obs, self.detector.robot.dof)
        self.t, self.stopped = 0.0, False
        self.last = self.detector.reset(self.t, parts["q"], parts["dq"], parts["tau"])
        return self._act()

    def __call__(self, obs: np.ndarray) -> int:
        parts = split_observation(obs, self.detector.robot.dof)
        self.t += parts["dt"]
        self.last = self.detector.update(self.t, parts["q"], parts["dq"], parts["tau"], parts["tau_cmd"])
        return self._act()

    @property
    def estimate(self) -> np.ndarray | None:
        """The detector's last signal when it is one estimate per joint (N m), else None (a scalar
        detector, or before `reset`)."""
        return None if self.last is None else self.last.joint_estimate(self.detector.robot.dof)

    def _act(self) -> int:
        self.stopped = self.stopped or bool(self.last.alarm)
        return int(self.stopped)
