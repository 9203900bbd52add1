"""Finding detectors by name: the built-ins, ``module:Class`` paths, and the entry-point group
``bdob_gym.detectors`` through which other packages register theirs."""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points
from typing import Any

from bdob_gym.detectors.base import Detector, StopRule
from bdob_gym.detectors.monitor import FaultMonitor
from bdob_gym.nominal import NominalModel
from bdob_gym.robots import catalogue
from bdob_gym.robots.robot import Robot

BUILTIN = {
    "rob": "bdob_gym.detectors.rob:ROB",
    "dob": "bdob_gym.detectors.dob:DOB",
    "fixed_band_dob": "bdob_gym.detectors.fixed_band:FixedBandDOB",
    "bdob": "bdob_gym.detectors.bdob:BdDOB",
    "energy": "bdob_gym.detectors.energy:EnergyObserver",
    "torque_threshold": "bdob_gym.detectors.torque_threshold:TorqueThreshold",
}
LEARNED = {
    "learned_cnn": "bdob_gym.learn.detectors:LearnedCNN",
    "learned_ae": "bdob_gym.learn.detectors:LearnedAE",
}
"""Learned detectors (`bdob_gym.learn`): registered, but not in the benchmark's default set (``BUILTIN``)."""
ENTRY_POINT_GROUP = "bdob_gym.detectors"


def _plugins() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def names() -> list[str]:
    """Built-in, learned and entry-point detector names."""
    return list(BUILTIN) + list(LEARNED) + sorted(set(_plugins()) - set(BUILTIN) - set(LEARNED))


def _load(path: str) -> type[Detector]:
    module, _, attr = path.partition(":")
    try:
        cls = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"detector {path!r} cannot be imported: {exc}") from exc
    if not (isinstance(cls, type) and issubclass(cls, Detector)):
        raise ValueError(f"detector {path!r} is not a bdob_gym.detectors.Detector subclass")
    return cls


MONITORED = "+monitor"
"""Suffix of a detector name that adds the shared sensor-fault monitor (``bdob+monitor``: `make` with
``monitor=True``), so that a benchmark can score a detector with and without it under two names."""


def split_monitored(name: str) -> tuple[str, bool]:
    """``("bdob", True)`` for ``"bdob+monitor"``, ``(name, False)`` otherwise."""
    if name.endswith(MONITORED) and len(name) > len(MONITORED):
        return name[: -len(MONITORED)], True
    return name, False


def detector_class(name: str) -> type[Detector]:
    """The class behind a detector name or a ``module:Class`` path (``NAME+monitor``: NAME's)."""
    name, _ = split_monitored(name)
    if name in BUILTIN:
        return _load(BUILTIN[name])
    if name in LEARNED:
        return _load(LEARNED[name])
    plugins = _plugins()
    if name in plugins:
        cls = plugins[name].load()
        if not (isinstance(cls, type) and issubclass(cls, Detector)):
            raise ValueError(f"entry point {name!r} is not a Detector subclass")
        return cls
    if ":" in name:
        return _load(name)
    raise ValueError(f"unknown detector name {name!r}; known detectors: {', '.join(names())}")


def make(
    name: str,
    robot: Robot | str,
    *,
    stop: StopRule | None = None,
    nominal: NominalModel | None = None,
    monitor: FaultMonitor | bool | None = None,
    **params: Any,
) -> Detector:
    """Build detector ``name`` for ``robot`` with parameters ``params`` (fields of its ``Params``).

    ``monitor``: a `FaultMonitor` (the detector keeps its own with those parameters), True (the
    defaults) or None (none, the default): sensor faults it flags stop the arm as input faults. A name
    ending in ``+monitor`` (`MONITORED`) asks for the default monitor."""
    cls = detector_class(name)
    if split_monitored(name)[1] and monitor is None:
        monitor = True
    robot = catalogue.make(robot) if isinstance(robot, str) else robot
    fields = getattr(cls.Params, "__dataclass_fields__", {})
    unknown = set(params) - set(fields)
    if unknown:
        raise ValueError(
            f"unknown parameter(s) {', '.join(sorted(unknown))} for detector {name!r}; "
            f"its parameters: {', '.join(fields)}"
        )
    extra = {} if monitor is None else {"monitor": monitor}  # a plug-in's own __init__ may not take it
    return cls(robot, cls.Params(**params), stop=stop, nominal=nominal, **extra)
