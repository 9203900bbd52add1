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
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

from bdob_gym.robots.registry import canonical_name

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

    def __post_init__(self) -> None:
        if not isinstance(self.robot, str) or not self.robot:
            raise ValueError(f"scenario robot must be a robot name or an MJCF path, got {self.robot!r}")
        # one spelling per robot ("IIWA" -> "iiwa"), so that keys and calibration groups match
        object.__setattr__(self, "robot", canonical_name(self.robot))

    @property
    def calibration_key(self) -> str:
        """Episodes of one physical robot (same plant draw) on one task: calibrated together."""
        return f"{self.robot}|{self.task}|{self.speed}|{self.model_error}|{self.sensors}|{self.plant_seed}"

    @property
    def key(self) -> str:
        return f"{self.calibration_key}|{self.contacts}|{self.duration_s:g}|{self.seed}"

    def to_dict(self) -> dict:
        return asdict(self)


BENCH_CONTACT_RATE = 1.0
"""Contacts per second of free time in benchmark episodes (presets with a fixed schedule keep theirs); the
first contact of an episode is certain, between 0.5 s and 1.0 s."""


def contact_spec(name: str):
    """The `bdob_gym.contacts.ContactSpec` of a scenario's contact preset ``name``, at the benchmark's
    contact rate."""
    import dataclasses

    from bdob_gym.contacts import preset as contact_preset

    spec = contact_preset(name)
    if spec.onsets is None and spec.rate_per_s > 0:
        spec = dataclasses.replace(spec, rate_per_s=BENCH_CONTACT_RATE, separation_s=0.8, first_jitter_s=0.5)
    return spec


SPLITS = ("test", "val")
CLOSED_LOOP = ("all", "quasi_static")
"""Values of `Suite.closed_loop`."""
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
    stop_budget: float | None = None
    """None: the closed loop stops the arm at the calibrated thresholds (version 1). A false-alarm budget
    (per hour): at the operating point of that budget, the scale chosen on the validation episodes of each
    sensor preset, so that harm is measured where detection is (`runner`, version 1.1)."""
    reactions: tuple[str, ...] = ()
    """Stop reactions every run of the suite scores beside the default (``brake_hold``)."""
    monitored_sensors: tuple[str, ...] = ()
    """Sensor presets on whose episodes every detector is also scored with the shared sensor-fault
    monitor, as ``NAME+monitor`` (`bdob_gym.detectors.registry.MONITORED`)."""

    def __post_init__(self) -> None:
        if (
            not isinstance(self.name, str)
            or not self.name
            or len(self.name) > 100
            or not self.name.isprintable()
            or any(c in self.name for c in "|`<>")
        ):
            raise ValueError(
                f"suite name must be 1-100 printable characters without | ` < > (it heads Markdown tables), "
                f"got {self.name!r}"
            )
        keys = [s.key for s in self.tests]
        if len(set(keys)) != len(keys):
            raise ValueError(f"suite {self.name!r} holds the same scenario twice")
        _one_name_per_arm(self.name, {s.robot for s in self.tests})
        bad = {s.split for s in self.tests} - set(SPLITS)
        if bad:
            raise ValueError(f"suite {self.name!r}: unknown split(s) {sorted(bad)}; known: {SPLITS}")
        if self.closed_loop not in CLOSED_LOOP:
            raise ValueError(f"closed_loop must be 'all' or 'quasi_static', got {self.closed_loop!r}")
        if self.stop_budget is not None and not (0 < self.stop_budget < 1e6):
            raise ValueError(
                f"stop_budget must be a false-alarm rate in (0, 1e6) per hour, got {self.stop_budget!r}"
            )
        if self.stop_budget is not None and not self.has_validation:
            raise ValueError(
                f"suite {self.name!r}: stop_budget needs validation scenarios to choose the scale on"
            )

    def detectors_for(self, scenario: Scenario, names: list[str]) -> list[str]:
        """The detectors scored on ``scenario``: ``names``, and on a monitored sensor preset each of them
        with the monitor as well."""
        if scenario.sensors not in self.monitored_sensors:
            return list(names)
        from bdob_gym.detectors.registry import MONITORED, split_monitored

        extra = [f"{n}{MONITORED}" for n in names if not split_monitored(n)[1]]
        return list(names) + [n for n in extra if n not in names]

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


