"""Finding a robot by what a user types: a catalogue name, a registered name, or the path of an MJCF file.

    >>> from bdob_gym import robots
    >>> robots.resolve("IIWA").name                  # catalogue names in any capitalisation
    'iiwa'
    >>> robots.register("puma560", "arms/puma560.xml")
    >>> robots.resolve("puma560")                    # a registered name (a path or a factory)
    >>> robots.resolve("arms/puma560.xml")           # or the file itself

Other packages add robots through the entry-point group ``bdob_gym.robots``; the object an entry point
names is a factory (a callable returning a `Robot`), a `Robot`, or the path of an MJCF file::

    [project.entry-points."bdob_gym.robots"]
    puma560 = "my_arms.puma:make_puma560"

Names are matched without regard to case and shown as the catalogue (or the registration) spells them.
A name registered with `register` lives in this process (and in worker processes forked after it); a run
on Ray or in spawned workers names the robot by its path or by an entry point instead.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from bdob_gym.robots import catalogue
from bdob_gym.robots.robot import Robot

ENTRY_POINT_GROUP = "bdob_gym.robots"
MJCF_SUFFIXES = (".xml", ".mjcf")

RobotSource = str | os.PathLike | Callable[[], Robot]
"""What a name stands for: the path of an MJCF file (loaded with `bdob_gym.robots.from_mjcf` defaults) or
a factory returning a `Robot` (for a home pose, speed limits or a flange of one's own)."""

_registered: dict[str, tuple[str, Path | Callable[[], Robot]]] = {}  # casefolded name -> (name, source)
_built: dict[str, Robot] = {}  # casefolded registered name -> its robot
_files: dict[tuple[str, int, int], Robot] = {}  # (absolute path, mtime ns, size) -> its robot


def _plugins() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def _catalogue_spelling() -> dict[str, str]:
    return {name.casefold(): name for name in catalogue.names()}


def _check_name(name: Any) -> str:
    if not isinstance(name, str) or not name.strip() or name != name.strip():
        raise ValueError(f"robot name must be a non-empty string without surrounding spaces, got {name!r}")
    if "|" in name or "/" in name or "\\" in name or name.lower().endswith(MJCF_SUFFIXES):
        raise ValueError(f"robot name {name!r} must not contain '|', '/' or '\\' nor end in .xml or .mjcf")
    if name.casefold() in _catalogue_spelling():
        raise ValueError(
            f"robot name {name!r} is a catalogue robot ({_catalogue_spelling()[name.casefold()]})"
        )
    return name


def register(name: str, source: RobotSource, *, overwrite: bool = False) -> None:
    """Make ``name`` stand for a robot: ``source`` is the path of an MJCF file or a factory returning a
    `Robot` (called once, on first use).

    A path is checked now (it must be a file; a relative path is taken from the current folder); a
    factory's result is checked on first use. ``overwrite``: replace an earlier registration of ``name``
    (otherwise that raises ValueError)."""
    name = _check_name(name)
    key = name.casefold()
    if key in _registered and not overwrite:
        raise ValueError(f"robot name {name!r} is registered already (pass overwrite=True to replace it)")
    if isinstance(source, (str, os.PathLike)):
        path = Path(source).expanduser().resolve()
        if not path.is_file():
            raise ValueError(f"register({name!r}): source {str(source)!r} is not a file")
        entry: Path | Callable[[], Robot] = path
    elif callable(source):
        entry = source
    else:
        raise ValueError(
            f"register({name!r}): source must be an MJCF path or a callable returning a Robot, "
            f"got {type(source).__name__}"
        )
    _registered[key] = (name, entry)
    _built.pop(key, None)


def unregister(name: str) -> None:
    """Forget a name given to `register` (ValueError if it was not registered)."""
    if not isinstance(name, str) or name.casefold() not in _registered:
        raise ValueError(f"robot name {name!r} is not registered")
    _registered.pop(name.casefold())
    _built.pop(name.casefold(), None)


def names() -> list[str]:
    """Catalogue, registered and entry-point robot names, each as it is spelled where it was defined."""
    seen = {n.casefold() for n in catalogue.names()}
    out = list(catalogue.names())
    for key, (name, _) in _registered.items():
        if key not in seen:
            out.append(name)
            seen.add(key)
    for name in sorted(_plugins()):
        if name.casefold() not in seen:
            out.append(name)
            seen.add(name.casefold())
    return out


def canonical_name(name: str) -> str:
    """The catalogue's or the registration's spelling of ``name`` (``"IIWA"`` -> ``"iiwa"``), or ``name``
    unchanged when neither knows it (a path, or an entry-point name). Looks nothing up on disk."""
    if not isinstance(name, str):
        return name
    key = name.casefold()
    spelled = _catalogue_spelling().get(key)
    if spelled is not None:
        return spelled
    if key in _registered:
        return _registered[key][0]
    return name


def is_name(spec: str) -> bool:
    """Whether ``spec`` is a robot name (catalogue, registered or entry point, in any capitalisation), as
    `resolve` reads it, rather than a path."""
    if not isinstance(spec, str):
        return False
    key = spec.casefold()
    if key in _catalogue_spelling() or key in _registered:
        return True
    return not looks_like_path(spec) and key in {n.casefold() for n in _plugins()}


def looks_like_path(spec: str | os.PathLike[str]) -> bool:
    """Whether ``spec`` is meant as a file: a `Path`, or a string with a folder separator or an MJCF
    suffix (``.xml``, ``.mjcf``)."""
    if isinstance(spec, os.PathLike):
        return True
    return "/" in spec or os.sep in spec or spec.lower().endswith(MJCF_SUFFIXES)


def _from_file(path: Path) -> Robot:
    """`from_mjcf` with its defaults, once per version of the file (an edited file is read again)."""
    path = path.expanduser().resolve()
    stat = path.stat()
    key = (str(path), stat.st_mtime_ns, stat.st_size)
    if key not in _files:
        _files[key] = catalogue.from_mjcf(path)
    return _files[key]


def _built_from(what: str, obj: Any) -> Robot:
    """The robot an entry point's or a registration's object stands for."""
    if isinstance(obj, Robot):
        return obj
    if isinstance(obj, (str, os.PathLike)):
        path = Path(obj)
        if not path.is_file():
            raise ValueError(f"{what} names the MJCF file {str(obj)!r}, which is not a file")
        return _from_file(path)
    if callable(obj):
        robot = obj()
        if not isinstance(robot, Robot):
            raise ValueError(f"{what}: its factory returned {type(robot).__name__}, not a bdob_gym Robot")
        return robot
    raise ValueError(f"{what} is neither a Robot, a factory nor an MJCF path ({type(obj).__name__})")


def resolve(spec: str | os.PathLike[str] | Robot) -> Robot:
    """The robot ``spec`` names: a `Robot` (returned as is), a catalogue name in any capitalisation, a
    name given to `register`, an entry point of ``bdob_gym.robots``, or the path of an MJCF file.

    Raises ValueError naming ``spec`` when it is none of these (a path that is not a file included); an
    MJCF file that bdob-gym cannot drive is refused with its reason (`bdob_gym.robots.from_mjcf`)."""
    if isinstance(spec, Robot):
        return spec
    if isinstance(spec, os.PathLike):
        spec = os.fspath(spec)
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"robot must be a Robot, a robot name or an MJCF path, got {spec!r}")
    key = spec.casefold()
    spelled = _catalogue_spelling().get(key)
    if spelled is not None:
        return catalogue.builtin(spelled)
    if key in _registered:
        name, source = _registered[key]
        if key not in _built:
            _built[key] = _built_from(f"registered robot {name!r}", source)
        return _built[key]
    if not looks_like_path(spec):
        plugins = {n.casefold(): ep for n, ep in _plugins().items()}
        if key in plugins:
            return _built_from(f"entry point {plugins[key].name!r}", plugins[key].load())
    path = Path(spec)
    if path.is_file():
        return _from_file(path)
    if looks_like_path(spec):
        raise ValueError(f"robot {spec!r}: no such MJCF file ({path.expanduser().resolve()})")
    raise ValueError(
        f"unknown robot name {spec!r}; known robots: {', '.join(names())}; or give the path of an MJCF file"
    )
