"""Simulation backends of benchmark scenarios.

A scenario whose task is ``<backend>/<Task>`` (``robosuite/Lift``) runs in the backend registered under
that name; any other task runs in bdob-gym's own environments (`bdob_gym.benchmark.episodes`). A backend
is a module (or object) with

    run(scenario, detector=None) -> Episode          # open loop, or the detector stopping the arm
    robot_and_nominal(scenario) -> (Robot, NominalModel)

Built in: ``robosuite`` (`bdob_gym.integrations.robosuite.bench`; it needs the extra
``pip install "bdob-gym[robosuite]"``, and without it loading it fails with one line saying so).
Plug-ins: `register`, or the entry-point group ``bdob_gym.backends`` (name -> ``module`` or
``module:object``). Backends load on first use, so that naming one costs nothing until a scenario runs
in it. Closed loops of a backend rerun the episode with the
detector (no branching), and keep the backend's own stop reaction.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points

ENTRY_POINT_GROUP = "bdob_gym.backends"
BUILTIN: dict[str, str] = {"robosuite": "bdob_gym.integrations.robosuite.bench"}
_registered: dict[str, object] = {}


def register(name: str, backend: object | str) -> None:
    """Register ``backend`` (a module, an object with ``run`` and ``robot_and_nominal``, or a
    ``"module"``/``"module:object"`` path loaded on first use) for tasks ``<name>/<Task>``."""
    if not isinstance(name, str) or not name or "/" in name:
        raise ValueError(f"backend name must be a non-empty string without '/', got {name!r}")
    _registered[name] = backend


def name_of(task: str) -> str | None:
    """The backend a task runs in (the part before ``/``), or None for bdob-gym's own environments."""
    return task.split("/", 1)[0] if "/" in task else None


def for_task(task: str):
    """The backend of ``task`` (see the module docstring), or None for bdob-gym's own tasks; an unknown
    backend fails with one line naming the task and the known backends."""
    name = name_of(task)
    if name is None:
        return None
    backend = _registered.get(name) or BUILTIN.get(name)
    if backend is None:
        found = {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}
        if name not in found:
            known = ", ".join(sorted({*BUILTIN, *_registered, *found}))
            raise ValueError(f"task {task!r}: no backend {name!r} (known: {known})")
        backend = found[name].value
    if isinstance(backend, str):
        module, _, attr = backend.partition(":")
        loaded = importlib.import_module(module)
        backend = getattr(loaded, attr) if attr else loaded
        _registered[name] = backend
    return backend