def _one_name_per_arm(suite: str, specs: set[str]) -> None:
    """Refuse a suite that names one arm twice (by its catalogue name and by its file, say): its episodes
    would be counted twice, as two robots."""
    from bdob_gym.robots.registry import resolve

    seen: dict[Path, str] = {}
    for spec in sorted(specs):
        try:
            path = Path(resolve(spec).mjcf_path).resolve()
        except ValueError:  # a backend's robot (robosuite's tasks): named by the backend alone
            continue
        if path in seen:
            raise ValueError(
                f"suite {suite!r} names one arm twice: {seen[path]!r} and {spec!r} are both {path}; name it "
                "once"
            )
        seen[path] = spec


def stable_seed(*parts) -> int:
    """A seed from names and numbers, the same in every process (unlike ``hash``)."""
    return int.from_bytes(hashlib.sha256("|".join(map(str, parts)).encode()).digest()[:4], "little")


def _grid(
    robots,
    tasks,
    speeds,
    errors,
    sensors,
    contacts,
    duration,
    seeds,
    split="test",
    repeats=1,
    seed_names=None,
) -> list[Scenario]:
    # Each scenario draws its own contacts, noise and faults (episode seed from all its fields); each
    # (robot, model error, sensors, seed) is one physical robot, calibrated on its own collision-free runs.
    # ``repeats`` > 1 gives that many episodes (other episode seeds) per physical robot and contact preset.
    # ``seed_names``: the name that seeds a robot's episodes in place of how it is given (an MJCF path
    # seeds by the robot's name, so that the episodes do not depend on where the file lies).
    seed_names = seed_names or {}
    return [
        Scenario(
            r,
            t,
            sp,
            e,
            se,
            c,
            duration,
            stable_seed(seed_names.get(r, r), t, sp, e, se, c, seed, *((rep,) if rep else ())),
            stable_seed(seed_names.get(r, r), e, se, seed),
            split,
        )
        for r, t, sp, e, se, c, seed, rep in itertools.product(
            robots, tasks, speeds, errors, sensors, contacts, seeds, range(repeats)
        )
    ]


def _task(robot: str) -> str:
    return {"planar2": "hold", "keti7": "paper_cycle"}.get(robot, "pick_place")


def _paper_error(robot: str) -> str:
    """The paper's model error for an arm: its simulation case's 5 kg payload on planar2, its experiment's
    30 % mass and inertia error (with friction and rotor inertia) on every other arm."""
    return "paper_sim" if robot == "planar2" else "paper"


CATALOGUE = ("planar2", "keti7", "panda", "iiwa", "ur5e", "kinova3", "jaco")

SeedNames = dict[str, str] | None


@dataclass(frozen=True)
class Template:
    """A suite as a recipe per robot: the named suite applies it to its catalogue robots, `for_robot` to
    any arm.

    Attributes:
        name, version: of the named suite (a suite on another arm keeps the version).
        robots: the named suite's robots.
        tests: the scenarios of one robot: ``tests(robot, seed_names)`` (see `_grid`).
        description: of the named suite.
        per_robot: the description of the suite on one arm, with ``{robot}`` for its name.
        calibration_episodes, calibration_s, closed_loop, stop_budget, reactions, monitored_sensors: as in
            `Suite`.
    """

    name: str
    version: str
    robots: tuple[str, ...]
    tests: Callable[[str, SeedNames], list[Scenario]]
    description: str
    per_robot: str
    calibration_episodes: int = 2
    calibration_s: float = 3.0
    closed_loop: str = "all"
    stop_budget: float | None = None
    reactions: tuple[str, ...] = ()
    monitored_sensors: tuple[str, ...] = ()

    def suite(
        self,
        robots: tuple[str, ...] | None = None,
        seed_names: SeedNames = None,
        name: str | None = None,
        description: str | None = None,
    ) -> Suite:
        """The suite on ``robots`` (default: the named suite's)."""
        tests: list[Scenario] = []
        for robot in self.robots if robots is None else robots:
            tests += self.tests(robot, seed_names)
        return Suite(
            name or self.name,
            self.version,
            description or self.description,
            tuple(tests),
            calibration_episodes=self.calibration_episodes,
            calibration_s=self.calibration_s,
            closed_loop=self.closed_loop,
            stop_budget=self.stop_budget,
            reactions=self.reactions,
            monitored_sensors=self.monitored_sensors,
        )


