"""A dataset folder as input (`bdob_gym.learn.dataset` writes them): its card, the shards the card lists,
and each shard's arrays, checked where they enter, before any training step.

- `read_card`: ``card.json`` is required (a folder without it is unfinished or no dataset) and names the
  split and the shards; `listed_shards` gives exactly those (a shard the card does not list is ignored,
  with a warning: a val shard copied in, a stray file, must not be trained on), refuses a listed one that
  is missing, and refuses a folder of another split than the one asked for.
- `check_meta`: a listed shard holds an episode of the card's split, with the episode seed the card lists
  at its place (a shard of another dataset copied over a listed one is refused).
- `read_shard`: every ``.npy`` header (`bdob_gym.learn.npzfile`) is checked against the arrays, dtypes
  and shapes the shard's ``meta`` implies before any data is read, within `MAX_SHARD_BYTES`.
- `check_content`: finite time stamps, strictly increasing; on every sample the detector accepts (finite
  residual, no detector fault, a finite commanded torque where one is logged) the signals the features
  read are finite (elsewhere NaN is data: a sensor's NaN fault, a residual's fault); labels in range.

Every refusal is one line naming the file (`ShardError`, a `ValueError`).
"""

from __future__ import annotations

import json
import logging
import re
from pathlib import Path

import numpy as np

from bdob_gym.learn import SPLITS, npzfile

log = logging.getLogger(__name__)

FORMAT = "bdob-gym learn dataset"
FORMAT_VERSION = 1
MAX_SHARD_BYTES = 2**30
"""The most data a shard may state, bytes (an episode of standard-v1, 12 s of a 7-joint arm, holds 8 MB)."""
MAX_META_BYTES = 2**20
"""The longest ``meta`` JSON of a shard, bytes."""
MAX_DOF = 64
"""The most joints a shard's arm may have."""
RECORD_AGAIN = "delete it and rerun bdob-gym dataset with the same options to record it again"

# Every array of a shard: its rows (T: samples, Tn: samples x joints, C: contacts, L: links hit, "": a
# scalar) and its dtype kind; `dataset.record_shard` writes them.
SHARD_ARRAYS: dict[str, tuple[str, str]] = {
    **{name: ("T", "f") for name in ("t", "potential", "force")},
    **{name: ("Tn", "f") for name in ("q", "dq", "tau", "tau_cmd", "M_diag", "G", "Cdq", "CTdq", "friction")},
    **{name: ("Tn", "f") for name in ("p", "residual", "tau_ext")},
    "detector_fault": ("T", "b"),
    "sensor_fault": ("T", "b"),
    "label": ("T", "i"),
    "contact": ("T", "i"),
    "link": ("T", "i"),
    "link_names": ("L", "U"),
    **{f"contact_{name}": ("C", "U") for name in ("kind", "region", "link", "intended_link")},
    **{f"contact_{name}": ("C", "f") for name in ("onset", "end", "peak_force", "limit")},
    "contact_collision": ("C", "b"),
    "contact_observable": ("C", "b"),
    "meta": ("", "U"),
}
FEATURE_INPUTS = ("tau", "dq", "G", "Cdq", "friction")
"""The signals the features read besides the residual and the commanded torque (`features.offline`)."""
_SHARD_NAME = re.compile(r"shards/[0-9]+\.npz")


class ShardError(npzfile.NpzError):
    """A dataset card or shard that cannot be used, in one line naming it."""


# -- the card ----------------------------------------------------------------------------------------------
def read_card(folder: Path | str) -> dict:
    """The dataset card of ``folder``, checked: format, split, the shards it lists and their seeds."""
    folder = Path(folder)
    path = folder / "card.json"
    if not folder.is_dir():
        raise ShardError(f"dataset folder {folder} does not exist (write one with bdob-gym dataset)")
    if not path.is_file():
        raise ShardError(
            f"{folder} holds no dataset card (card.json): it is no dataset or an unfinished one; write or "
            "finish it with bdob-gym dataset (it resumes)"
        )
    try:
        card = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ShardError(f"{path} is not a readable dataset card ({type(exc).__name__}: {exc})") from None
    if not isinstance(card, dict) or card.get("format") != FORMAT or card.get("version") != FORMAT_VERSION:
        raise ShardError(f"{path} is not a version-{FORMAT_VERSION} dataset card ({FORMAT!r})")
    if card.get("split") not in SPLITS:
        raise ShardError(f"{path}: key 'split' must be one of {SPLITS}, got {card.get('split')!r}")
    shards, seeds = card.get("shards"), card.get("episode_seeds")
    if not isinstance(shards, list) or not shards:
        raise ShardError(f"{path}: key 'shards' must list the dataset's shards, got {shards!r}")
    for entry in shards:
        if not isinstance(entry, str) or not _SHARD_NAME.fullmatch(entry):
            raise ShardError(f"{path}: key 'shards' lists {entry!r}, not a shard name (shards/00000.npz ...)")
    if len(set(shards)) != len(shards):
        raise ShardError(f"{path}: key 'shards' lists a shard twice")
    if (
        not isinstance(seeds, list)
        or len(seeds) != len(shards)
        or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds)
    ):
        raise ShardError(f"{path}: key 'episode_seeds' must list one integer seed per shard")
    return card


