"""Recording episodes for detector tests."""

from __future__ import annotations

import numpy as np

from bdob_gym.control import PointToPoint
from bdob_gym.detectors import Recording
from bdob_gym.simulation import ArmSimulation

PAPER_MOVE_DEG = np.array([0, -30, -30, 30, -30, -30, 30])


def paper_cycle(robot) -> PointToPoint:
    """The paper's cycle (SPEC section 4) from the robot's home pose, 2 s each way."""
    n = robot.dof
    home = robot.home
    end = home + np.deg2rad(PAPER_MOVE_DEG[:n])
    return PointToPoint(np.array([home, end]), (2.0, 2.0), cycle=True)


def record(sim: ArmSimulation, steps: int, seed: int = 0, force=None):
    """Run ``sim`` for ``steps`` control steps; ``force(sim, k)`` may apply external wrenches.

    Returns the `Recording` and the true external torque (T x n)."""
    samples = [sim.reset(seed=seed)]
    for k in range(steps):
        if force is not None:
            force(sim, k)
        samples.append(sim.step())
    rec = Recording(
        t=np.array([s.signals.t for s in samples]),
        q=np.array([s.signals.q for s in samples]),
        dq=np.array([s.signals.dq for s in samples]),
        tau=np.array([s.signals.tau for s in samples]),
        tau_cmd=np.array([s.signals.tau_cmd for s in samples]),
    )
    truth = np.array([s.truth.tau_ext for s in samples])
    dq_true = np.array([s.truth.dq for s in samples])
    return rec, truth, dq_true