def _quick_tests(robot: str, seed_names: SeedNames = None) -> list[Scenario]:
    common = ([robot], [_task(robot)], ["normal"], [_paper_error(robot)], ["realistic"])
    tests = _grid(*common, ["transient", "mixed"], 4.0, [1, 2], seed_names=seed_names)
    tests += _grid(*common, ["off"], 20.0, [1, 2], seed_names=seed_names)
    tests += _grid(*common, ["transient", "mixed"], 4.0, [101], split="val", seed_names=seed_names)
    tests += _grid(*common, ["off"], 20.0, [101], split="val", seed_names=seed_names)
    return tests


QUICK = Template(
    "quick",
    "2",
    ("planar2", "keti7"),
    _quick_tests,
    "CI-sized: planar2 and keti7, the paper's model errors, realistic sensors, transient and mixed "
    "contacts (4 s episodes) and collision-free motion (20 s), 2 test and 1 validation physical robots "
    "per arm, each calibrated on 20 s of its own collision-free motion",
    "CI-sized, on {robot}: the paper's model error, realistic sensors, transient and mixed contacts (4 s "
    "episodes) and collision-free motion (20 s), 2 test and 1 validation physical robots, each calibrated "
    "on 20 s of its own collision-free motion",
    calibration_episodes=1,
    calibration_s=20.0,
)


def quick() -> Suite:
    """CI-sized, with the version-1 protocol: planar2 and keti7 with the paper's model errors, realistic
    sensors; test and validation physical robots; 4 s contact episodes and a 20 s collision-free one per
    physical robot; 20 s of collision-free calibration."""
    return QUICK.suite()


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


def _standard_v0_tests(robot: str, seed_names: SeedNames = None) -> list[Scenario]:
    tests = _grid(
        [robot],
        [_task(robot)],
        ["normal"],
        ["exact", "moderate", "paper"],
        ["ideal", "realistic", "faulty"],
        ["transient", "quasi_static", "guiding"],
        3.0,
        [1],
        seed_names=seed_names,
    )
    tests += _grid(
        [robot],
        [_task(robot)],
        ["slow", "fast"],
        ["paper"],
        ["realistic"],
        ["transient"],
        3.0,
        [1],
        seed_names=seed_names,
    )
    return tests


STANDARD_V0 = Template(
    "standard-v0",
    "0",
    CATALOGUE,
    _standard_v0_tests,
    "Every catalogue robot x model error (exact, moderate, paper) x sensors "
    "(ideal, realistic, faulty) x contacts (transient, quasi-static, guiding) at normal speed, "
    "plus slow and fast speeds with the paper error; 3 s episodes",
    "{robot} x model error (exact, moderate, paper) x sensors (ideal, realistic, faulty) x contacts "
    "(transient, quasi-static, guiding) at normal speed, plus slow and fast speeds with the paper error; "
    "3 s episodes",
)


def standard_v0() -> Suite:
    return STANDARD_V0.suite()


V1_ERRORS = ("exact", "moderate", "paper")
V1_SENSORS = ("ideal", "realistic", "faulty")
V1_CONTACTS = ("transient", "quasi_static", "mixed")
V1_CALIBRATION_S = 60.0
V1_FREE_S = 135.0


def _standard_v1_tests(robot: str, seed_names: SeedNames = None) -> list[Scenario]:
    common = ([robot], [_task(robot)], ["normal"], V1_ERRORS, V1_SENSORS)
    tests = _grid(*common, V1_CONTACTS, 6.0, [1, 2, 3], seed_names=seed_names)
    tests += _grid(*common, ["off"], V1_FREE_S, [1, 2, 3], seed_names=seed_names)
    tests += _grid(*common, V1_CONTACTS, 6.0, [101], split="val", seed_names=seed_names)
    tests += _grid(*common, ["off"], V1_FREE_S, [101], split="val", seed_names=seed_names)
    return tests


