"""A log file, through its column map, into the `Recording` the simulation gives (SI units, bdob-gym's
signs), with its labels, the robot's own external-torque estimate and what cleaning did.

Checks where the data enters, each one line naming the file, the row and the column: fields that are not
finite numbers; the time line (`bdob_gym.logs.clean`); the joint count against the robot; joint
positions outside the robot's joint range (a log in degrees is named as such); velocities against the
differenced positions (deg/s named as such).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bdob_gym.logs import clean
from bdob_gym.logs.columns import ANGLE_UNITS, LABELS, NATIVE, SPEED_UNITS, TIME_UNITS, ColumnMap
from bdob_gym.logs.errors import LogError
from bdob_gym.logs.table import open_table
from bdob_gym.robots.robot import Robot
from bdob_gym.truth import Recording

RANGE_SLACK_RAD = 0.2
"""How far (rad) a logged joint position may lie outside the robot's joint range before the log is
refused: encoder calibration and the limit switches' own slack stay well inside it."""


@dataclass(frozen=True)
class Log:
    """One log, read and cleaned.

    Attributes:
        path: the file.
        recording: t (s, from the log's start), q, q', tau (the measured torque), tau_cmd or None.
        contact, interaction: label per row (bool) or None.
        tau_vendor: the robot's own external-torque estimate (T, n) in N m, or None.
        time_line: repeats dropped, rows moved, period and jitter.
        format: the column map's name.
    """

    path: Path
    recording: Recording
    contact: np.ndarray | None
    interaction: np.ndarray | None
    tau_vendor: np.ndarray | None
    time_line: clean.TimeLine
    format: str

    @property
    def period_s(self) -> float:
        return self.time_line.period_s


def load(
    path: str | Path,
    robot: Robot | int,
    *,
    cmap: ColumnMap = NATIVE,
    sort: bool = False,
    max_gap_s: float = clean.MAX_GAP_S,
) -> Log:
    """Read ``path`` for ``robot`` (a `Robot`, or just its joint count, which skips the range checks).

    Raises `LogError`, one line naming the file, column and row, for every refusal the module docstrings
    of this module and of `bdob_gym.logs.clean` list."""
    if not (isinstance(max_gap_s, (int, float)) and math.isfinite(max_gap_s) and max_gap_s > 0):
        raise LogError(f"--max-gap-s must be a positive finite number of seconds, got {max_gap_s!r}")
    dof = robot if isinstance(robot, int) else robot.dof
    path = Path(path)
    table = open_table(path, cmap)
    if table.names is not None:
        joints = cmap.joints_in(table.names)
        if joints and joints != dof:
            first, last = (cmap.signals["q"].format(i=k, j=k + 1) for k in (0, joints - 1))
            raise LogError(
                f"{path}: the log has {joints} joints ({first}..{last}), the robot {dof}: "
                "pass the --robot the log was recorded on"
            )
    columns: list[tuple[str, object]] = [("t", cmap.time)]
    missing = []
    present: dict[str, bool] = {}
    for signal in cmap.signals:
        wanted = cmap.columns(signal, dof)
        there = all(table.has(c) for c in wanted)
        if signal in cmap.optional and not there:
            continue
        missing += [str(c) for c in wanted if not table.has(c)]
        present[signal] = True
        columns += [(f"{signal}{k}", c) for k, c in enumerate(wanted)]
    if missing:
        required = [str(c) for s in ("q", "dq", "tau") for c in cmap.columns(s, dof)]
        raise LogError(
            f"{path}: missing column(s) {', '.join(missing)} (a {dof}-joint robot needs "
            f"{[str(cmap.time), *required]} by column map {cmap.name})"
        )
    for label in LABELS:
        column = cmap.labels.get(label)
        if column is None or (label in cmap.optional and not table.has(column)):
            continue
        present[label] = True
        columns.append((label, column))
    indices = [table.index(c, name) for name, c in columns]
    labels = [str(c) if not isinstance(c, int) else f"{c} ({name})" for name, c in columns]
    data = table.floats(indices, labels)
    lines = np.arange(len(data)) + 1 + table.header_rows
    finite = np.isfinite(data)
    if not finite.all():
        r, j = np.argwhere(~finite)[0]
        raise LogError(f"{path}: row {lines[r]}, column {labels[j]}: {data[r, j]} is not a finite number")
    if len(data) < 3:
        raise LogError(f"{path}: needs at least 3 rows, has {len(data)}")
    t = data[:, 0] * TIME_UNITS[cmap.time_unit]
    if cmap.time_unit.startswith("unix"):
        t = t - t.min()
    perm, moved = clean.order(path, t, lines, sort)
    t, data, lines = t[perm], data[perm], lines[perm]
    keep = clean.drop_repeats(path, t, data, lines, labels)
    repeats = int((~keep).sum())
    t, data, lines = t[keep], data[keep], lines[keep]
    period, dt = clean.check_time(path, t, lines, max_gap_s)
    t = t - t[0] if cmap.time_unit.startswith("unix") else t
    at = {name: j for j, (name, _) in enumerate(columns)}

    def block(signal: str) -> np.ndarray | None:
        if signal not in present:
            return None
        return data[:, [at[f"{signal}{k}"] for k in range(dof)]]

    q = block("q") * ANGLE_UNITS[cmap.q_unit]
    dq = block("dq") * SPEED_UNITS[cmap.dq_unit]
    tau = block("tau") * np.array(cmap.sign("tau_sign", dof))
    tau_cmd = block("tau_cmd")
    vendor = block("tau_ext")
    if vendor is not None:
        vendor = vendor * np.array(cmap.sign("tau_ext_sign", dof))
    if not isinstance(robot, int):
        check_units(path, cmap, robot, t, q, dq, lines)
    rec = Recording(t=t, q=q, dq=dq, tau=tau, tau_cmd=tau_cmd)

    def label(name: str) -> np.ndarray | None:
        return data[:, at[name]] > cmap.label_threshold if name in present else None

    return Log(
        path=path,
        recording=rec,
        contact=label("contact"),
        interaction=label("interaction"),
        tau_vendor=vendor,
        time_line=clean.time_line(t, dt, period, repeats, moved),
        format=cmap.name,
    )


