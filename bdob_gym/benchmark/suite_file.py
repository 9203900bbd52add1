"""Suites from a file: a TOML or JSON description of a suite on one's own arm, validated once, each error
in one line naming the file and the field.

Either a template applied to a robot::

    name = "puma-quick"            # optional: default "<template>@<robot>"
    template = "quick"             # one of bdob_gym.benchmark.suites.TEMPLATES
    robot = "puma560.xml"          # a robot name, or an MJCF path (relative to this file)

or grids of scenarios (every combination of the lists in one ``[[grid]]``)::

    name = "puma-errors"
    version = "1"                  # optional, default "1"
    description = "..."            # optional
    calibration_episodes = 1       # optional, default 2
    calibration_s = 20.0           # optional, default 3.0
    closed_loop = "all"            # optional: "all" (default) or "quasi_static"

    [[grid]]
    robots = ["puma560.xml"]
    tasks = ["pick_place"]         # hold, paper_cycle, pick_place
    speeds = ["normal"]            # slow, normal, fast
    model_errors = ["exact", "paper"]
    sensors = ["realistic"]
    contacts = ["transient", "mixed"]   # "off": collision-free episodes
    duration_s = 4.0
    seeds = [1, 2]                 # physical robots (model-error draw, sensor offsets)
    split = "test"                 # optional: "test" (default) or "val"
    repeats = 1                    # optional: episodes per physical robot and contact preset

The JSON form has the same fields (``"grid": [{...}, ...]``). A template file may override ``name``,
``version``, ``description`` and the calibration fields.

Limits, checked at load before anything large is built (a file beyond one is refused in one line naming
the file and the field):

- ``DURATION_S``: ``duration_s`` in [0.05, 600] s per episode.
- ``CALIBRATION_S``: ``calibration_s`` in [0.05, 600] s per calibration episode.
- ``CALIBRATION_EPISODES``: ``calibration_episodes`` in [1, 100] per physical robot.
- ``REPEATS``: ``repeats`` in [1, 1000].
- ``SEED``: each seed an integer in [0, 2**63 - 1].
- ``MAX_LIST``: at most 10 000 values in a list of a grid.
- ``MAX_SCENARIOS``: at most 100 000 test scenarios in all grids together (counted as the product of each
  grid's list lengths and ``repeats``, not expanded), and as many calibration episodes.
- ``MAX_MEMORY_BYTES``: the samples and nominal-model terms that a worker holds at once (the longest
  episode, or one physical robot's calibration episodes; `episode_bytes`), times the workers, at most
  4 GiB.
- ``MAX_FILE_BYTES``: a file of at most 256 KiB, UTF-8 text.
- ``MAX_DEPTH``: tables and lists nested at most 8 deep (a suite needs 4), TOML dotted keys included.
"""

from __future__ import annotations

import json
import math
import os
import re
import reprlib
from pathlib import Path
from typing import Any

from bdob_gym.benchmark import suites
from bdob_gym.benchmark.suites import Scenario, Suite

SUITE_FIELDS = {"name", "version", "description", "calibration_episodes", "calibration_s", "closed_loop"}
TEMPLATE_FIELDS = {"template", "robot"}
GRID_LISTS = ("robots", "tasks", "speeds", "model_errors", "sensors", "contacts", "seeds")
GRID_FIELDS = {*GRID_LISTS, "duration_s", "split", "repeats"}

# -- limits (see the module docstring) --
DURATION_S = (0.05, 600.0)
"""Episode length, s: 50 control steps at least (one of 1e-9 s has no step, and fails deep in the run);
10 minutes at most, 0.6 million samples (``standard-v1``'s longest episode is 135 s)."""
CALIBRATION_S = (0.05, 600.0)
"""Calibration episode length, s: a calibration episode is an episode, with the same bounds."""
CALIBRATION_EPISODES = (1, 100)
"""Calibration episodes per physical robot: held in memory at once while its thresholds are set (the
shipped suites use 1 to 5)."""
REPEATS = (1, 1000)
"""Episodes per physical robot and contact preset (``reactions-v1`` uses 3)."""
SEED = (0, 2**63 - 1)
"""A physical robot's seed: TOML's integer range, the same in JSON."""
MAX_LIST = 10_000
"""Values in one list of a grid (seeds; the preset lists are shorter, since they list no value twice)."""
MAX_SCENARIOS = 100_000
"""Test scenarios of all grids together, and calibration episodes: about 100 times ``standard-v1``
(1008 scenarios); 100 000 scenarios take about 2 s and 25 MB to build."""
MAX_MEMORY_BYTES = 4 << 30
"""What the workers of a run hold at once (`episode_bytes`), bytes: 4 GiB, so that a suite file cannot
exhaust an ordinary machine by one number."""
MAX_FILE_BYTES = 256 << 10
"""Suite file size, bytes: a suite file is a few kB (a grid listing ``MAX_LIST`` 20-digit seeds fits);
tomllib's time grows faster than the size of a file of many dotted table headers."""
MAX_DEPTH = 8
"""Nesting of tables and lists (a suite needs 4: file, grid list, grid table, list): deeper input
exhausts the parsers' recursion, and long TOML dotted keys take time quadratic in their length."""
CONTROL_PERIOD_S = 1e-3
"""The benchmark's control period, s (`bdob_gym.benchmark.episodes.make_env`): one sample per period."""