STANDARD_V1 = Template(
    "standard-v1",
    "1",
    CATALOGUE,
    _standard_v1_tests,
    "Every catalogue robot x model error (exact, moderate, paper) x sensors (ideal, realistic, "
    "faulty): 3 test and 1 validation physical robots each, calibrated on 60 s of their own "
    "collision-free motion, each with 135 s of collision-free motion and 6 s episodes with transient, "
    "quasi-static and mixed contacts",
    "{robot} x model error (exact, moderate, paper) x sensors (ideal, realistic, faulty): 3 test and 1 "
    "validation physical robots each, calibrated on 60 s of their own collision-free motion, each with "
    "135 s of collision-free motion and 6 s episodes with transient, quasi-static and mixed contacts",
    calibration_episodes=1,
    calibration_s=V1_CALIBRATION_S,
    closed_loop="quasi_static",
)


def standard_v1() -> Suite:
    """The headline suite (version 1 of the protocol, `bdob_gym.benchmark.runner`).

    Per catalogue robot and per model error x sensor preset (9 combinations): 3 test physical robots and
    1 validation physical robot, each calibrated on ``V1_CALIBRATION_S`` of its own collision-free motion
    on the same task, each with a ``V1_FREE_S`` collision-free episode (test: about an hour per robot) and
    one 6 s episode per contact preset (transient, quasi-static, mixed). Closed loop on the test episodes
    with a push or a clamp."""
    return STANDARD_V1.suite()


V11_SENSORS = ("realistic", "ideal", "faulty_rare", "faulty")
V11_TEST_SEEDS = (1, 2, 3)
V11_VAL_SEEDS = (101, 102, 103)
V11_FREE_S = {"realistic": (572.0, 3), "ideal": (180.0, 1), "faulty_rare": (240.0, 1), "faulty": (60.0, 1)}
"""Collision-free test episodes per physical robot: (length s, how many): 30.0 h in ``realistic`` over the
catalogue (7 arms x 3 model errors x 3 robots x 3 episodes of 572 s; episodes stay within the 600 s that
a suite file allows, for memory), 3.15 h in ``ideal``, 4.2 h in ``faulty_rare`` and 1.05 h in ``faulty``."""
V11_VAL_FREE_S = {"realistic": 200.0, "ideal": 180.0, "faulty_rare": 180.0, "faulty": 60.0}
"""Collision-free validation episode per physical robot, s: at least 3 h per preset (3.5 h in ``realistic``;
zero false alarms in 3 h bound the rate below 1 per hour), except the ``faulty`` stress test (1.05 h)."""
V11_CALIBRATION = (2, 30.0)
"""Calibration per physical robot: two collision-free episodes of 30 s, other seeds, so other task cycles
(pick-and-place draws its waypoints per episode)."""
V11_STOP_BUDGET = 10.0


def _standard_v11_tests(robot: str, seed_names: SeedNames = None) -> list[Scenario]:
    tests = []
    for sensors in V11_SENSORS:
        common = ([robot], [_task(robot)], ["normal"], V1_ERRORS, [sensors])
        tests += _grid(*common, V1_CONTACTS, 6.0, V11_TEST_SEEDS, seed_names=seed_names)
        length, repeats = V11_FREE_S[sensors]
        tests += _grid(*common, ["off"], length, V11_TEST_SEEDS, repeats=repeats, seed_names=seed_names)
        tests += _grid(
            *common, ["off"], V11_VAL_FREE_S[sensors], V11_VAL_SEEDS, split="val", seed_names=seed_names
        )
    return tests


