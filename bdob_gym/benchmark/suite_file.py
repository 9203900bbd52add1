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
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from bdob_gym.benchmark import suites
from bdob_gym.benchmark.suites import Scenario, Suite

SUITE_FIELDS = {"name", "version", "description", "calibration_episodes", "calibration_s", "closed_loop"}
TEMPLATE_FIELDS = {"template", "robot"}
GRID_LISTS = ("robots", "tasks", "speeds", "model_errors", "sensors", "contacts", "seeds")
GRID_FIELDS = {*GRID_LISTS, "duration_s", "split", "repeats"}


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
            raise self.error(field, f"must be a non-empty string, got {value!r}")
        return value

    def integer(self, field: str, default: int, minimum: int) -> int:
        value = self.table.get(field, default)
        if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
            raise self.error(field, f"must be an integer >= {minimum}, got {value!r}")
        return value

    def seconds(self, field: str, default: float | None = None) -> float:
        value = self.table.get(field, default)
        if value is None:
            raise self.error(field, "missing")
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        if not ok or value <= 0:
            raise self.error(field, f"must be a positive number of seconds, got {value!r}")
        return float(value)

    def choice(self, field: str, value: Any, known: tuple[str, ...] | list[str]) -> str:
        if value not in known:
            raise self.error(field, f"unknown value {value!r}; known: {', '.join(known)}")
        return value

    def names(self, field: str, known: tuple[str, ...] | list[str] | None = None) -> list[Any]:
        values = self.table.get(field)
        if values is None:
            raise self.error(field, "missing")
        if not isinstance(values, list) or not values:
            raise self.error(field, f"must be a non-empty list, got {values!r}")
        if len(set(map(repr, values))) != len(values):
            raise self.error(field, f"lists a value twice: {values!r}")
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


def _read(path: Path) -> dict:
    if not path.is_file():
        raise ValueError(f"suite file {path}: no such file")
    text = path.read_text()
    toml = _toml(path) if path.suffix.lower() == ".toml" else None
    errors = (json.JSONDecodeError,) if toml is None else (json.JSONDecodeError, toml.TOMLDecodeError)
    try:
        data = json.loads(text) if toml is None else toml.loads(text)
    except errors as exc:
        raise ValueError(f"suite file {path}: not valid {path.suffix[1:].upper()}: {exc}") from exc
    if not isinstance(data, dict):
        raise ValueError(f"suite file {path}: must hold a table of fields, got {type(data).__name__}")
    return data


def _robot(fields: _Fields, field: str, value: Any) -> tuple[str, str]:
    """A robot as scenarios name it and its seed name; paths relative to the suite file."""
    if not isinstance(value, str) or not value:
        raise fields.error(field, f"must be a robot name or an MJCF path, got {value!r}")
    from bdob_gym.robots.registry import is_name

    spec = value if is_name(value) else str((fields.path.parent / Path(value).expanduser()).resolve())
    try:
        return suites._robot_spec(spec)
    except (ValueError, OSError) as exc:
        raise fields.error(field, " ".join(str(exc).split())) from exc


def _grid(fields: _Fields) -> list[Scenario]:
    from bdob_gym import model_error, sensors, tasks
    from bdob_gym.contacts import generator

    fields.unknown(GRID_FIELDS)
    robots = [_robot(fields, f"robots[{i}]", r) for i, r in enumerate(fields.names("robots"))]
    seeds = fields.names("seeds")
    for i, seed in enumerate(seeds):
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise fields.error(f"seeds[{i}]", f"must be a non-negative integer, got {seed!r}")
    lists = {
        "tasks": fields.names("tasks", tasks.TASKS),
        "speeds": fields.names("speeds", list(tasks.SPEEDS)),
        "model_errors": fields.names("model_errors", list(model_error.PRESETS)),
        "sensors": fields.names("sensors", list(sensors.PRESETS)),
        "contacts": fields.names("contacts", list(generator.PRESETS)),
    }
    split = fields.choice("split", fields.table.get("split", "test"), suites.SPLITS)
    return suites._grid(
        [spec for spec, _ in robots],
        lists["tasks"],
        lists["speeds"],
        lists["model_errors"],
        lists["sensors"],
        lists["contacts"],
        fields.seconds("duration_s"),
        seeds,
        split=split,
        repeats=fields.integer("repeats", 1, 1),
        seed_names=dict(robots),
    )


def load(path: str | os.PathLike[str]) -> Suite:
    """The suite a TOML or JSON file describes (see the module for its fields).

    Raises ValueError in one line naming the file and the field when the file cannot be read, a field is
    unknown, missing or of the wrong type, a preset name is unknown, or a robot cannot be built."""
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
        tests = base.tests
    else:
        grids = data["grid"]
        if not isinstance(grids, list) or not grids or not all(isinstance(g, dict) for g in grids):
            raise top.error("grid", "must be a non-empty list of tables ([[grid]] in TOML)")
        tests = ()
        for i, grid in enumerate(grids):
            tests += tuple(_grid(_Fields(path, grid, f"grid[{i}].")))
        defaults = {
            "name": None,
            "version": "1",
            "description": "",
            "calibration_episodes": 2,
            "calibration_s": 3.0,
            "closed_loop": "all",
        }
    description = data.get("description", defaults["description"])
    if not isinstance(description, str):
        raise top.error("description", f"must be a string, got {description!r}")
    version = data.get("version", defaults["version"])
    if isinstance(version, int) and not isinstance(version, bool):
        version = str(version)
    if not isinstance(version, str) or not version.strip():
        raise top.error("version", f"must be a non-empty string, got {version!r}")
    closed_loop = top.choice(
        "closed_loop", data.get("closed_loop", defaults["closed_loop"]), suites.CLOSED_LOOP
    )
    try:
        return Suite(
            top.text("name", defaults["name"]),
            version,
            description,
            tests,
            calibration_episodes=top.integer("calibration_episodes", defaults["calibration_episodes"], 1),
            calibration_s=top.seconds("calibration_s", defaults["calibration_s"]),
            closed_loop=closed_loop,
        )
    except ValueError as exc:  # the suite's own checks (e.g. the same scenario twice)
        if str(exc).startswith("suite file"):
            raise
        raise ValueError(f"suite file {path}: {' '.join(str(exc).split())}") from exc
