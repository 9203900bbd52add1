"""Benchmark suites: versioned lists of scenarios, so that a leaderboard entry names what it was scored on.

A scenario is one episode: robot, task, speed, model error, sensors, contacts, length, episode seed and
plant seed (which physical robot: its model-error draw and sensor offsets). Calibration scenarios
(collision-free, contacts off) are separate from test scenarios and use other episode seeds on the same
physical robot; detectors are calibrated per calibration key (robot, task, speed, model error, sensors,
plant seed), as one calibrates a real arm on its own collision-free motion.
"""

from __future__ import annotations

import hashlib
import itertools
from dataclasses import asdict, dataclass

CALIBRATION_SEED_OFFSET = 1_000_000


@dataclass(frozen=True)
class Scenario:
    """One episode of a suite (all fields are names of presets, so that a scenario is plain data)."""

    robot: str
    task: str
    speed: str
    model_error: str
    sensors: str
    contacts: str
    duration_s: float
    seed: int
    plant_seed: int
    split: str = "test"

    @property
    def calibration_key(self) -> str:
        """Episodes of one physical robot (same plant draw) on one task: calibrated together."""
        return f"{self.robot}|{self.task}|{self.speed}|{self.model_error}|{self.sensors}|{self.plant_seed}"

    @property
    def key(self) -> str:
        return f"{self.calibration_key}|{self.contacts}|{self.duration_s:g}|{self.seed}"

    def to_dict(self) -> dict:
        return asdict(self)


SPLITS = ("test", "val")
"""``test``: the episodes the leaderboard reports on; ``val``: other physical robots and episode seeds, on
which the threshold scale for each false-alarm budget is chosen (never on the test episodes)."""


@dataclass(frozen=True)
class Suite:
    """A named, versioned set of test scenarios plus the calibration scenarios they need."""

    name: str
    version: str
    description: str
    tests: tuple[Scenario, ...]
    calibration_episodes: int = 2
    calibration_s: float = 3.0
    closed_loop: str = "all"
    """Which episodes run closed loop: ``all`` with a collision, or ``quasi_static`` (see
    `bdob_gym.benchmark.runner`)."""

    def __post_init__(self) -> None:
        keys = [s.key for s in self.tests]
        if len(set(keys)) != len(keys):
            raise ValueError(f"suite {self.name!r} holds the same scenario twice")
        bad = {s.split for s in self.tests} - set(SPLITS)
        if bad:
            raise ValueError(f"suite {self.name!r}: unknown split(s) {sorted(bad)}; known: {SPLITS}")
        if self.closed_loop not in ("all", "quasi_static"):
            raise ValueError(f"closed_loop must be 'all' or 'quasi_static', got {self.closed_loop!r}")

    @property
    def has_validation(self) -> bool:
        return any(s.split == "val" for s in self.tests)

    def calibration(self) -> dict[str, tuple[Scenario, ...]]:
        """Collision-free scenarios per calibration key (seeds disjoint from every test seed)."""
        out: dict[str, tuple[Scenario, ...]] = {}
        for s in self.tests:
            if s.calibration_key in out:
                continue
            out[s.calibration_key] = tuple(
                Scenario(
                    s.robot,
                    s.task,
                    s.speed,
                    s.model_error,
                    s.sensors,
                    "off",
                    self.calibration_s,
                    CALIBRATION_SEED_OFFSET + 97 * i + s.seed % 97,
                    s.plant_seed,
                    s.split,
                )
                for i in range(self.calibration_episodes)
            )
        return out


def stable_seed(*parts) -> int:
    """A seed from names and numbers, the same in every process (unlike ``hash``)."""
    return int.from_bytes(hashlib.sha256("|".join(map(str, parts)).encode()).digest()[:4], "little")


def _grid(
    robots, tasks, speeds, errors, sensors, contacts, duration, seeds, split="test", repeats=1
) -> list[Scenario]:
    # Each scenario draws its own contacts, noise and faults (episode seed from all its fields); each
    # (robot, model error, sensors, seed) is one physical robot, calibrated on its own collision-free runs.
    # ``repeats`` > 1 gives that many episodes (other episode seeds) per physical robot and contact preset.
    return [
        Scenario(
            r,
            t,
            sp,
            e,
            se,
            c,
            duration,
            stable_seed(r, t, sp, e, se, c, seed, *((rep,) if rep else ())),
            stable_seed(r, e, se, seed),
            split,
        )
        for r, t, sp, e, se, c, seed, rep in itertools.product(
            robots, tasks, speeds, errors, sensors, contacts, seeds, range(repeats)
        )
    ]


def _task(robot: str) -> str:
    return {"planar2": "hold", "keti7": "paper_cycle"}.get(robot, "pick_place")


CATALOGUE = ("planar2", "keti7", "panda", "iiwa", "ur5e", "kinova3", "jaco")


def quick() -> Suite:
    """CI-sized, with the version-1 protocol: planar2 and keti7 with the paper's model errors, realistic
    sensors; test and validation physical robots; 4 s contact episodes and a 20 s collision-free one per
    physical robot; 20 s of collision-free calibration."""
    tests = []
    for robot in ("planar2", "keti7"):
        error = "paper" if robot == "keti7" else "paper_sim"
        common = ([robot], [_task(robot)], ["normal"], [error], ["realistic"])
        tests += _grid(*common, ["transient", "mixed"], 4.0, [1, 2])
        tests += _grid(*common, ["off"], 20.0, [1, 2])
        tests += _grid(*common, ["transient", "mixed"], 4.0, [101], split="val")
        tests += _grid(*common, ["off"], 20.0, [101], split="val")
    return Suite(
        "quick",
        "2",
        "CI-sized: planar2 and keti7, the paper's model errors, realistic sensors, transient and mixed "
        "contacts (4 s episodes) and collision-free motion (20 s), 2 test and 1 validation physical robots "
        "per arm, each calibrated on 20 s of its own collision-free motion",
        tuple(tests),
        calibration_episodes=1,
        calibration_s=20.0,
    )