_V11_TEXT = (
    "model error (exact, moderate, paper) x sensors (realistic: the headline; ideal: its upper bound; "
    "faulty_rare: one fault per 10 min; faulty: the 0.5 faults/s stress test, also scored with the shared "
    "sensor-fault monitor): 3 test and 3 validation physical robots each, calibrated on two 30 s "
    "collision-free episodes; test robots with 6 s episodes of transient, quasi-static and mixed contacts "
    "and collision-free motion (30 h in realistic), validation robots with collision-free motion only (3.5 h "
    "in realistic), on which each budget's scale is chosen; closed loops at the 10/h operating point with "
    "brake_hold and reflex"
)
STANDARD_V11 = Template(
    "standard-v1.1",
    "1.1",
    CATALOGUE,
    _standard_v11_tests,
    "Every catalogue robot x " + _V11_TEXT,
    "{robot} x " + _V11_TEXT,
    calibration_episodes=V11_CALIBRATION[0],
    calibration_s=V11_CALIBRATION[1],
    closed_loop="quasi_static",
    stop_budget=V11_STOP_BUDGET,
    reactions=("reflex",),
    monitored_sensors=("faulty_rare", "faulty"),
)


def standard_v11() -> Suite:
    """The headline suite of benchmark version 1.1 (`STANDARD_V11`): per sensor preset a headline of its
    own, false alarms counted on collision-free episodes only, budgets resolvable in ``realistic``
    (30 h of test and 3.5 h of validation motion), harm at the operating point with the reflex."""
    return STANDARD_V11.suite()


def _smoke_tests(robot: str, seed_names: SeedNames = None) -> list[Scenario]:
    common = ([robot], [_task(robot)], ["normal"], [_paper_error(robot)], ["realistic"], ["transient"], 2.0)
    return _grid(*common, [1, 2], seed_names=seed_names) + _grid(
        *common, [101], split="val", seed_names=seed_names
    )


SMOKE = Template(
    "smoke",
    "2",
    ("planar2",),
    _smoke_tests,
    "Test-sized: planar2 holding with the 5 kg payload, realistic sensors, transient "
    "contacts, 2 test and 1 validation seeds of 2 s",
    "Test-sized, on {robot}: the paper's model error, realistic sensors, transient contacts, 2 test and 1 "
    "validation seeds of 2 s",
    calibration_episodes=1,
    calibration_s=2.0,
)


def smoke() -> Suite:
    return SMOKE.suite()


def _reactions_v1_tests(robot: str, seed_names: SeedNames = None) -> list[Scenario]:
    common = ([robot], [_task(robot)], ["normal"], ["moderate"], ["realistic"])
    tests = _grid(*common, ["quasi_static"], 4.0, [1, 2, 3], repeats=3, seed_names=seed_names)
    tests += _grid(*common, ["off"], 30.0, [1, 2, 3], seed_names=seed_names)
    tests += _grid(*common, ["quasi_static"], 4.0, [101], split="val", seed_names=seed_names)
    tests += _grid(*common, ["off"], 30.0, [101], split="val", seed_names=seed_names)
    return tests


REACTIONS_V1 = Template(
    "reactions-v1",
    "1",
    ("keti7", "panda", "iiwa"),
    _reactions_v1_tests,
    "For detector x reaction (bench --reactions): keti7, panda and iiwa, moderate model error, realistic "
    "sensors, pushes and clamps (4 s episodes, 3 per physical robot) on 3 test physical robots and 1 "
    "validation physical robot each, calibrated on 20 s of their own collision-free motion, with 30 s of "
    "collision-free motion each",
    "For detector x reaction (bench --reactions), on {robot}: moderate model error, realistic sensors, "
    "pushes and clamps (4 s episodes, 3 per physical robot) on 3 test physical robots and 1 validation "
    "physical robot, calibrated on 20 s of their own collision-free motion, with 30 s of collision-free "
    "motion each",
    calibration_episodes=1,
    calibration_s=20.0,
    closed_loop="quasi_static",
)


