"""Labelled time series from the simulation, for training and testing learned detectors.

**Splits** of a benchmark suite (`bdob_gym.benchmark.suites`):

- ``test``: the suite's test scenarios on the robots the learner may see (every catalogue robot but the
  held-out ones): other physical robots of known robot types.
- ``heldout``: the suite's test scenarios on the held-out robots (`HELDOUT_ROBOTS` by default): robot
  types the learner never saw.
- ``train`` and ``val``: new scenarios on the robots the learner may see, with the same grid as the suite
  (task, speed, model error, sensors, contact presets, durations; collision-free episodes shortened to
  ``free_s``), on *fresh* physical robots. Their plant seeds differ from every plant seed of the suite
  (test, validation and calibration scenarios) and from each other's, and their episode seeds differ from
  every episode seed of the suite, so no test episode and no tested physical robot leaks into training
  (`check_disjoint`, run on every write).

**Format**: one NPZ file per episode under ``shards/`` (``00000.npz`` ...), written through a temporary
file and a rename, so that a killed run resumes where it stopped (finished shards are skipped);
``plan.json`` lists the scenarios, ``card.json`` (the dataset card) the suite, seeds, robots, counts and
the command. Per sample (rows; (T, n) arrays per joint, SI units):

- signals: ``t``, ``q``, ``dq``, ``tau``, ``tau_cmd``;
- nominal terms: ``M_diag`` (the diagonal of M(q); the full matrix is ``NominalModel.terms_batch`` of q),
  ``G``, ``Cdq``, ``CTdq``, ``friction``, ``p``, ``potential`` (T,);
- ``residual``: the ROB residual (`bdob_gym.detectors.rob`, defaults), NaN where it reports a fault;
  ``detector_fault`` (T,) bool;
- labels: ``label`` (T,) 0 none, 1 collision, 2 intended contact (from onset to end of the contact);
  ``contact`` (T,) index into the contact table or -1; ``link`` (T,) index into ``link_names`` of the link
  actually hit (the body that took the largest share of the impulse) or -1; ``force`` (T,) the peak contact
  force of the control step, N; ``tau_ext`` (T, n) the true external torque, N m; ``sensor_fault`` (T,);
- the contact table, one entry per contact: ``contact_kind``, ``contact_region``, ``contact_link``,
  ``contact_intended_link``, ``contact_onset``, ``contact_end`` (s), ``contact_peak_force``,
  ``contact_limit`` (N), ``contact_collision``, ``contact_observable`` (bool);
- ``meta``: JSON (scenario, robot, joint names, counts).

`read_shard` gives the arrays, `to_frame` a pandas DataFrame (one column per joint: ``q_0`` ...). Reading
a dataset as input (`bdob_gym.learn.shards`: `read_card`, `listed_shards`, `read_shard`, `check_meta`,
`check_content`) takes only the shards its card lists, of its split, and checks each before it is used;
a damaged one is one line naming it.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bdob_gym.benchmark import suites as suites_module
from bdob_gym.benchmark.suites import Scenario, stable_seed
from bdob_gym.learn import HELDOUT_ROBOTS, SPLITS
from bdob_gym.learn.shards import (  # reading a dataset as input, checked: part of this module's face
    FORMAT,
    FORMAT_VERSION,
    ShardError,
    check_content,
    check_meta,
    listed_shards,
    read_card,
    read_shard,
    shard_meta,
)

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "LABELS",
    "ShardError",
    "SplitSpec",
    "check_content",
    "check_disjoint",
    "check_meta",
    "listed_shards",
    "read_card",
    "read_shard",
    "record_shard",
    "scenarios",
    "shard_meta",
    "shard_paths",
    "to_frame",
    "write",
]

LABELS = {0: "none", 1: "collision", 2: "intended contact"}
SEED_TAG = "bdob-gym learn"


@dataclass(frozen=True)
class SplitSpec:
    """What a dataset holds.

    Attributes:
        suite: benchmark suite name.
        split: ``train``, ``val``, ``test`` or ``heldout``.
        heldout_robots: robot types never used for ``train`` and ``val``.
        physical_robots: fresh physical robots per (robot, task, speed, model error, sensors) grid point
            (``train`` and ``val``).
        free_s: length of the collision-free episodes of ``train`` and ``val``, s (None: the suite's).
        robots: only these robots (None: all of the split's).
        limit: only the first ``limit`` scenarios (None: all), for small datasets.
    """

    suite: str
    split: str
    heldout_robots: tuple[str, ...] = HELDOUT_ROBOTS
    physical_robots: int = 1
    free_s: float | None = 30.0
    robots: tuple[str, ...] | None = None
    limit: int | None = None

    def __post_init__(self) -> None:
        suites_module.make(self.suite)  # an unknown suite fails here, with the list of known ones
        if self.split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {self.split!r}")
        if not isinstance(self.physical_robots, int) or self.physical_robots < 1:
            raise ValueError(f"physical_robots must be a positive integer, got {self.physical_robots!r}")
        if self.free_s is not None and not (isinstance(self.free_s, (int, float)) and self.free_s > 0):
            raise ValueError(f"free_s must be a positive number of seconds or None, got {self.free_s!r}")
        if self.limit is not None and (not isinstance(self.limit, int) or self.limit < 1):
            raise ValueError(f"limit must be a positive integer or None, got {self.limit!r}")
        object.__setattr__(self, "heldout_robots", tuple(self.heldout_robots))
        if self.robots is not None:
            object.__setattr__(self, "robots", tuple(self.robots))


def _suite_seeds(suite: suites_module.Suite) -> tuple[set[int], set[int]]:
    """Every plant seed and every episode seed of the suite (test, validation, calibration)."""
    scenarios = list(suite.tests) + [s for group in suite.calibration().values() for s in group]
    return {s.plant_seed for s in scenarios}, {s.seed for s in scenarios}


def _fresh(parts: tuple, taken: set[int]) -> int:
    """A seed from ``parts`` that is not in ``taken`` (then added to it); deterministic."""
    salt = 0
    while True:
        seed = stable_seed(SEED_TAG, *parts, *((salt,) if salt else ()))
        if seed not in taken:
            taken.add(seed)
            return seed
        salt += 1


def _learning_plans(spec: SplitSpec) -> dict[str, list[Scenario]]:
    """The ``train`` and ``val`` scenarios (both, so that their seeds avoid each other)."""
    suite = suites_module.make(spec.suite)
    plants, seeds = _suite_seeds(suite)
    grid: dict[tuple, dict[tuple[str, float], None]] = {}
    for s in suite.tests:
        if s.robot in spec.heldout_robots:
            continue
        duration = s.duration_s
        if s.contacts == "off" and spec.free_s is not None:
            duration = min(duration, float(spec.free_s))
        grid.setdefault((s.robot, s.task, s.speed, s.model_error, s.sensors), {})[(s.contacts, duration)] = (
            None
        )
    plans: dict[str, list[Scenario]] = {}
    for split in ("train", "val"):
        out = []
        for (robot, task, speed, error, sensors), episodes in grid.items():
            for i in range(spec.physical_robots):
                plant_seed = _fresh((split, robot, error, sensors, i), plants)
                for contacts, duration in episodes:
                    seed = _fresh((split, robot, task, speed, error, sensors, contacts, duration, i), seeds)
                    out.append(
                        Scenario(
                            robot, task, speed, error, sensors, contacts, duration, seed, plant_seed, split
                        )
                    )
        plans[split] = out
    return plans


def scenarios(spec: SplitSpec) -> list[Scenario]:
    """The scenarios of ``spec``, in a fixed order."""
    suite = suites_module.make(spec.suite)
    if spec.split in ("train", "val"):
        chosen = _learning_plans(spec)[spec.split]
    else:
        held = spec.split == "heldout"
        chosen = [s for s in suite.tests if s.split == "test" and (s.robot in spec.heldout_robots) == held]
    if spec.robots is not None:
        chosen = [s for s in chosen if s.robot in spec.robots]
    return chosen[: spec.limit] if spec.limit is not None else chosen


def check_disjoint(spec: SplitSpec, chosen: list[Scenario]) -> dict:
    """For ``train`` and ``val``: raise unless ``chosen`` shares no plant seed and no episode seed with the
    suite (test, validation and calibration scenarios) and no robot with the held-out ones; the facts, for
    the card."""
    if spec.split not in ("train", "val"):
        return {}
    suite = suites_module.make(spec.suite)
    plants, seeds = _suite_seeds(suite)
    shared_plants = {s.plant_seed for s in chosen} & plants
    shared_seeds = {s.seed for s in chosen} & seeds
    held = {s.robot for s in chosen} & set(spec.heldout_robots)
    if shared_plants or shared_seeds or held:
        raise ValueError(
            f"{spec.split} split is not disjoint from suite {spec.suite!r}: plant seeds "
            f"{sorted(shared_plants)}, episode seeds {sorted(shared_seeds)}, held-out robots {sorted(held)}"
        )
    return {
        "plant_seeds_shared_with_suite": 0,
        "episode_seeds_shared_with_suite": 0,
        "heldout_robots_included": 0,
        "checked_against": "the suite's test, validation and calibration scenarios",
    }


# -- one shard ---------------------------------------------------------------------------------------------
def _labels(rec_t: np.ndarray, contacts, n: int) -> dict[str, np.ndarray]:
    from bdob_gym.benchmark import matching

    T = len(rec_t)
    dt = float(np.median(np.diff(rec_t))) if T > 1 else 1e-3
    label = np.zeros(T, dtype=np.int8)
    contact = np.full(T, -1, dtype=np.int16)
    link = np.full(T, -1, dtype=np.int16)
    force = np.zeros(T)
    link_names = sorted({c.link for c in contacts})
    for i, c in enumerate(contacts):
        span = (rec_t >= c.onset - 1e-9) & (rec_t <= c.end + 1e-9)
        if c.collision:
            label[span] = 1
        else:
            label[span & (label != 1)] = 2
        contact[span] = i
        link[span] = link_names.index(c.link)
        rows = np.rint((np.asarray(c.force_t, dtype=float) - rec_t[0]) / dt).astype(int)
        keep = (rows >= 0) & (rows < T)
        force[rows[keep]] = np.maximum(force[rows[keep]], np.asarray(c.force_n, dtype=float)[keep])
    table = {
        "contact_kind": np.array([c.kind for c in contacts], dtype=str),
        "contact_region": np.array([c.region for c in contacts], dtype=str),
        "contact_link": np.array([c.link for c in contacts], dtype=str),
        "contact_intended_link": np.array([c.intended_link for c in contacts], dtype=str),
        "contact_onset": np.array([c.onset for c in contacts], dtype=float),
        "contact_end": np.array([c.end for c in contacts], dtype=float),
        "contact_peak_force": np.array([c.peak_force for c in contacts], dtype=float),
        "contact_limit": np.array([c.limit for c in contacts], dtype=float),
        "contact_collision": np.array([c.collision for c in contacts], dtype=bool),
        "contact_observable": np.array([matching.is_observable(c) for c in contacts], dtype=bool),
    }
    return {
        "label": label,
        "contact": contact,
        "link": link,
        "force": force,
        "link_names": np.array(link_names, dtype=str),
        **table,
    }


def record_shard(scenario: Scenario, path: Path | str) -> dict:
    """Record ``scenario`` open loop and write its shard to ``path`` (atomically); returns its meta."""
    from bdob_gym import detectors
    from bdob_gym.benchmark import episodes

    path = Path(path)
    episode = episodes.run(scenario)
    robot, nominal = episodes.robot_and_nominal(scenario)
    rec = episode.recording
    terms = nominal.terms_batch(rec.q, rec.dq)
    rob = detectors.make("rob", robot, nominal=nominal).evaluate(rec, terms)
    n = robot.dof
    tau_cmd = rec.tau_cmd if rec.tau_cmd is not None else np.full_like(rec.tau, np.nan)
    tau_ext = episode.tau_ext if episode.tau_ext is not None else np.full_like(rec.tau, np.nan)
    arrays = {
        "t": rec.t,
        "q": rec.q,
        "dq": rec.dq,
        "tau": rec.tau,
        "tau_cmd": tau_cmd,
        "M_diag": np.diagonal(terms.M, axis1=1, axis2=2).copy(),
        "G": terms.G,
        "Cdq": terms.Cdq,
        "CTdq": terms.CTdq,
        "friction": terms.friction,
        "p": terms.p,
        "potential": terms.potential,
        "residual": rob.signal,
        "detector_fault": rob.fault != "",
        "tau_ext": tau_ext,
        "sensor_fault": np.asarray(episode.sensor_fault, dtype=bool),
        **_labels(rec.t, episode.contacts, n),
    }
    label = arrays["label"]
    meta = {
        "scenario": scenario.to_dict(),
        "key": scenario.key,
        "robot": robot.name,
        "dof": n,
        "joint_names": list(robot.joint_names),
        "samples": len(rec),
        "seconds": float(rec.t[-1] - rec.t[0]) if len(rec) > 1 else 0.0,
        "collisions": int(np.sum(arrays["contact_collision"])),
        "intended_contacts": int(np.sum(~arrays["contact_collision"])),
        "samples_by_label": {LABELS[k]: int(np.sum(label == k)) for k in LABELS},
    }
    arrays["meta"] = np.array(json.dumps(meta, sort_keys=True))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return meta


def to_frame(shard: dict[str, np.ndarray] | Path | str):
    """The per-sample columns of a shard as a pandas DataFrame (``name_i`` per joint; pandas needed)."""
    import pandas as pd

    data = read_shard(shard) if isinstance(shard, (str, Path)) else shard
    T = len(data["t"])
    columns: dict[str, np.ndarray] = {}
    for name, value in data.items():
        if (
            not isinstance(value, np.ndarray)
            or value.ndim == 0
            or len(value) != T
            or name.startswith("contact_")
        ):
            continue
        if value.ndim == 1:
            columns[name] = value
        else:
            for i in range(value.shape[1]):
                columns[f"{name}_{i}"] = value[:, i]
    return pd.DataFrame(columns)


def shard_paths(folder: Path | str) -> list[Path]:
    """The shard files of a dataset folder, in plan order (what lies there; training reads only those the
    card lists, `listed_shards`)."""
    return sorted((Path(folder) / "shards").glob("[0-9]*.npz"))


# -- the dataset -------------------------------------------------------------------------------------------
def write(
    spec: SplitSpec,
    out: Path | str,
    *,
    workers: int = 1,
    progress: bool = True,
    command: str | None = None,
) -> dict:
    """Write the dataset of ``spec`` into ``out`` (resuming a partial one); returns its card."""
    from tqdm import tqdm

    from bdob_gym.benchmark import runner

    out = Path(out)
    chosen = scenarios(spec)
    if not chosen:
        raise ValueError(f"split {spec.split!r} of suite {spec.suite!r} holds no scenario with these options")
    disjoint = check_disjoint(spec, chosen)
    plan = {"format": FORMAT, "version": FORMAT_VERSION, "spec": dataclasses.asdict(spec)}
    plan["scenarios"] = [s.to_dict() for s in chosen]
    plan_path = out / "plan.json"
    if plan_path.exists():
        previous = json.loads(plan_path.read_text())
        if previous != json.loads(json.dumps(plan)):
            raise ValueError(f"{out} holds another dataset (plan.json differs): choose another --out")
    else:
        runner.write_atomic(plan_path, json.dumps(plan, indent=1))
    paths = [out / "shards" / f"{i:05d}.npz" for i in range(len(chosen))]
    metas: dict[int, dict] = {}
    jobs = []
    for i, (scenario, path) in enumerate(zip(chosen, paths, strict=True)):
        if path.exists():
            meta = shard_meta(path)
            if meta["key"] != scenario.key:
                raise ValueError(f"{path} holds scenario {meta['key']}, the plan {scenario.key}")
            metas[i] = meta
        else:
            jobs.append((scenario, path))
    index = {str(p): i for i, p in enumerate(paths)}
    with tqdm(total=len(jobs), desc=f"dataset {spec.split}", unit="episode", disable=not progress) as bar:

        def keep(result: tuple[str, dict]) -> None:
            metas[index[result[0]]] = result[1]
            bar.update(1)

        runner.LocalExecutor(workers).map(_record_job, jobs, keep)
    card = _card(spec, chosen, [metas[i] for i in range(len(chosen))], disjoint, command)
    text = json.dumps(card, indent=1)
    runner.write_atomic(out / "card.json", text)
    return json.loads(text)


def _record_job(scenario: Scenario, path: Path) -> tuple[str, dict]:
    return str(path), record_shard(scenario, path)


def _card(
    spec: SplitSpec, chosen: list[Scenario], metas: list[dict], disjoint: dict, command: str | None
) -> dict:
    suite = suites_module.make(spec.suite)
    by_robot: dict[str, dict] = {}
    for m in metas:
        entry = by_robot.setdefault(
            m["robot"], {"episodes": 0, "samples": 0, "collisions": 0, "physical": set()}
        )
        entry["episodes"] += 1
        entry["samples"] += m["samples"]
        entry["collisions"] += m["collisions"]
        entry["physical"].add(m["scenario"]["plant_seed"])
    for entry in by_robot.values():
        entry["physical_robots"] = len(entry.pop("physical"))
    labels = {name: sum(m["samples_by_label"][name] for m in metas) for name in LABELS.values()}
    return {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "suite": suite.name,
        "suite_version": suite.version,
        "split": spec.split,
        "spec": dataclasses.asdict(spec),
        "robots": sorted({s.robot for s in chosen}),
        "heldout_robots": list(spec.heldout_robots),
        "plant_seeds": sorted({s.plant_seed for s in chosen}),
        "episode_seeds": [s.seed for s in chosen],
        "disjoint": disjoint,
        "counts": {
            "episodes": len(metas),
            "physical_robots": len({s.plant_seed for s in chosen}),
            "samples": sum(m["samples"] for m in metas),
            "seconds": sum(m["seconds"] for m in metas),
            "collisions": sum(m["collisions"] for m in metas),
            "intended_contacts": sum(m["intended_contacts"] for m in metas),
            "samples_by_label": labels,
            "by_robot": by_robot,
        },
        "shards": [f"shards/{i:05d}.npz" for i in range(len(metas))],
        "rob": {"detector": "rob", "params": "defaults"},
        "command": command if command is not None else " ".join(sys.argv),
    }