def sample_values(dof: int) -> int:
    """Floats held per sample of an episode of an arm with ``dof`` joints: the recording (time and 7
    arrays of ``dof``: q, q', tau, tau_cmd, true q, true q', true external torque), the nominal terms
    (M and C, ``dof`` x ``dof`` each; G, p, C q', C^T q', friction; potential) and the temporary copy of
    M and C made while computing them (`bdob_gym.nominal.NominalModel.terms_batch`)."""
    return (7 * dof + 1) + (2 * dof * dof + 5 * dof + 1) + 2 * dof * dof


def episode_bytes(dof: int, duration_s: float) -> int:
    """Bytes of the samples and nominal terms of one episode of ``duration_s`` on a ``dof``-joint arm:
    (duration / `CONTROL_PERIOD_S` + 1) samples x `sample_values` x 8 bytes (float64). An estimate: 16 %
    above the peak that tracemalloc measured for recording a 4 s keti7 episode and computing its terms;
    a detector's own state comes on top."""
    return (round(duration_s / CONTROL_PERIOD_S) + 1) * sample_values(dof) * 8


def _memory(need: int, workers: int) -> str | None:
    """The end of the error when ``need`` bytes per worker exceed `MAX_MEMORY_BYTES`, else None."""
    if need * workers <= MAX_MEMORY_BYTES:
        return None
    return (
        f"about {need * workers / 2**30:.1f} GiB (x {workers} worker{'s' if workers > 1 else ''}), "
        f"above the limit of {MAX_MEMORY_BYTES >> 30} GiB (MAX_MEMORY_BYTES)"
    )


_shown = reprlib.Repr()  # a value in an error: one line of bounded length, whatever the file holds
_shown.maxstring, _shown.maxother, _shown.maxlist, _shown.maxdict, _shown.maxlevel = 60, 60, 8, 4, 3


def _bound(value: float) -> str:
    return "2**63 - 1" if value == 2**63 - 1 else f"{value:g}"


class _Fields:
    """Reads the fields of one table and says, in one line, which field is wrong."""

    def __init__(self, path: Path, table: dict, where: str = "") -> None:
        self.path, self.table, self.where = path, table, where

    def error(self, field: str, problem: str) -> ValueError:
        return ValueError(f"suite file {self.path}: {self.where}{field}: {problem}")

    def unknown(self, known: set[str]) -> None:
        extra = sorted(set(self.table) - known)
        if extra:
            raise self.error(extra[0], f"unknown field; known fields: {', '.join(sorted(known))}")

    def text(self, field: str, default: str | None = None) -> str:
        value = self.table.get(field, default)
        if value is None:
            raise self.error(field, "missing")
        if not isinstance(value, str) or not value.strip():
            raise self.error(field, f"must be a non-empty string, got {_shown.repr(value)}")
        return value

    def integer(self, field: str, default: int, bounds: tuple[int, int], value: Any = None) -> int:
        """``value`` (default: the field's) as an integer within ``bounds`` (both included)."""
        value = self.table.get(field, default) if value is None else value
        low, high = bounds
        if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
            raise self.error(
                field, f"must be an integer in [{_bound(low)}, {_bound(high)}], got {_shown.repr(value)}"
            )
        return value

    def seconds(self, field: str, default: float | None, bounds: tuple[float, float], per: str) -> float:
        value = self.table.get(field, default)
        if value is None:
            raise self.error(field, "missing")
        low, high = bounds
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        if not ok or not low <= value <= high:
            raise self.error(
                field,
                f"must be a positive number of seconds in [{low:g}, {high:g}] per {per}, "
                f"got {_shown.repr(value)}",
            )
        return float(value)

    def choice(self, field: str, value: Any, known: tuple[str, ...] | list[str]) -> str:
        if not isinstance(value, str) or value not in known:
            raise self.error(field, f"unknown value {_shown.repr(value)}; known: {', '.join(known)}")
        return value

    def names(self, field: str, known: tuple[str, ...] | list[str] | None = None) -> list[Any]:
        values = self.table.get(field)
        if values is None:
            raise self.error(field, "missing")
        if not isinstance(values, list) or not values:
            raise self.error(field, f"must be a non-empty list, got {_shown.repr(values)}")
        if len(values) > MAX_LIST:
            raise self.error(field, f"lists {len(values)} values; at most {MAX_LIST} (MAX_LIST)")
        if len(set(map(repr, values))) != len(values):
            raise self.error(field, f"lists a value twice: {_shown.repr(values)}")
        for i, value in enumerate(values):
            if known is not None:
                self.choice(f"{field}[{i}]", value, known)
        return values


