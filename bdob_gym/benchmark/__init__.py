"""The benchmark: versioned suites, the calibrate-record-replay-closed-loop protocol, and the leaderboard."""

from bdob_gym.benchmark.runner import LocalExecutor, RayExecutor, run
from bdob_gym.benchmark.suites import Scenario, Suite, make, names

__all__ = ["LocalExecutor", "RayExecutor", "Scenario", "Suite", "make", "names", "run"]
