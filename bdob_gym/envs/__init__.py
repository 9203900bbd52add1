"""Gymnasium environments of bdob-gym (registered on ``import bdob_gym``)."""

from bdob_gym.envs.policy import DetectorPolicy
from bdob_gym.envs.reach import DetectorMonitor, ReachEnv, SafetyStop
from bdob_gym.envs.stop_signal import StopSignalEnv, split_observation

__all__ = [
    "DetectorMonitor",
    "DetectorPolicy",
    "ReachEnv",
    "SafetyStop",
    "StopSignalEnv",
    "split_observation",
]