def paper() -> Suite:
    tests = _grid(
        ["planar2"], ["hold"], ["normal"], ["paper_sim"], ["ideal"], ["paper_sim"], 2.0, range(1, 11)
    )
    tests += _grid(
        ["keti7"], ["paper_cycle"], ["normal"], ["paper"], ["realistic"], ["transient"], 8.0, range(1, 21)
    )
    return Suite(
        "paper",
        "1",
        "The paper's two cases: planar2 with a 5 kg unmodelled payload and a contact on "
        "link 1 at 1.005 s (10 seeds); keti7 on its cycle with the paper's model error and sensor "
        "offsets, transient human contacts (20 seeds of 8 s)",
        tuple(tests),
        calibration_episodes=5,
        calibration_s=8.0,
    )


def standard_v0() -> Suite:
    tests = []
    for robot in CATALOGUE:
        tests += _grid(
            [robot],
            [_task(robot)],
            ["normal"],
            ["exact", "moderate", "paper"],
            ["ideal", "realistic", "faulty"],
            ["transient", "quasi_static", "guiding"],
            3.0,
            [1],
        )
        tests += _grid(
            [robot], [_task(robot)], ["slow", "fast"], ["paper"], ["realistic"], ["transient"], 3.0, [1]
        )
    return Suite(
        "standard-v0",
        "0",
        "Every catalogue robot x model error (exact, moderate, paper) x sensors "
        "(ideal, realistic, faulty) x contacts (transient, quasi-static, guiding) at normal speed, "
        "plus slow and fast speeds with the paper error; 3 s episodes",
        tuple(tests),
    )


V1_ERRORS = ("exact", "moderate", "paper")
V1_SENSORS = ("ideal", "realistic", "faulty")
V1_CONTACTS = ("transient", "quasi_static", "mixed")
V1_CALIBRATION_S = 60.0
V1_FREE_S = 135.0


def standard_v1() -> Suite:
    """The headline suite (version 1 of the protocol, `bdob_gym.benchmark.runner`).

    Per catalogue robot and per model error x sensor preset (9 combinations): 3 test physical robots and
    1 validation physical robot, each calibrated on ``V1_CALIBRATION_S`` of its own collision-free motion
    on the same task, each with a ``V1_FREE_S`` collision-free episode (test: about an hour per robot) and
    one 6 s episode per contact preset (transient, quasi-static, mixed). Closed loop on the test episodes
    with a push or a clamp."""
    tests = []
    for robot in CATALOGUE:
        common = ([robot], [_task(robot)], ["normal"], V1_ERRORS, V1_SENSORS)
        tests += _grid(*common, V1_CONTACTS, 6.0, [1, 2, 3])
        tests += _grid(*common, ["off"], V1_FREE_S, [1, 2, 3])
        tests += _grid(*common, V1_CONTACTS, 6.0, [101], split="val")
        tests += _grid(*common, ["off"], V1_FREE_S, [101], split="val")
    return Suite(
        "standard-v1",
        "1",
        "Every catalogue robot x model error (exact, moderate, paper) x sensors (ideal, realistic, "
        "faulty): 3 test and 1 validation physical robots each, calibrated on 60 s of their own "
        "collision-free motion, each with 135 s of collision-free motion and 6 s episodes with transient, "
        "quasi-static and mixed contacts",
        tuple(tests),
        calibration_episodes=1,
        calibration_s=V1_CALIBRATION_S,
        closed_loop="quasi_static",
    )


def smoke() -> Suite:
    common = (["planar2"], ["hold"], ["normal"], ["paper_sim"], ["realistic"], ["transient"], 2.0)
    tests = _grid(*common, [1, 2]) + _grid(*common, [101], split="val")
    return Suite(
        "smoke",
        "2",
        "Test-sized: planar2 holding with the 5 kg payload, realistic sensors, transient "
        "contacts, 2 test and 1 validation seeds of 2 s",
        tuple(tests),
        calibration_episodes=1,
        calibration_s=2.0,
    )


def robosuite_v0() -> Suite:
    """robosuite's Lift, Stack and Door with Panda and UR5e (robosuite's OSC controller, its gripper in the
    nominal model), moderate model error, realistic sensors, transient contacts; recorded at robosuite's
    2 ms physics step (`bdob_gym.integrations.robosuite.bench`)."""
    tests = []
    for task in ("Lift", "Stack", "Door"):
        robots, task = ["panda", "ur5e"], f"robosuite/{task}"
        tests += _grid(robots, [task], ["normal"], ["moderate"], ["realistic"], ["transient"], 3.0, [1])
    return Suite(
        "robosuite-v0",
        "0",
        "robosuite tasks Lift, Stack, Door x robots Panda, UR5e (OSC, grippers modelled), moderate model "
        "error, realistic sensors, transient contacts, 1 seed of 3 s, 500 Hz",
        tuple(tests),
        calibration_episodes=1,
    )


SUITES = {
    "quick": quick,
    "paper": paper,
    "standard-v1": standard_v1,
    "standard-v0": standard_v0,
    "smoke": smoke,
    "robosuite-v0": robosuite_v0,
}


def make(name: str) -> Suite:
    """The suite called ``name`` (``quick``, ``paper``, ``standard-v1``, ``standard-v0``, ``smoke``,
    ``robosuite-v0``)."""
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; known suites: {', '.join(SUITES)}")
    return SUITES[name]()


def names() -> list[str]:
    return list(SUITES)