def check_units(
    path: Path, cmap: ColumnMap, robot: Robot, t: np.ndarray, q: np.ndarray, dq: np.ndarray, lines: np.ndarray
) -> None:
    """Refuse positions outside the joint range and velocities that disagree with the differenced
    positions by the degree factor, naming the unit suspected."""
    low, high = robot.q_min - RANGE_SLACK_RAD, robot.q_max + RANGE_SLACK_RAD
    out = (q < low) | (q > high)
    if out.any():
        r, j = np.argwhere(out)[0]
        column = cmap.columns("q", robot.dof)[j]
        rad = np.deg2rad(q[:, j]) if cmap.q_unit == "rad" else None
        hint = (
            '; it looks like degrees: set joints.q_unit = "deg" in a column map'
            if rad is not None and np.all((rad >= low[j]) & (rad <= high[j]))
            else f": is {robot.name!r} the arm the log was recorded on?"
        )
        raise LogError(
            f"{path}: row {lines[r]}, column {column}: q = {q[r, j]:.4g} rad lies outside {robot.name}'s "
            f"joint range [{robot.q_min[j]:.3g}, {robot.q_max[j]:.3g}] rad{hint}"
        )
    # q' against the differenced q, on joints that move enough for the ratio to be clear
    dq_diff = np.diff(q, axis=0) / np.diff(t)[:, None]
    mid = 0.5 * (dq[1:] + dq[:-1])
    for j in range(robot.dof):
        moving = np.abs(mid[:, j]) > 0.05
        if moving.sum() < 20:
            continue
        slope = float(mid[moving, j] @ dq_diff[moving, j] / (dq_diff[moving, j] @ dq_diff[moving, j]))
        for factor, unit in ((180 / math.pi, 'deg/s: set joints.dq_unit = "deg/s"'), (math.pi / 180, "")):
            if 0.7 * factor < slope < 1.4 * factor and unit:
                column = cmap.columns("dq", robot.dof)[j]
                raise LogError(
                    f"{path}: column {column}: q' is {slope:.3g} times the differenced q; it looks "
                    f"like {unit} in a column map"
                )


def read_log(
    path: str | Path, dof: int, *, max_gap_s: float = clean.MAX_GAP_S
) -> tuple[Recording, np.ndarray | None, np.ndarray | None]:
    """A native-format log as (`Recording`, contact labels, interaction labels)."""
    log = load(path, dof, max_gap_s=max_gap_s)
    return log.recording, log.contact, log.interaction
