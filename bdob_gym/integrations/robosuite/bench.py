"""Benchmark scenarios on robosuite tasks (suite ``robosuite-v0``): recorded at the physics rate, scored by
the same runner, matching and metrics as bdob-gym's own scenarios.

A robosuite scenario names its task ``robosuite/<Task>`` and its robot by catalogue name (``panda``...).
The arm follows `WanderPolicy` (seeded by the scenario seed; ``speed`` scales it), so that detectors face
the model error of a moving arm; the open-loop recording runs without a detector, the closed loop with the
detector inside the environment stopping the arm on its first alarm. Environments are kept per
configuration and reused across episodes (reset, not rebuild).
"""

from __future__ import annotations

import math

import numpy as np

from bdob_gym.benchmark.suites import Scenario, contact_spec
from bdob_gym.detectors.base import Detector
from bdob_gym.integrations.robosuite.env import ROBOTS, RobosuiteEnv
from bdob_gym.integrations.robosuite.factory import record
from bdob_gym.nominal import NominalModel
from bdob_gym.robots.robot import Robot
from bdob_gym.truth import Contact, Episode

PREFIX = "robosuite/"
"""Task prefix of the scenarios that run here (the backend ``robosuite``, `bdob_gym.benchmark.backends`)."""
SPEEDS = {"slow": 0.25, "normal": 0.5, "fast": 1.0}
CATALOGUE_TO_ROBOSUITE = {v: k for k, v in ROBOTS.items()}
CACHED_ENVS = 4
"""Environments kept per process (each holds a compiled robosuite model, about 150 MB)."""
_ENVS: dict[tuple, RobosuiteEnv] = {}


def split(scenario: Scenario) -> tuple[str, str]:
    """robosuite task and robot names of ``scenario``."""
    if not scenario.task.startswith(PREFIX):
        raise ValueError(f"not a robosuite scenario: task {scenario.task!r} lacks the {PREFIX!r} prefix")
    if scenario.robot not in CATALOGUE_TO_ROBOSUITE:
        raise ValueError(
            f"robot {scenario.robot!r} has no robosuite counterpart: {', '.join(ROBOTS.values())}"
        )
    return scenario.task[len(PREFIX) :], CATALOGUE_TO_ROBOSUITE[scenario.robot]


def environment(scenario: Scenario) -> RobosuiteEnv:
    """The (cached) environment of ``scenario``'s configuration, without a detector."""
    task, robot = split(scenario)
    key = (task, robot, scenario.model_error, scenario.sensors, scenario.contacts, scenario.duration_s)
    if key not in _ENVS:
        if len(_ENVS) >= CACHED_ENVS:  # the least recently added goes
            _ENVS.pop(next(iter(_ENVS))).close()
        env = RobosuiteEnv(
            task,
            robot,
            model_error=scenario.model_error,
            sensors=scenario.sensors,
            contacts=contact_spec(scenario.contacts),
            hold_after_stop_s=math.inf,  # a stopped arm stays in the episode: later contacts still count
        )
        env.default_steps = max(1, round(scenario.duration_s / env.control_dt))
        _ENVS[key] = env
    return _ENVS[key]


def robot_and_nominal(scenario: Scenario) -> tuple[Robot, NominalModel]:
    """The catalogue arm and a nominal model (with robosuite's gripper as a tool) of ``scenario``."""
    env = environment(scenario)
    return env.robot, NominalModel(env.robot, tool=env.nominal.tool)


def run(scenario: Scenario, detector: Detector | None = None) -> Episode:
    """Run ``scenario``; with ``detector`` it stops the arm (closed loop)."""
    if scenario.speed not in SPEEDS:
        raise ValueError(f"speed must be one of {', '.join(SPEEDS)}, got {scenario.speed!r}")
    env = environment(scenario)
    env.set_detector(detector)
    try:
        rec, labels = record(
            env,
            scenario.seed,
            env.default_steps,
            plant_seed=scenario.plant_seed,
            speed=SPEEDS[scenario.speed],
        )
        touches = sorted(env.touches.values(), key=lambda e: e[1])
        stop_time = env.stop_time
    finally:
        env.set_detector(None)
    infos = labels["infos"]
    times = np.array([info["t"] for info in infos])
    tau_ext = np.array([info["tau_ext"] for info in infos])
    contacts = []
    for c, first, last, peak in touches:
        during = (times >= first - 1e-9) & (times <= last + 1e-9)
        contacts.append(
            Contact(
                kind=c.event.kind,
                region=c.event.region,
                link=c.event.link,  # the intended link: robosuite's contacts are not labelled by impulse
                onset=float(first),
                end=float(last),
                peak_force=float(peak),
                limit=c.event.force_limit,
                collision=c.event.is_collision,
                intended_link=c.event.link,
                tau_ext_peak=tuple(np.max(np.abs(tau_ext[during]), axis=0)) if during.any() else (),
            )
        )
    contacts = tuple(contacts)
    return Episode(
        recording=rec, contacts=contacts, sensor_fault=np.asarray(labels["fault"]), stop_time=stop_time
    )