def _toml(path: Path):
    """The TOML reader: the standard library's (Python 3.11+) or tomli."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        try:
            import tomli as tomllib
        except ModuleNotFoundError:
            raise ValueError(
                f"suite file {path}: reading TOML needs Python 3.11 or the tomli package; "
                "or write the suite as JSON"
            ) from None
    return tomllib


# TOML strings and comments (whose dots are no keys), then dotted keys: a run of bare or quoted parts
_TOML_TEXT = re.compile(
    r'"""(?:[^"\\]|\\.|"(?!""))*"""|\'\'\'.*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*', re.S
)
_TOML_DOTTED = re.compile(r"(?<![\w-])[\w-]+(?:[ \t]*\.[ \t]*[\w-]+)+")  # starts at a word's start: linear


def _toml_key_parts(text: str) -> int:
    """The most parts of a dotted key in TOML ``text`` (a float counts 2), found without parsing: tomllib
    takes time quadratic in the parts of a key (20 000 parts: 13 s)."""
    bare = _TOML_TEXT.sub("s", text)
    return max((m.group().count(".") + 1 for m in _TOML_DOTTED.finditer(bare)), default=1)


def _depth(data: Any, limit: int) -> int:
    """How deep ``data``'s tables and lists nest (the file's table: 1), counted up to ``limit`` + 1."""
    deepest, stack = 0, [(data, 1)]
    while stack:
        value, depth = stack.pop()
        deepest = max(deepest, depth)
        if deepest > limit:
            break
        children = value.values() if isinstance(value, dict) else value
        stack.extend((c, depth + 1) for c in children if isinstance(c, (dict, list)))
    return deepest


def _read(path: Path) -> dict:
    """The table of fields in the file at ``path``: at most `MAX_FILE_BYTES` of UTF-8 text, nested at most
    `MAX_DEPTH` deep; any other file is refused in one line naming it."""
    if not path.is_file():
        raise ValueError(f"suite file {path}: no such file")
    with path.open("rb") as file:
        raw = file.read(MAX_FILE_BYTES + 1)  # never more, whatever the file's size
    if len(raw) > MAX_FILE_BYTES:
        raise ValueError(f"suite file {path}: larger than {MAX_FILE_BYTES >> 10} KiB (MAX_FILE_BYTES)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"suite file {path}: not UTF-8 text: byte 0x{raw[exc.start]:02x} at offset {exc.start}"
        ) from None
    deep = f"suite file {path}: nested deeper than {MAX_DEPTH} levels (MAX_DEPTH)"
    toml = _toml(path) if path.suffix.lower() == ".toml" else None
    if toml is not None and _toml_key_parts(text) > MAX_DEPTH:
        raise ValueError(f"{deep}: a dotted key of more than {MAX_DEPTH} parts")
    try:
        data = json.loads(text) if toml is None else toml.loads(text)
    except RecursionError:
        raise ValueError(deep) from None
    except ValueError as exc:  # JSONDecodeError, TOMLDecodeError, and int()'s limit of 4300 digits
        kind = path.suffix[1:].upper()
        raise ValueError(f"suite file {path}: not valid {kind}: {' '.join(str(exc).split())}") from exc
    if not isinstance(data, dict):
        raise ValueError(f"suite file {path}: must hold a table of fields, got {type(data).__name__}")
    if _depth(data, MAX_DEPTH) > MAX_DEPTH:
        raise ValueError(deep)
    return data


def _robot(fields: _Fields, field: str, value: Any) -> tuple[str, str]:
    """A robot as scenarios name it and its seed name; paths relative to the suite file."""
    if not isinstance(value, str) or not value:
        raise fields.error(field, f"must be a robot name or an MJCF path, got {_shown.repr(value)}")
    from bdob_gym.robots.registry import is_name

    spec = value if is_name(value) else str((fields.path.parent / Path(value).expanduser()).resolve())
    try:
        return suites._robot_spec(spec)
    except (ValueError, OSError) as exc:
        raise fields.error(field, " ".join(str(exc).split())) from exc


def _dof(spec: str) -> int:
    """Joints of the robot that scenarios name ``spec`` (built once already, by `suites._robot_spec`)."""
    from bdob_gym.robots.registry import resolve

    return resolve(spec).dof


def _grid_size(fields: _Fields) -> dict[str, int]:
    """The factors of the number of scenarios a grid expands to (each list's length and ``repeats``),
    read without building a robot or a scenario."""
    fields.unknown(GRID_FIELDS)
    factors = {name: len(fields.names(name)) for name in GRID_LISTS}
    factors["repeats"] = fields.integer("repeats", 1, REPEATS)
    return factors


def _grid(fields: _Fields, workers: int) -> list[Scenario]:
    from bdob_gym import tasks
    from bdob_gym.contacts import generator
    from bdob_gym.simulation import model_error, sensors

    seeds = fields.names("seeds")
    for i, seed in enumerate(seeds):
        fields.integer(f"seeds[{i}]", None, SEED, value=seed)
    lists = {
        "tasks": fields.names("tasks", tasks.TASKS),
        "speeds": fields.names("speeds", list(tasks.SPEEDS)),
        "model_errors": fields.names("model_errors", list(model_error.PRESETS)),
        "sensors": fields.names("sensors", list(sensors.PRESETS)),
        "contacts": fields.names("contacts", list(generator.PRESETS)),
    }
    split = fields.choice("split", fields.table.get("split", "test"), suites.SPLITS)
    duration = fields.seconds("duration_s", None, DURATION_S, "episode")
    robots = [_robot(fields, f"robots[{i}]", r) for i, r in enumerate(fields.names("robots"))]
    dof = max(_dof(spec) for spec, _ in robots)
    over = _memory(episode_bytes(dof, duration), workers)
    if over:
        samples = round(duration / CONTROL_PERIOD_S) + 1
        raise fields.error(
            "duration_s",
            f"an episode of {duration:g} s on a {dof}-joint arm holds {samples} samples of "
            f"{sample_values(dof)} values: {over}; shorten the episodes or use fewer workers",
        )
    return suites._grid(
        [spec for spec, _ in robots],
        lists["tasks"],
        lists["speeds"],
        lists["model_errors"],
        lists["sensors"],
        lists["contacts"],
        duration,
        seeds,
        split=split,
        repeats=fields.integer("repeats", 1, REPEATS),
        seed_names=dict(robots),
    )


def _grids(top: _Fields, grids: Any, workers: int) -> tuple[Scenario, ...]:
    """The test scenarios of all grids, counted before any is expanded (at most `MAX_SCENARIOS`)."""
    if not isinstance(grids, list) or not grids or not all(isinstance(g, dict) for g in grids):
        raise top.error("grid", "must be a non-empty list of tables ([[grid]] in TOML)")
    if len(grids) > MAX_LIST:
        raise top.error("grid", f"lists {len(grids)} grids; at most {MAX_LIST} (MAX_LIST)")
    tables = [_Fields(top.path, grid, f"grid[{i}].") for i, grid in enumerate(grids)]
    total = 0
    for fields in tables:
        factors = _grid_size(fields)
        total += math.prod(factors.values())
        if total > MAX_SCENARIOS:
            largest = max(factors, key=factors.__getitem__)
            grid = "the grid expands" if len(tables) == 1 else "the grids expand"
            raise fields.error(
                largest,
                f"{grid} to {total} scenarios ({' x '.join(f'{k} {v}' for k, v in factors.items())}), "
                f"above the limit of {MAX_SCENARIOS} per suite (MAX_SCENARIOS)",
            )
    tests: list[Scenario] = []
    for fields in tables:
        tests += _grid(fields, workers)
    return tuple(tests)


def _check_template_memory(top: _Fields, tests: tuple[Scenario, ...], workers: int) -> None:
    """A template's episodes are short, but an arm of many joints makes each sample large (a template's
    scenarios are all on its one robot)."""
    duration, dof = max(s.duration_s for s in tests), _dof(tests[0].robot)
    over = _memory(episode_bytes(dof, duration), workers)
    if over:
        raise top.error(
            "robot", f"the template's episodes of {duration:g} s on a {dof}-joint arm need {over}"
        )


def _check_calibration(top: _Fields, suite: Suite, workers: int) -> None:
    """Calibration episodes are built by the runner, one physical robot's held at once: count both."""
    keys = len({s.calibration_key for s in suite.tests})
    episodes = suite.calibration_episodes
    if keys * episodes > MAX_SCENARIOS:
        raise top.error(
            "calibration_episodes",
            f"{keys} physical robots x {episodes} calibration episodes = {keys * episodes} episodes to "
            f"record, above the limit of {MAX_SCENARIOS} (MAX_SCENARIOS)",
        )
    dof = max(_dof(robot) for robot in {s.robot for s in suite.tests})
    over = _memory(episodes * episode_bytes(dof, suite.calibration_s), workers)
    if over:
        raise top.error(
            "calibration_s",
            f"calibration_episodes ({episodes}) x calibration_s ({suite.calibration_s:g} s), held at once "
            f"per physical robot on a {dof}-joint arm: {over}",
        )