def listed_shards(folder: Path | str, split: str | None = None, card: dict | None = None) -> list[Path]:
    """The shards the card of ``folder`` lists, in its order; ``split``: the split the folder must be.
    A listed shard that is missing is refused; a shard file the card does not list is ignored, with a
    warning."""
    folder = Path(folder)
    card = read_card(folder) if card is None else card
    if split is not None and card["split"] != split:
        raise ShardError(
            f"{folder} is a {card['split']} dataset (card.json), not a {split} one: give a {split} split "
            f"(bdob-gym dataset --split {split})"
        )
    paths = [folder / entry for entry in card["shards"]]
    missing = [p for p in paths if not p.is_file()]
    if missing:
        raise ShardError(
            f"{missing[0]} is listed in {folder / 'card.json'} but missing ({len(missing)} of {len(paths)} "
            "shards missing): rerun bdob-gym dataset with the same options to record them"
        )
    listed = {p.name for p in paths}
    strays = sorted(p for p in (folder / "shards").glob("*.npz") if p.name not in listed)
    if strays:
        log.warning(
            "%s: %d shard file(s) not listed in card.json ignored (%s): a file the card does not list may "
            "come from another dataset or split",
            folder,
            len(strays),
            ", ".join(map(str, strays[:5])) + (", ..." if len(strays) > 5 else ""),
        )
    return paths


# -- one shard ---------------------------------------------------------------------------------------------
def _open(path: Path) -> npzfile.Npz:
    try:
        return npzfile.Npz(path)
    except npzfile.NpzError as exc:
        raise ShardError(f"{exc}; {RECORD_AGAIN}") from None


