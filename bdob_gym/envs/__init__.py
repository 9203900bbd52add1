"""Gymnasium environments of bdob-gym (registered on ``import bdob_gym``)."""

from bdob_gym.envs.policy import DetectorPolicy
from bdob_gym.envs.stop_signal import StopSignalEnv, split_observation

__all__ = ["DetectorPolicy", "StopSignalEnv", "split_observation"]
