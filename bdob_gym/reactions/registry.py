"""Finding reactions by name: the built-ins, ``module:Class`` paths, and the entry-point group
``bdob_gym.reactions`` through which other packages register theirs."""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points
from typing import Any

from bdob_gym.reactions.base import Reaction
from bdob_gym.robots import catalogue
from bdob_gym.robots.robot import Robot

BUILTIN = {
    "brake_hold": "bdob_gym.reactions.brake_hold:BrakeHold",
    "cat0": "bdob_gym.reactions.cat0:Cat0Stop",
    "cat2": "bdob_gym.reactions.cat2:Cat2Stop",
    "reflex": "bdob_gym.reactions.reflex:Reflex",
    "retreat": "bdob_gym.reactions.retreat:Retreat",
    "compliant_hold": "bdob_gym.reactions.compliant_hold:CompliantHold",
}
DEFAULT = "brake_hold"
ENTRY_POINT_GROUP = "bdob_gym.reactions"


def _plugins() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def names() -> list[str]:
    """Built-in and entry-point reaction names."""
    return list(BUILTIN) + sorted(set(_plugins()) - set(BUILTIN))


def _checked(cls: object, what: str) -> type[Reaction]:
    if not (isinstance(cls, type) and issubclass(cls, Reaction)):
        raise ValueError(f"{what} is not a bdob_gym.reactions.Reaction subclass")
    return cls


def _load(path: str) -> type[Reaction]:
    module, _, attr = path.partition(":")
    try:
        cls = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"reaction {path!r} cannot be imported: {exc}") from exc
    return _checked(cls, f"reaction {path!r}")


def reaction_class(name: str) -> type[Reaction]:
    """The class behind a reaction name or a ``module:Class`` path."""
    if name in BUILTIN:
        return _load(BUILTIN[name])
    plugins = _plugins()
    if name in plugins:
        return _checked(plugins[name].load(), f"entry point {name!r}")
    if ":" in name:
        return _load(name)
    raise ValueError(f"unknown reaction name {name!r}; known reactions: {', '.join(names())}")


def make(name: str, robot: Robot | str, **params: Any) -> Reaction:
    """Build reaction ``name`` for ``robot`` with parameters ``params`` (fields of its ``Params``)."""
    cls = reaction_class(name)
    robot = catalogue.make(robot) if isinstance(robot, str) else robot
    fields = getattr(cls.Params, "__dataclass_fields__", {})
    unknown = set(params) - set(fields)
    if unknown:
        raise ValueError(
            f"unknown parameter(s) {', '.join(sorted(unknown))} for reaction {name!r}; "
            f"its parameters: {', '.join(fields) or 'none'}"
        )
    return cls(robot, cls.Params(**params))
