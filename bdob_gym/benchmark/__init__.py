"""The benchmark: versioned suites, the calibrate-record-replay-closed-loop protocol, and the leaderboard.

The names below load on first use, so that `bdob_gym.benchmark.matching` (and log scoring,
`bdob_gym.logs`) import no simulation stack."""

from __future__ import annotations

import importlib

_EXPORTS = {
    "LocalExecutor": "bdob_gym.benchmark.runner",
    "RayExecutor": "bdob_gym.benchmark.runner",
    "run": "bdob_gym.benchmark.runner",
    "Scenario": "bdob_gym.benchmark.suites",
    "Suite": "bdob_gym.benchmark.suites",
    "make": "bdob_gym.benchmark.suites",
    "names": "bdob_gym.benchmark.suites",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'bdob_gym.benchmark' has no attribute {name!r}")
