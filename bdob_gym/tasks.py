"""Standard tasks as joint references: hold, the paper's 7-DOF cycle, and pick-and-place-like cycles.

Speed levels set the peak joint speed of every move as a share of the robot's joint speed limits
(``dq_max``): ``slow`` 20 %, ``normal`` 40 %, ``fast`` 70 %. A quintic move of length d over T seconds
peaks at 1.875 d / T, so T = 1.875 max_i(|d_i| / (share * dq_max_i)).
"""

from __future__ import annotations

import numpy as np

from bdob_gym.control import Hold, PointToPoint, Trajectory
from bdob_gym.robots.robot import Robot

SPEEDS = {"slow": 0.2, "normal": 0.4, "fast": 0.7}
PAPER_MOVE_DEG = np.array([0.0, -30.0, -30.0, 30.0, -30.0, -30.0, 30.0])
"""The paper's move (docs/paper.md, experiment case), end minus start, deg per joint."""
PAPER_MOVE_S = 2.0


def speed_share(speed: str) -> float:
    if speed not in SPEEDS:
        raise ValueError(f"unknown speed {speed!r}; known: {', '.join(SPEEDS)}")
    return SPEEDS[speed]


def hold(robot: Robot) -> Trajectory:
    """Hold the home pose (the paper's simulation case)."""
    return Hold(robot.home.copy())


def paper_cycle(robot: Robot, speed: str = "normal") -> PointToPoint:
    """The paper's experiment: from home by the table's move and back, 2000 ms each way at ``normal``
    (``slow`` 4 s, ``fast`` 1 s), repeated. Robots with fewer joints use the first entries; joint limits
    clip the end point."""
    speed_share(speed)  # validates the name
    scale = {"slow": 2.0, "normal": 1.0, "fast": 0.5}[speed]
    move = np.deg2rad(PAPER_MOVE_DEG[: robot.dof])
    if robot.dof > len(PAPER_MOVE_DEG):
        move = np.concatenate([move, np.zeros(robot.dof - len(PAPER_MOVE_DEG))])
    end = np.clip(robot.home + move, robot.q_min, robot.q_max)
    T = PAPER_MOVE_S * scale
    return PointToPoint(np.array([robot.home, end]), (T, T), cycle=True)


def move_duration(robot: Robot, start: np.ndarray, end: np.ndarray, speed: str) -> float:
    """Duration (s) of a quintic move whose fastest joint peaks at the speed level's share of dq_max."""
    share = speed_share(speed)
    return max(float(np.max(1.875 * np.abs(end - start) / (share * robot.dq_max))), 0.2)


def pick_place(
    robot: Robot, rng: np.random.Generator, speed: str = "normal", waypoints: int = 4
) -> PointToPoint:
    """A cycle home -> random waypoints -> home, drawn from ``rng``: each waypoint lies within +-0.6 rad of
    home and 10 % inside the joint limits (so it is reachable by construction, in joint space)."""
    if not isinstance(waypoints, int) or waypoints < 1:
        raise ValueError(f"waypoints must be a positive integer, got {waypoints!r}")
    margin = 0.1 * (robot.q_max - robot.q_min)
    low = np.maximum(robot.home - 0.6, robot.q_min + margin)
    high = np.minimum(robot.home + 0.6, robot.q_max - margin)
    points = [robot.home] + [rng.uniform(low, high) for _ in range(waypoints)]
    points = np.array(points)
    durations = tuple(
        move_duration(robot, points[i], points[(i + 1) % len(points)], speed) for i in range(len(points))
    )
    return PointToPoint(points, durations, cycle=True)


TASKS = ("hold", "paper_cycle", "pick_place")
