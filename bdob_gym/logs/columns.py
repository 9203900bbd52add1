"""Column maps: where a delimited text log keeps each signal, in which unit and with which sign.

A map is data (a TOML file, or one of the shipped formats in ``formats/``): any delimited text file, with
or without a header, is read by naming its columns or giving their 0-based indices. Example (the shipped
``franka`` map, for libfranka ``RobotState`` loggers)::

    [file]
    delimiter = ","          # "," ";" "\\t" or " " (any run of blanks)
    header = true            # the first row names the columns

    [time]
    column = "time"          # a name, or a 0-based index
    unit = "s"               # s, ms, us, ns, unix_s, unix_ms (Unix stamps start the log at t = 0)

    [joints]
    q = "q{i}"               # a pattern ({i}: 0-based joint, {j}: 1-based), or a list of names or indices
    dq = "dq{i}"
    tau = "tau_J{i}"         # the MEASURED joint torque (link-side sensor), N m
    tau_ext = "tau_ext{i}"   # optional: the robot's own external-torque estimate (the vendor row)
    q_unit = "rad"           # rad or deg
    dq_unit = "rad/s"        # rad/s or deg/s
    tau_sign = 1             # +1 or -1, or one per joint: the log's torque sign against bdob-gym's

    [labels]
    contact = "label"        # optional: 1 while a collision touches the arm

Optional keys: ``joints.tau_cmd`` (commanded torque), ``joints.tau_ext_sign``, ``labels.interaction``
(an intended, guiding contact), ``labels.threshold`` (a label counts as on above it; 0.5).
bdob-gym's conventions: SI units; ``tau`` is the torque the joint drives apply, so that at rest
``tau = G(q)`` and a push adds ``+tau_ext``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib


from bdob_gym.logs.errors import LogError, read_small_text

_FORMATS = Path(__file__).parent / "formats"
DELIMITERS = (",", ";", "\t", " ")
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9, "unix_s": 1.0, "unix_ms": 1e-3}
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180}
SPEED_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180}
SIGNALS = ("q", "dq", "tau", "tau_cmd", "tau_ext")
REQUIRED = ("q", "dq", "tau")
LABELS = ("contact", "interaction")
_KEYS = {
    "file": {"delimiter", "header"},
    "time": {"column", "unit"},
    "joints": {*SIGNALS, "q_unit", "dq_unit", "tau_sign", "tau_ext_sign"},
    "labels": {*LABELS, "threshold"},
}
Column = str | int
"""A column by name (a header file) or by 0-based index."""


@dataclass(frozen=True)
class ColumnMap:
    """Where each signal of a log is, its unit and its sign (see the module docstring).

    Attributes:
        name: the map's name (its file, or a shipped format).
        delimiter: field separator; " " splits on any run of blanks.
        header: whether the first row names the columns.
        time: the time-stamp column; ``time_unit`` its unit (``unix_*``: shifted to start at 0).
        signals: per signal (q, dq, tau, and optionally tau_cmd, tau_ext): a pattern with ``{i}``/``{j}``
            or a list of columns.
        q_unit, dq_unit: ``rad``/``deg`` and ``rad/s``/``deg/s``.
        tau_sign, tau_ext_sign: +1/-1, one value or one per joint.
        labels: label columns (``contact``, ``interaction``), optional; ``label_threshold`` their level.
    """

    name: str
    delimiter: str = ","
    header: bool = True
    time: Column = "t"
    time_unit: str = "s"
    signals: dict[str, str | tuple[Column, ...]] = field(default_factory=dict)
    q_unit: str = "rad"
    dq_unit: str = "rad/s"
    tau_sign: float | tuple[float, ...] = 1.0
    tau_ext_sign: float | tuple[float, ...] = 1.0
    labels: dict[str, Column] = field(default_factory=dict)
    label_threshold: float = 0.5
    optional: frozenset[str] = frozenset()
    """Signals and labels read only where the file has them (the native format's tau_cmd and labels)."""

    def __post_init__(self) -> None:
        where = f"column map {self.name}"
        if self.delimiter not in DELIMITERS:
            raise LogError(f"{where}: file.delimiter must be one of {DELIMITERS!r}, got {self.delimiter!r}")
        if not isinstance(self.header, bool):
            raise LogError(f"{where}: file.header must be true or false, got {self.header!r}")
        _check_column(where, "time.column", self.time, self.header)
        _choice(where, "time.unit", self.time_unit, TIME_UNITS)
        _choice(where, "joints.q_unit", self.q_unit, ANGLE_UNITS)
        _choice(where, "joints.dq_unit", self.dq_unit, SPEED_UNITS)
        missing = [s for s in REQUIRED if s not in self.signals]
        if missing:
            raise LogError(f"{where}: joints.{missing[0]} is missing (q, dq and tau are required)")
        for signal, spec in self.signals.items():
            if signal not in SIGNALS:
                raise LogError(f"{where}: unknown signal joints.{signal} (known: {', '.join(SIGNALS)})")
            if isinstance(spec, str):
                if "{i}" not in spec and "{j}" not in spec:
                    raise LogError(
                        f"{where}: joints.{signal} = {spec!r} is neither a pattern with {{i}} or {{j}} nor a "
                        "list of columns"
                    )
                if not self.header:
                    raise LogError(f"{where}: joints.{signal} names columns but file.header is false")
            else:
                if not spec:
                    raise LogError(f"{where}: joints.{signal} is an empty list")
                for c in spec:
                    _check_column(where, f"joints.{signal}", c, self.header)
        for name in ("tau_sign", "tau_ext_sign"):
            value = getattr(self, name)
            values = value if isinstance(value, tuple) else (value,)
            if not values or any(v not in (1, -1) or isinstance(v, bool) for v in values):
                raise LogError(f"{where}: joints.{name} must be 1 or -1 (or one per joint), got {value!r}")
        for label, column in self.labels.items():
            if label not in LABELS:
                raise LogError(f"{where}: unknown label labels.{label} (known: {', '.join(LABELS)})")
            _check_column(where, f"labels.{label}", column, self.header)
        if not (isinstance(self.label_threshold, (int, float)) and math.isfinite(self.label_threshold)):
            raise LogError(f"{where}: labels.threshold must be a finite number, got {self.label_threshold!r}")

    def columns(self, signal: str, dof: int) -> tuple[Column, ...]:
        """The ``dof`` columns of ``signal`` (a pattern expanded for joints 0..dof-1)."""
        spec = self.signals[signal]
        if isinstance(spec, str):
            return tuple(spec.format(i=i, j=i + 1) for i in range(dof))
        if len(spec) != dof:
            raise LogError(
                f"column map {self.name}: joints.{signal} lists {len(spec)} columns, the robot {dof}"
            )
        return tuple(spec)

    def joints_in(self, names: list[str]) -> int | None:
        """How many joints a header holds by the q pattern (0, 1, 2, ... without a gap), or None."""
        spec = self.signals["q"]
        if not isinstance(spec, str):
            return None
        n = 0
        while spec.format(i=n, j=n + 1) in names:
            n += 1
        return n

    def sign(self, name: str, dof: int) -> tuple[float, ...]:
        value = getattr(self, name)
        values = value if isinstance(value, tuple) else (value,) * dof
        if len(values) != dof:
            raise LogError(f"column map {self.name}: joints.{name} has {len(values)} values, the robot {dof}")
        return tuple(float(v) for v in values)


def _choice(where: str, key: str, value: Any, known: dict) -> None:
    if value not in known:
        raise LogError(f"{where}: {key} must be one of {', '.join(known)}, got {value!r}")


def _check_column(where: str, key: str, column: Any, header: bool) -> None:
    if isinstance(column, bool) or not isinstance(column, (str, int)):
        raise LogError(f"{where}: {key} must be a column name or a 0-based index, got {column!r}")
    if isinstance(column, int) and not 0 <= column < 100_000:
        raise LogError(f"{where}: {key} index {column} is out of range (0-99999)")
    if isinstance(column, str) and not header:
        raise LogError(f"{where}: {key} names column {column!r} but file.header is false: give its index")


def parse_map(data: dict, name: str) -> ColumnMap:
    """A `ColumnMap` from the tables of a TOML map (see the module docstring)."""
    where = f"column map {name}"
    if not isinstance(data, dict):
        raise LogError(f"{where}: not a table")
    for table, value in data.items():
        if table not in _KEYS:
            raise LogError(f"{where}: unknown table [{table}] (known: {', '.join(_KEYS)})")
        if not isinstance(value, dict):
            raise LogError(f"{where}: [{table}] must be a table")
        unknown = set(value) - _KEYS[table]
        if unknown:
            known = ", ".join(sorted(_KEYS[table]))
            raise LogError(f"{where}: unknown key {table}.{sorted(unknown)[0]} (known: {known})")
    file, time = data.get("file", {}), data.get("time", {})
    joints, labels = dict(data.get("joints", {})), dict(data.get("labels", {}))
    signals = {}
    for signal in SIGNALS:
        if signal in joints:
            spec = joints.pop(signal)
            signals[signal] = (
                spec if isinstance(spec, str) else tuple(spec) if isinstance(spec, list) else spec
            )
    signs = {}
    for key in ("tau_sign", "tau_ext_sign"):
        if key in joints:
            value = joints.pop(key)
            signs[key] = tuple(value) if isinstance(value, list) else value
    threshold = labels.pop("threshold", 0.5)
    if "column" not in time:
        raise LogError(f"{where}: time.column is missing")
    return ColumnMap(
        name=name,
        delimiter=file.get("delimiter", ","),
        header=file.get("header", True),
        time=time["column"],
        time_unit=time.get("unit", "s"),
        signals=signals,
        q_unit=joints.get("q_unit", "rad"),
        dq_unit=joints.get("dq_unit", "rad/s"),
        labels=labels,
        label_threshold=threshold,
        **signs,
    )


def load_map(path: str | Path) -> ColumnMap:
    """Read a TOML column map; one line naming the file on any problem."""
    text = read_small_text(path, "column map", 1_000_000)
    try:
        data = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise LogError(f"column map {path}: not TOML ({exc})") from None
    return parse_map(data, str(path))


NATIVE = ColumnMap(
    name="bdob",
    time="t",
    signals={"q": "q{j}", "dq": "dq{j}", "tau": "tau{j}", "tau_cmd": "tau_cmd{j}"},
    labels={"contact": "contact", "interaction": "interaction"},
    optional=frozenset({"tau_cmd", "contact", "interaction"}),
)
"""bdob-gym's own format: ``t, q1..qn, dq1..dqn, tau1..taun [, tau_cmd1..n] [, contact] [, interaction]``."""


def formats() -> dict[str, Path | None]:
    """The shipped formats by name (``bdob`` is built in; the others are TOML maps in ``formats/``)."""
    return {"bdob": None} | {p.stem: p for p in sorted(_FORMATS.glob("*.toml"))}


def column_map(fmt: str | None = None, columns: str | Path | None = None) -> ColumnMap:
    """The map of ``--format`` (a shipped format) or ``--columns`` (a TOML file); else the native one."""
    if fmt is not None and columns is not None:
        raise LogError("give --format or --columns, not both")
    if columns is not None:
        return load_map(columns)
    known = formats()
    if fmt is None or fmt == "bdob":
        return NATIVE
    if fmt not in known:
        raise LogError(f"--format {fmt!r} is not a known log format (known: {', '.join(known)})")
    m = load_map(known[fmt])
    return ColumnMap(**{**m.__dict__, "name": fmt})