def load(path: str | os.PathLike[str], workers: int = 1) -> Suite:
    """The suite a TOML or JSON file describes (see the module for its fields and limits).

    ``workers``: how many episodes run at once, for the memory estimate (`MAX_MEMORY_BYTES`).

    Raises ValueError in one line naming the file and the field when the file cannot be read (missing,
    above `MAX_FILE_BYTES`, not UTF-8, nested deeper than `MAX_DEPTH`), a field is unknown, missing, of
    the wrong type or out of its bounds, a grid expands beyond `MAX_SCENARIOS`, the episodes need more
    than `MAX_MEMORY_BYTES`, a preset name is unknown, or a robot cannot be built."""
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    path = Path(path).expanduser()
    if path.suffix.lower() not in suites.SUITE_FILE_SUFFIXES:
        raise ValueError(f"suite file {path}: must end in .toml or .json")
    data = _read(path)
    top = _Fields(path, data)
    has_template, has_grid = "template" in data, "grid" in data
    if has_template == has_grid:
        raise top.error("template", "give either template (with robot) or grid, not both nor neither")
    top.unknown(SUITE_FIELDS | (TEMPLATE_FIELDS if has_template else {"grid"}))
    if has_template:
        template = top.choice("template", data["template"], list(suites.TEMPLATES))
        if "robot" not in data:
            raise top.error("robot", "missing (the robot the template is applied to)")
        spec, _ = _robot(top, "robot", data["robot"])
        base = suites.for_robot(template, spec)
        defaults = {
            "name": base.name,
            "version": base.version,
            "description": base.description,
            "calibration_episodes": base.calibration_episodes,
            "calibration_s": base.calibration_s,
            "closed_loop": base.closed_loop,
        }
    else:
        defaults = {
            "name": None,
            "version": "1",
            "description": "",
            "calibration_episodes": 2,
            "calibration_s": 3.0,
            "closed_loop": "all",
        }
    # the cheap fields first, so that a bad number is refused before a grid's robots are built
    calibration_episodes = top.integer(
        "calibration_episodes", defaults["calibration_episodes"], CALIBRATION_EPISODES
    )
    calibration_s = top.seconds(
        "calibration_s", defaults["calibration_s"], CALIBRATION_S, "calibration episode"
    )
    description = data.get("description", defaults["description"])
    if not isinstance(description, str):
        raise top.error("description", f"must be a string, got {_shown.repr(description)}")
    version = data.get("version", defaults["version"])
    if isinstance(version, int) and not isinstance(version, bool):
        version = str(version)
    if not isinstance(version, str) or not version.strip():
        raise top.error("version", f"must be a non-empty string, got {_shown.repr(version)}")
    closed_loop = top.choice(
        "closed_loop", data.get("closed_loop", defaults["closed_loop"]), suites.CLOSED_LOOP
    )
    name = top.text("name", defaults["name"])
    if has_template:
        tests = base.tests
        _check_template_memory(top, tests, workers)
    else:
        tests = _grids(top, data["grid"], workers)
    try:
        suite = Suite(
            name,
            version,
            description,
            tests,
            calibration_episodes=calibration_episodes,
            calibration_s=calibration_s,
            closed_loop=closed_loop,
        )
    except ValueError as exc:  # the suite's own checks (e.g. the same scenario twice)
        raise ValueError(f"suite file {path}: {' '.join(str(exc).split())}") from exc
    _check_calibration(top, suite, workers)
    return suite