def reactions_v1() -> Suite:
    """The suite of the reactions section (`bdob-gym bench --suite reactions-v1 --reactions ...`): pushes
    and clamps on three arms, closed loop on every test episode with one."""
    return REACTIONS_V1.suite()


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
    "standard-v1.1": standard_v11,
    "standard-v1": standard_v1,
    "standard-v0": standard_v0,
    "smoke": smoke,
    "reactions-v1": reactions_v1,
    "robosuite-v0": robosuite_v0,
}
TEMPLATES = {t.name: t for t in (QUICK, SMOKE, STANDARD_V0, STANDARD_V1, STANDARD_V11, REACTIONS_V1)}
"""The suites that apply to any arm (`for_robot`); ``paper`` is the paper's two arms, ``robosuite-v0``
robosuite's tasks."""
SUITE_FILE_SUFFIXES = (".toml", ".json")


def _robot_spec(robot: str | os.PathLike[str]) -> tuple[str, str]:
    """How scenarios name ``robot`` (a robot name as the catalogue or the registration spells it, or the
    absolute path of an MJCF file) and the name that seeds its episodes (the robot's own name). The robot
    is built once here, so that a file bdob-gym cannot drive is refused before anything runs."""
    from bdob_gym.robots.registry import is_name, resolve

    if not isinstance(robot, (str, os.PathLike)):
        raise ValueError(
            f"robot must be a robot name or the path of an MJCF file (register a Robot object with "
            f"bdob_gym.robots.register), got {type(robot).__name__}"
        )
    loaded = resolve(robot)
    if isinstance(robot, str) and is_name(robot):
        return canonical_name(robot), canonical_name(robot)
    return str(Path(robot).expanduser().resolve()), loaded.name


def for_robot(template: str, robot: str | os.PathLike[str]) -> Suite:
    """Suite ``template`` (a name in `TEMPLATES`) applied to one arm: a catalogue or registered robot
    name, or the path of an MJCF file. Its name is ``"<template>@<robot>"``, its version the template's;
    episodes are seeded by the robot's name, so that the suite is the same wherever its file lies."""
    if template not in SUITES:
        raise ValueError(f"unknown suite {template!r}; suites that apply to any arm: {', '.join(TEMPLATES)}")
    if template not in TEMPLATES:
        raise ValueError(
            f"suite {template!r} cannot be applied to another robot; suites that can: {', '.join(TEMPLATES)}"
        )
    spec, label = _robot_spec(robot)
    recipe = TEMPLATES[template]
    return recipe.suite(
        robots=(spec,),
        seed_names={spec: label},
        name=f"{recipe.name}@{label}",
        description=recipe.per_robot.format(robot=label),
    )


def is_suite_file(name: str | os.PathLike[str]) -> bool:
    """Whether ``name`` stands for a suite file (a path ending in .toml or .json), not a suite name."""
    return isinstance(name, os.PathLike) or (
        isinstance(name, str) and name.lower().endswith(SUITE_FILE_SUFFIXES)
    )


def load(path: str | os.PathLike[str], workers: int = 1) -> Suite:
    """The suite described by a TOML or JSON file (`bdob_gym.benchmark.suite_file`)."""
    from bdob_gym.benchmark.suite_file import load as load_file

    return load_file(path, workers=workers)


def make(
    name: str | os.PathLike[str], robot: str | os.PathLike[str] | None = None, *, workers: int = 1
) -> Suite:
    """The suite called ``name`` (``quick``, ``paper``, ``standard-v1``, ``standard-v0``, ``smoke``,
    ``robosuite-v0``), or the suite file at ``name`` (.toml or .json, see `load`).

    ``robot``: apply the suite to this arm instead of its own robots (`for_robot`; a robot name or the
    path of an MJCF file). ``workers``: the episodes that will run at once (a suite file's memory
    estimate counts them)."""
    if is_suite_file(name):
        if robot is not None:
            raise ValueError(f"robot: the suite file {str(name)!r} names its own robots; leave robot out")
        return load(name, workers=workers)
    if robot is not None:
        return for_robot(name, robot)
    if name not in SUITES:
        raise ValueError(
            f"unknown suite {name!r}; known suites: {', '.join(SUITES)}; or the path of a suite file "
            "(.toml or .json)"
        )
    return SUITES[name]()


def names() -> list[str]:
    return list(SUITES)


def templates() -> list[str]:
    """Names of the suites that `for_robot` applies to any arm."""
    return list(TEMPLATES)