def _meta(npz: npzfile.Npz) -> dict:
    header = npz.header("meta")
    if header.shape != () or header.dtype.kind != "U":
        raise npz.error(f"array 'meta' has {header.describe()}, expected one JSON string")
    text = str(npz.read("meta", max_bytes=MAX_META_BYTES))
    try:
        meta = json.loads(text)
    except ValueError as exc:
        raise npz.error(f"array 'meta' is not JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise npz.error(f"array 'meta' must be a JSON object, got {type(meta).__name__}")
    checks = {
        "samples": lambda v: _is_int(v) and v >= 1,
        "dof": lambda v: _is_int(v) and 1 <= v <= MAX_DOF,
        "collisions": lambda v: _is_int(v) and v >= 0,
        "intended_contacts": lambda v: _is_int(v) and v >= 0,
        "robot": lambda v: isinstance(v, str),
        "scenario": lambda v: (
            isinstance(v, dict)
            and isinstance(v.get("split"), str)
            and isinstance(v.get("contacts"), str)
            and _is_int(v.get("seed"))
        ),
    }
    for key, ok in checks.items():
        if key not in meta or not ok(meta[key]):
            raise npz.error(f"array 'meta' key {key!r} is missing or invalid ({meta.get(key)!r})")
    return meta


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def shard_meta(path: Path | str) -> dict:
    """Only the ``meta`` of a shard (checked; the only array read)."""
    path = Path(path)
    with _open(path) as npz:
        try:
            return _meta(npz)
        except npzfile.NpzError as exc:
            raise ShardError(f"{exc}; {RECORD_AGAIN}") from None


def read_shard(path: Path | str) -> dict[str, np.ndarray]:
    """All arrays of a shard (``meta`` parsed into a dict); every array's header is checked against the
    shapes ``meta`` implies before any data is read."""
    path = Path(path)
    with _open(path) as npz:
        try:
            meta = _meta(npz)
            T, dof = meta["samples"], meta["dof"]
            C = meta["collisions"] + meta["intended_contacts"]
            total = sum(_check_header(npz, name, T, dof, C) for name in SHARD_ARRAYS)
            if total > MAX_SHARD_BYTES:
                raise npz.error(f"its arrays claim {total} bytes, more than {MAX_SHARD_BYTES}")
            out: dict = {
                name: npz.read(name, max_bytes=npz.header(name).nbytes)
                for name in SHARD_ARRAYS
                if name != "meta"
            }
        except npzfile.NpzError as exc:
            raise ShardError(f"{exc}; {RECORD_AGAIN}") from None
    out["meta"] = meta
    return out


def _check_header(npz: npzfile.Npz, name: str, T: int, dof: int, C: int) -> int:
    """The bytes array ``name`` states, after its header matched the shape its meta implies."""
    rows, kind = SHARD_ARRAYS[name]
    header = npz.header(name)
    if rows == "L":  # the links the contacts hit: at most one per contact
        fits, wanted = len(header.shape) == 1 and header.shape[0] <= C, f"(at most {C},)"
    else:
        expected = {"T": (T,), "Tn": (T, dof), "C": (C,), "": ()}[rows]
        fits, wanted = header.shape == expected, str(expected)
    if not fits or header.dtype.kind != kind:
        raise npz.error(
            f"array {name!r} has {header.describe()}, expected shape {wanted} of kind {kind!r} (its meta "
            f"states {T} samples, {dof} joints, {C} contacts)"
        )
    return header.nbytes


# -- what a shard holds ------------------------------------------------------------------------------------
def check_meta(meta: dict, path: Path | str, card: dict, index: int) -> None:
    """Refuse a shard that is not the episode ``card`` lists at ``index``: another split, another seed."""
    split = card["split"]
    wanted = split if split in ("train", "val") else "test"  # test and heldout episodes are suite tests
    got = meta["scenario"]["split"]
    if got != wanted:
        raise ShardError(
            f"{path} holds a {got} episode, but {Path(path).parent.parent / 'card.json'} lists it in the "
            f"{split} split: a shard of another dataset, refused (it would leak {got} data into {split})"
        )
    seed, listed = meta["scenario"]["seed"], card["episode_seeds"][index]
    if seed != listed:
        raise ShardError(
            f"{path} holds episode seed {seed}, but card.json lists seed {listed} at its place: a shard of "
            "another dataset, refused"
        )


def check_content(data: dict, path: Path | str, labelled: bool = True) -> None:
    """Refuse a shard whose time stamps, accepted signals or (``labelled``) labels are not what a recording
    gives (see the module's docstring), in one line naming the array and its first bad row."""
    t = data["t"]

    def bad(name: str, row: int, what: str, where: str = "") -> ShardError:
        per_sample = name != "t" and SHARD_ARRAYS[name][0] in ("T", "Tn")
        when = f" (t = {t[row]:.6g} s)" if per_sample else ""
        return ShardError(f"{path}: array {name!r} {what} at row {row}{when}{where}; {RECORD_AGAIN}")

    finite_t = np.isfinite(t)
    if not np.all(finite_t):
        raise bad("t", int(np.argmin(finite_t)), "is not finite (NaN or infinite)")
    steps = np.diff(t) > 0
    if not np.all(steps):
        raise bad("t", int(np.argmin(steps)) + 1, "does not increase")
    accepted = np.all(np.isfinite(data["residual"]), axis=1) & ~np.asarray(data["detector_fault"], dtype=bool)
    tau_cmd = data["tau_cmd"]
    if np.any(np.isfinite(tau_cmd)):  # all NaN: no commanded torque logged
        accepted &= np.all(np.isfinite(tau_cmd), axis=1)
    for name in FEATURE_INPUTS:
        wrong = accepted & ~np.all(np.isfinite(data[name]), axis=1)
        if np.any(wrong):
            raise bad(name, int(np.argmax(wrong)), "is not finite", ", a sample the detector accepts")
    if not labelled:
        return
    C = len(data["contact_onset"])
    for name, low, high in (
        ("label", 0, 2),
        ("contact", -1, C - 1),
        ("link", -1, len(data["link_names"]) - 1),
    ):
        wrong = (data[name] < low) | (data[name] > high)
        if np.any(wrong):
            raise bad(name, int(np.argmax(wrong)), f"is outside [{low}, {high}]")
    for name in ("force", "contact_onset", "contact_end"):
        wrong = ~np.isfinite(data[name])
        if np.any(wrong):
            raise bad(name, int(np.argmax(wrong)), "is not finite (NaN or infinite)")
