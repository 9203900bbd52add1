"""The thresholds file: what ``bdob-gym calibrate`` writes and ``bdob-gym score --thresholds`` reads (so does
the file ``score --out`` writes, which embeds the same ``detectors`` table).

    {"format": "bdob-gym thresholds", "version": 1, "robot": "...",
     "detectors": {"<name or module:Class>": {"thresholds": [n values], "params": {...},
                                              "overrides": {...}, "class": "module:Class",
                                              "units": "N m", "peak": [n values]}},
     "calibration": {"logs": [...], "free_time_s": ..., "false_alarm_bound_per_hour": ..., ...},
     "franka": {"setCollisionBehavior": {...}}}

A detector is keyed by the name the user gave (a plug-in's ``module:Class`` included), so that it
survives the round trip. ``overrides`` are the parameters set with ``--detector-param``: thresholds are
valid for those parameters only, and scoring applies them again (and refuses others). Two simpler forms
are read too: ``{"<detector>": [n values]}`` and the list of results that version 1 of ``score --out``
wrote.

**Franka's form.** libfranka's ``Robot::setCollisionBehavior`` takes per-joint lower (contact) and upper
(collision) torque thresholds, for the acceleration and the nominal phases, on Franka's own external
torque estimate. From a calibrated ``vendor_estimate``: upper = the calibrated thresholds, lower = the
collision-free peak (a contact flag at the edge of the calibration data); the Cartesian force
thresholds are left at libfranka's example values (20 N, 20 N m), which this calibration does not see.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from bdob_gym.logs.errors import LogError, read_small_text

FORMAT = "bdob-gym thresholds"
VERSION = 1
_MAX_BYTES = 10_000_000
CARTESIAN_DEFAULTS = (20.0, 20.0, 20.0, 20.0, 20.0, 20.0)
"""libfranka's example Cartesian collision thresholds (N, N m), kept as they are."""


def franka_form(thresholds: list[float], peak: list[float]) -> dict:
    """The arguments of ``setCollisionBehavior`` from a calibrated ``vendor_estimate`` (module docstring)."""
    upper = [round(float(v), 3) for v in thresholds]
    lower = [round(min(float(p), u), 3) for p, u in zip(peak, upper, strict=True)]

    def braces(values) -> str:
        return "{{" + ", ".join(f"{v:g}" for v in values) + "}}"

    lo, up, cart = braces(lower), braces(upper), braces(CARTESIAN_DEFAULTS)
    call = f"robot.setCollisionBehavior({lo}, {up}, {lo}, {up}, {cart}, {cart}, {cart}, {cart});"
    return {
        "lower_torque_thresholds_acceleration": lower,
        "upper_torque_thresholds_acceleration": upper,
        "lower_torque_thresholds_nominal": lower,
        "upper_torque_thresholds_nominal": upper,
        "lower_force_thresholds_acceleration": list(CARTESIAN_DEFAULTS),
        "upper_force_thresholds_acceleration": list(CARTESIAN_DEFAULTS),
        "lower_force_thresholds_nominal": list(CARTESIAN_DEFAULTS),
        "upper_force_thresholds_nominal": list(CARTESIAN_DEFAULTS),
        "cpp": call,
    }


def document(robot: str, detectors: dict[str, dict], calibration: dict) -> dict:
    """The thresholds file's content."""
    out: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "robot": robot,
        "detectors": detectors,
        "calibration": calibration,
    }
    vendor = detectors.get("vendor_estimate")
    if vendor is not None and len(vendor["thresholds"]) == 7:
        out["franka"] = {"setCollisionBehavior": franka_form(vendor["thresholds"], vendor["peak"])}
    return out


def write(path: str | Path, content: dict) -> None:
    """Write atomically (a temporary file renamed), so that a killed run leaves the old file or the new."""
    path = Path(path)
    if path.is_dir():
        raise LogError(f"--out {path} is a folder; give a file name")
    if not path.parent.is_dir():
        raise LogError(f"--out {path}: folder {path.parent} does not exist")
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(content, indent=1, allow_nan=False))
    tmp.replace(path)


def read(path: str | Path, dof: int) -> dict[str, dict]:
    """{detector: {"thresholds": array (n,), "overrides": {...}}} from any of the forms the module
    docstring lists; one line naming the file on any problem."""
    path = Path(path)
    text = read_small_text(path, "thresholds file", _MAX_BYTES)
    try:
        given = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise LogError(f"{path}: not JSON ({exc})") from None
    entries: dict[str, Any]
    if isinstance(given, list):  # score --out, version 1
        keys = {"detector", "thresholds"}
        if not given or not all(isinstance(r, dict) and keys <= r.keys() for r in given):
            raise LogError(
                f"{path}: a JSON list that is not the results of bdob-gym score --out; thresholds are an "
                'object {"detector": [one value per joint]}'
            )
        entries = {r["detector"]: {"thresholds": r["thresholds"]} for r in given}
    elif isinstance(given, dict) and "detectors" in given:
        if given.get("format") not in (FORMAT, "bdob-gym score"):
            raise LogError(f"{path}: format {given.get('format')!r} is not {FORMAT!r}")
        if given.get("version") not in (VERSION, 2):
            raise LogError(f"{path}: version {given.get('version')!r} is not one this bdob-gym reads")
        entries = given["detectors"]
        if not isinstance(entries, dict):
            raise LogError(f"{path}: detectors must be an object")
    elif isinstance(given, dict):
        entries = {k: {"thresholds": v} for k, v in given.items()}
    else:
        entries = {}
    if not entries:
        raise LogError(f'{path}: thresholds must be a JSON object {{"detector": [one value per joint]}}')
    out = {}
    for name, entry in entries.items():
        values = entry.get("thresholds") if isinstance(entry, dict) else None
        try:
            array = np.array(values, dtype=float)
        except (TypeError, ValueError):
            array = np.array([])
        # one value per joint, or one for a scalar detector (the energy observer)
        if array.shape not in ((dof,), (1,)) or not np.all(np.isfinite(array)) or np.any(array <= 0):
            raise LogError(f"{path}: {name!r} needs {dof} positive finite thresholds, got {values!r}")
        # None: a form that does not record the parameters (not checked against --detector-param)
        overrides = entry.get("overrides") if isinstance(entry, dict) else None
        if overrides is not None and not isinstance(overrides, dict):
            raise LogError(f"{path}: {name!r} overrides must be an object")
        out[str(name)] = {"thresholds": array, "overrides": overrides}
    return out


def check_overrides(path: str | Path, name: str, stored: dict, given: dict) -> None:
    """Refuse scoring with parameters (``given`` by --detector-param) other than those the thresholds were
    calibrated with (``stored``; a parameter absent there had its default)."""
    norm = {k: list(v) if isinstance(v, tuple) else v for k, v in given.items()}
    for key in sorted(norm):
        a, b = stored.get(key, "its default"), norm[key]
        same = a == b or (
            isinstance(a, (int, float)) and isinstance(b, (int, float)) and math.isclose(a, b, rel_tol=1e-12)
        )
        if not same:
            raise LogError(
                f"{path}: {name} was calibrated with {key} = {a!r}, --detector-param gives {b!r}: thresholds "
                "hold for the parameters they were calibrated with; recalibrate with bdob-gym calibrate"
            )
