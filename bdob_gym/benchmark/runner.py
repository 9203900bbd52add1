"""The benchmark protocol, its storage and its executors.

Protocol, version 1 (suites of version >= 1; version 0 differed in the calibration and the matching):

1. **Calibrate** as a deployment does: per physical robot and task (calibration key), record a long
   collision-free run (``Suite.calibration_s``, 60 s in ``standard-v1``) and set every detector's
   thresholds ``CALIBRATION_MARGIN`` above the peak of its signal. Samples that the detector reports as
   faults, and the windows of injected sensor faults plus ``FAULT_TAIL_S`` after each, are left out of
   the peak. A detector that ships fixed thresholds (``Detector.calibrated = False``, the vendor
   baseline) keeps them.
2. **Record** each test and validation episode once, open-loop (nobody stops the arm), with the ground
   truth from the physics (`bdob_gym.benchmark.episodes`).
3. **Replay** the recording through every detector (offline, vectorised, identical inputs for all) and
   match alarms to contacts (`bdob_gym.benchmark.matching`) at every threshold scale of ``SCALES``
   (x the calibrated thresholds): the trade-off curve, and the operating points that the report picks
   on the validation split.
4. **Closed loop** at the calibrated thresholds: the episode again with the arm stopped from each
   detector's first alarm on, for the force after the stop (the harm metrics of `report`).

Storage in the output folder: ``calibration/<key>.json`` (written to a temporary file and renamed) and
``episodes.jsonl``, one line per (scenario, detector), appended and fsync'ed as each scenario completes. A
killed run restarted with ``resume=True`` keeps every complete line (a torn last line is dropped) and runs
only what is missing. Each unit of work is a pure function of its inputs, so the results do not depend on
the number of workers or the executor.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from bdob_gym import detectors
from bdob_gym import reactions as reactions_mod
from bdob_gym.benchmark import backends, episodes, matching
from bdob_gym.benchmark.suites import Scenario, Suite
from bdob_gym.benchmark.workers import exit_with_parent
from bdob_gym.detectors.base import StopRule

CALIBRATION_MARGIN = 0.25
CALIBRATION_FLOOR = 1e-3
"""Smallest threshold, in the detector's units (guards an all-zero signal)."""
FAULT_TAIL_S = 3.0
"""Time after an injected sensor fault during which calibration ignores the signal, s: the filters settle
(BdDOB's high-pass corner at standstill, U = 2 rad/s, decays by e^-6 in 3 s)."""
SCALES = tuple(float(2.0 ** (k / 8)) for k in range(-8, 49))
"""Threshold scales of the trade-off curve and of the operating points: 0.5x to 64x the calibrated
thresholds in steps of 2^(1/8) (9 %). The operating point of a budget is the smallest of them that meets
it on validation (`bdob_gym.benchmark.scoring`); ``free_ratio_max`` in each row says which scale would
silence an episode's collision-free motion altogether, so that a budget that 64x does not meet is shown
with the scale it needs."""
ROC_SCALES = (0.5, 0.71, 1.0, 1.41, 2.0, 2.83, 4.0)
"""Version 0's ROC scales (rounded members of ``SCALES``)."""
EPISODES_FILE = "episodes.jsonl"
CLOSED_FILE = "closed.jsonl"
"""Closed loops at the operating point (suites with a ``stop_budget``): one line per (episode, detector)."""
QUASI_STATIC = ("push", "clamp")
FORCE_AFTER_S = 0.5
"""The harm metrics' force "0.5 s after detection" (a clamp the reaction has had time to release), s."""
DEFAULT_REACTION = reactions_mod.DEFAULT


# -- storage ----------------------------------------------------------------------------------------------
def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (never a half-written file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + f".tmp{os.getpid()}")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def append_lines(path: Path, rows: Iterable[dict]) -> None:
    """Append JSON lines and fsync them (a kill leaves at most one torn line, dropped on resume)."""
    with open(path, "a") as f:
        for row in rows:
            f.write(json.dumps(row, sort_keys=True) + "\n")
        f.flush()
        os.fsync(f.fileno())


def read_lines(path: Path, repair: bool = False) -> list[dict]:
    """The complete lines of ``path``; with ``repair`` a torn last line is cut off the file."""
    if not path.exists():
        return []
    data = path.read_bytes()
    complete = data[: data.rfind(b"\n") + 1]
    if repair and len(complete) != len(data):
        with open(path, "r+b") as f:
            f.truncate(len(complete))
    rows, seen = [], {}
    for number, line in enumerate(complete.decode().splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            unit = (row["key"], row["detector"])
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise ValueError(f"{path}:{number}: not a result line ({type(exc).__name__}: {exc})") from None
        if unit in seen:
            raise ValueError(f"{path}:{number}: duplicate of line {seen[unit]} ({unit[1]} on {unit[0]})")
        seen[unit] = number
        rows.append(row)
    return rows


def calibration_path(out: Path, key: str, detector_names: list[str]) -> Path:
    digest = hashlib.sha1(("|".join([key, *detector_names])).encode()).hexdigest()[:16]
    return out / "calibration" / f"{digest}.json"


# -- units of work (pure functions, picklable, run in workers) --
def calibration_mask(recorded: episodes.Episode) -> np.ndarray:
    """Samples that calibration may use: outside injected sensor faults and ``FAULT_TAIL_S`` after them."""
    t, fault = recorded.recording.t, np.asarray(recorded.sensor_fault, dtype=bool)
    usable = ~fault
    for end in t[np.flatnonzero(fault[:-1] & ~fault[1:])]:
        usable &= ~((t > end) & (t <= end + FAULT_TAIL_S))
    return usable


def calibrated_thresholds(det, batches: list[tuple], masks: list[np.ndarray]) -> tuple[np.ndarray, int]:
    """``CALIBRATION_MARGIN`` above the peak |signal| per channel over the usable samples (``masks``) of
    collision-free ``batches`` (recording, terms) that the detector does not report as faults; and the
    number of usable samples it reported as faults."""
    peak, reported = np.zeros(det.channels), 0
    for (rec, terms), usable in zip(batches, masks, strict=True):
        result = det.evaluate(rec, terms)
        valid = usable & (result.fault == "")
        reported += int(np.sum(usable & (result.fault != "")))
        if np.any(valid):
            peak = np.maximum(peak, np.max(np.abs(result.signal[valid]), axis=0))
    return np.maximum((1.0 + CALIBRATION_MARGIN) * peak, CALIBRATION_FLOOR), reported


def calibrate_key(key: str, scenarios: tuple[Scenario, ...], detector_names: list[str]) -> dict:
    """Thresholds of every detector from the collision-free episodes of one calibration key."""
    robot, nominal = episodes.robot_and_nominal(scenarios[0])
    recorded = [episodes.run(s) for s in scenarios]
    batches = [(e.recording, nominal.terms_batch(e.recording.q, e.recording.dq)) for e in recorded]
    masks = [calibration_mask(e) for e in recorded]
    out: dict = {
        "key": key,
        "scenarios": [s.to_dict() for s in scenarios],
        "seconds": float(sum(e.recording.t[-1] - e.recording.t[0] for e in recorded)),
        "excluded_injected": int(sum((~m).sum() for m in masks)),
        "thresholds": {},
        "excluded_reported": {},
        "fixed": [],
        "errors": {},
    }
    for name in detector_names:
        try:
            det = detectors.make(name, robot, nominal=nominal)
            if not det.calibrated:
                if det.stop.thresholds is None:
                    raise ValueError(f"{name} is not calibrated by the benchmark but has no thresholds")
                out["thresholds"][name] = np.broadcast_to(det.stop.thresholds, det.channels).tolist()
                out["fixed"].append(name)
                continue
            th, reported = calibrated_thresholds(det, batches, masks)
            out["thresholds"][name] = th.tolist()
            out["excluded_reported"][name] = reported
        except Exception as exc:  # a broken detector is recorded, the run goes on
            out["errors"][name] = f"{type(exc).__name__}: {exc}"
    return out


def score_scenario(
    scenario: Scenario,
    detector_names: list[str],
    calibration: dict,
    closed_loop: str = "all",
    stored: dict[str, dict] | None = None,
    reactions: tuple[str, ...] = (),
) -> list[dict]:
    """Record ``scenario`` once, replay it through every detector at every threshold scale, then run it
    closed-loop from each detector's first alarm at the calibrated thresholds.

    ``calibration`` is the result of `calibrate_key` for the scenario's calibration key; ``closed_loop``
    is the suite's `Suite.closed_loop` rule. With ``stored`` (detector -> its stored row), the closed
    loop is not rerun: its stored fields are kept where the first alarm is unchanged (`rematch`).

    ``reactions``: further stop reactions (`bdob_gym.reactions` names) whose closed loops go under
    ``row["reactions"][name]`` in the fields of ``row["closed"]`` (the default reaction, ``brake_hold``);
    the benchmark scores detector x reaction on them (`scoring.reaction_harm`)."""
    thresholds, errors = calibration["thresholds"], calibration["errors"]
    started = time.perf_counter()
    branching = None
    if _may_need_closed_loop(scenario, closed_loop):
        branching = episodes.Branching(scenario)
        recorded = branching.episode
    else:
        recorded = episodes.run(scenario)
    try:
        t_record = time.perf_counter() - started
        robot, nominal = episodes.robot_and_nominal(scenario)
        rec = recorded.recording
        terms = nominal.terms_batch(rec.q, rec.dq)
        rows: dict[str, dict] = {}
        first_alarm: dict[str, int | None] = {}
        for name in detector_names:
            row = {
                "scenario": scenario.to_dict(),
                "key": scenario.key,
                "split": scenario.split,
                "detector": name,
                "status": "ok",
                "calibrated": name not in calibration.get("fixed", []),
            }
            try:
                if name not in thresholds:
                    raise RuntimeError(f"calibration failed: {errors.get(name, 'no thresholds')}")
                th = np.array(thresholds[name])
                det = detectors.make(name, robot, nominal=nominal, stop=StopRule(thresholds=th))
                replay = _replay(det, recorded, terms, th, robot)
                first_alarm[name] = replay.pop("first_alarm")
                row.update(replay)
            except Exception as exc:  # recorded as failed on this episode, with its error
                row.update(
                    status="failed",
                    error=f"{type(exc).__name__}: {exc}",
                    traceback=traceback.format_exc(limit=3),
                )
            row["record_s"] = t_record
            rows[name] = row
        collisions = [c for c in recorded.contacts if c.collision]
        if stored is not None:
            first_alarm = {
                name: k
                for name, k in first_alarm.items()
                if not _keep_closed(stored.get(name), rows[name], rec.t, k)
            }
        if collisions and first_alarm:

            def make(name: str):
                th = np.array(thresholds[name])
                return detectors.make(name, robot, nominal=nominal, stop=StopRule(thresholds=th))

            started = time.perf_counter()
            needed = _needs_closed_loop(scenario, collisions, closed_loop)
            if not needed:
                closed = dict.fromkeys(first_alarm, recorded)
            elif branching is not None:
                closed = branching.closed_loops(first_alarm)
            else:  # another backend's tasks (robosuite), which cannot branch: rerun with the detector
                closed = {name: episodes.closed_loop(scenario, make(name)) for name in first_alarm}
            elapsed = time.perf_counter() - started
            by_reaction = {DEFAULT_REACTION: closed}
            for reaction in reactions:
                if reaction not in by_reaction:  # (other backends take no reactions: `run`)
                    by_reaction[reaction] = (
                        branching.closed_loops(first_alarm, reaction, make) if needed else closed
                    )
            alarmed = {name: rows[name] for name in first_alarm}
            opened = {name: rows[name]["collisions"] for name in first_alarm}
            _store_closed(alarmed, by_reaction, recorded, collisions, opened, rec.t, first_alarm, reactions)
            for name in closed:
                rows[name]["closed_loop_s"] = elapsed / len(closed)
    finally:  # the branch's worker state goes, whatever happened above
        if branching is not None:
            branching.close()
    for row in rows.values():
        if row["status"] == "ok" and "closed" not in row:
            row["closed"] = {"stop_time": None, "collisions": []}
    return list(rows.values())


def _keep_closed(old: dict | None, row: dict, t: np.ndarray, first_alarm: int | None) -> bool:
    """Whether a stored row's closed loop still holds for the new replay ``row``: same first alarm, same
    collisions and delays (what the closed-loop fields are built from); then they are copied over."""
    if old is None or old.get("status") != "ok" or "closed" not in old or row.get("status") != "ok":
        return False
    stop = None if first_alarm is None else float(t[first_alarm])
    same = old["closed"].get("stop_time") == stop or old["closed"].get("source") == "open loop"
    same = same and [(c["onset"], c["delay_ms"]) for c in old["collisions"]] == [
        (c["onset"], c["delay_ms"]) for c in row["collisions"]
    ]
    if same:
        row["closed"] = old["closed"]
        if "reactions" in old:
            row["reactions"] = old["reactions"]
        for key in ("closed_loop_s",):
            if key in old:
                row[key] = old[key]
    return same


def rematch(
    out: Path | str, executor: LocalExecutor | RayExecutor | None = None, progress: bool = True
) -> int:
    """Score a finished run's stored scenarios again with today's matching and replay (after a change of
    the matching rules), keeping each closed loop whose first alarm and collisions are unchanged; the
    episodes file is replaced atomically. Returns how many rows changed."""
    out = Path(out)
    with _locked(out):
        rows = read_lines(out / EPISODES_FILE)
        calibrations = {}
        for path in (out / "calibration").glob("*.json"):
            calibration = json.loads(path.read_text())
            calibrations[calibration["key"]] = calibration
        by_key: dict[str, dict[str, dict]] = {}
        for row in rows:
            by_key.setdefault(row["key"], {})[row["detector"]] = row
        suite_file = json.loads((out / "suite.json").read_text())
        suite_rule, stored_reactions = _closed_loop_rule(suite_file), tuple(suite_file.get("reactions", ()))
        jobs = []
        for stored in by_key.values():
            scenario = Scenario(**next(iter(stored.values()))["scenario"])
            if scenario.contacts == "off":
                continue  # no contact: nothing that matching could classify differently
            jobs.append(
                (
                    scenario,
                    sorted(stored),
                    calibrations[scenario.calibration_key],
                    suite_rule,
                    stored,
                    stored_reactions,
                )
            )
        new: dict[tuple[str, str], dict] = {}
        with _progress(progress)(total=len(jobs), desc="rematch", unit="episode") as pbar:

            def keep(result: list[dict]) -> None:
                for row in result:
                    old = by_key[row["key"]][row["detector"]]
                    row["suite"], row["suite_version"] = old.get("suite"), old.get("suite_version")
                    new[(row["key"], row["detector"])] = row
                pbar.update(1)

            (executor or LocalExecutor()).map(score_scenario, jobs, keep)
        changed = 0
        merged = []
        for row in rows:
            replacement = new.get((row["key"], row["detector"]), row)
            changed += json.dumps(_scores(replacement), sort_keys=True) != json.dumps(
                _scores(row), sort_keys=True
            )
            merged.append(replacement)
        write_atomic(out / EPISODES_FILE, "".join(json.dumps(r, sort_keys=True) + "\n" for r in merged))
        return changed


def _closed_loop_rule(suite_file: dict) -> str:
    """The closed-loop rule of a stored run: as written, else the named suite's, else ``all``."""
    if "closed_loop" in suite_file:
        return suite_file["closed_loop"]
    from bdob_gym.benchmark import suites

    try:
        return suites.make(suite_file.get("suite", "")).closed_loop
    except ValueError:
        return "all"


def _scores(row: dict) -> dict:
    return {k: v for k, v in row.items() if not k.endswith("_s") and k != "us_per_step"}


def _may_need_closed_loop(scenario: Scenario, rule: str) -> bool:
    """Whether `_needs_closed_loop` can hold for ``scenario`` whatever its collisions: then its open loop
    is recorded with snapshots to branch from (`episodes.Branching`)."""
    if backends.name_of(scenario.task) is not None or scenario.contacts == "off" or rule == "none":
        return False
    return rule == "all" or scenario.split == "test"


def _needs_closed_loop(scenario: Scenario, collisions: list, rule: str) -> bool:
    """``rule="all"``: every episode with a collision. ``rule="quasi_static"`` (standard-v1): where it can
    change a version-1 score, test episodes with a push or a clamp (the harm metrics); elsewhere
    (validation episodes, transient impacts only, whose peak comes before any stop can act) the
    closed-loop fields of version 0 are taken from the open-loop recording and marked
    ``"source": "open loop"``."""
    if rule == "all":
        return True
    if rule == "none":  # a suite with a stop budget: its closed loops come after validation (`closed_at`)
        return False
    return scenario.split == "test" and any(_kind(c) in QUASI_STATIC for c in collisions)


def _kind(collision) -> str:
    """A collision's kind, from an `episodes.Contact` or from a stored row's collision dict."""
    return collision["kind"] if isinstance(collision, dict) else collision.kind


def _contact_row(c: episodes.Contact, thresholds: np.ndarray) -> dict:
    tau_peak = np.abs(np.asarray(getattr(c, "tau_ext_peak", ()), dtype=float))
    ratio = float(np.max(tau_peak / np.broadcast_to(thresholds, tau_peak.shape))) if tau_peak.size else None
    if tau_peak.size and len(thresholds) != len(tau_peak):  # a scalar detector (energy): no per-joint ratio
        ratio = None
    return {
        "kind": c.kind,
        "region": c.region,
        "link": c.link,
        "intended_link": getattr(c, "intended_link", c.link),
        "base": matching.is_base(c),
        "observable": matching.is_observable(c),
        "tau_ext_peak_nm": float(tau_peak.max()) if tau_peak.size else None,
        "tau_ratio": ratio,
        "speed": getattr(c, "speed", None),
        "onset": c.onset,
        "end": c.end,
        "limit": c.limit,
        "open_peak_force": c.peak_force,
        "open_impulse_above_limit_ns": _above(c, c.limit)[1] if c.kind in QUASI_STATIC else None,
    }


def _replay(det, recorded: episodes.Episode, terms, thresholds: np.ndarray, robot=None) -> dict:
    """One detector's open-loop scores on one recorded episode; with ``robot``, a joint limit that a
    contact pushed the arm into is that contact's consequence (`matching.limit_consequences`)."""
    rec = recorded.recording
    consequences = (
        []
        if robot is None
        else matching.limit_consequences(rec.t, rec.q, robot.q_min, robot.q_max, recorded.contacts)
    )
    started = time.perf_counter()
    result = det.evaluate(rec, terms)
    elapsed = time.perf_counter() - started
    fault = result.fault != ""
    ratio = _ratio(result.signal, thresholds)
    sweep = matching.sweep(rec.t, ratio, fault, recorded.contacts, SCALES, consequences)
    scored = sweep[SCALES.index(1.0)]
    collisions = [c for c in recorded.contacts if c.collision]
    injected = getattr(recorded, "faults", ())
    free = matching.free_samples(rec.t, recorded.contacts, consequences) & ~fault
    roc = {
        str(r): {
            "detected": int(sum(m.detected)),
            "false_alarms": m.false_alarms,
            "false_windows": m.false_windows,
            "free_windows": m.free_windows,
        }
        for r, m in zip(ROC_SCALES, (sweep[SCALES.index(_nearest(r))] for r in ROC_SCALES), strict=True)
    }
    out = {
        "thresholds": np.asarray(thresholds).tolist(),
        "collisions": [
            {
                **_contact_row(c, np.asarray(thresholds)),
                "detected": d,
                "masked": m,
                "delay_ms": delay,
                "fault_stopped": fs,
                "during_fault": _in_fault(c.onset, injected) is not None,
            }
            for c, d, m, delay, fs in zip(
                collisions, scored.detected, scored.masked, scored.delay_ms, scored.fault_stopped, strict=True
            )
        ],
        "free_ratio_max": float(ratio[free].max()) if free.any() else 0.0,
        "false_alarms": scored.false_alarms,
        "consequence_stops": scored.consequence_stops,
        "limit_consequence_s": float(sum(hi - lo for lo, hi in consequences)),
        "fault_stops": scored.fault_stops,
        "interaction_stops": scored.interaction_stops,
        "interactions": scored.interactions,
        "free_time_s": scored.free_time_s,
        "free_windows": scored.free_windows,
        "false_windows": scored.false_windows,
        "samples": len(rec),
        "us_per_step": elapsed / len(rec) * 1e6,
        "roc": roc,
        "sweep": {
            "scales": list(SCALES),
            "detected": [list(m.detected) for m in sweep],
            "delay_ms": [list(m.delay_ms) for m in sweep],
            "masked": [list(m.masked) for m in sweep],
            "false_alarms": [m.false_alarms for m in sweep],
        },
        "first_alarm": scored.first_alarm,
    }
    if injected:
        out["faults"] = _fault_flags(injected, rec.t, fault)
        out["sweep"]["false_alarms_in_fault"] = [_by_fault_kind(m.false_alarm_times, injected) for m in sweep]
    return out


FAULT_FLAG_S = 0.1
"""A fault report up to this long after an injected fault's last sample still flags that fault, s."""


def _in_fault(time_s: float, injected) -> str | None:
    """The kind of the first injected fault whose window (its samples and ``FAULT_TAIL_S`` after, while
    the filters settle) holds ``time_s``; None outside every one."""
    for kind, _, first, end in injected:
        if first - 1e-9 <= time_s <= end + FAULT_TAIL_S:
            return kind
    return None


def _by_fault_kind(times, injected) -> dict[str, int]:
    """False alarms that began in an injected fault's window, counted by its kind (`_in_fault`)."""
    out: dict[str, int] = {}
    for time_s in times:
        kind = _in_fault(time_s, injected)
        if kind is not None:
            out[kind] = out.get(kind, 0) + 1
    return out


def _fault_flags(injected, t: np.ndarray, fault: np.ndarray) -> list[dict]:
    """Per injected fault: whether the detector reported a sensor fault from its first sample to
    ``FAULT_FLAG_S`` after its end, and the delay from its first sample to that report (ms)."""
    out = []
    for kind, channel, first, end in injected:
        lo, hi = np.searchsorted(t, [first - 1e-9, end + FAULT_FLAG_S + 1e-9])
        hits = np.flatnonzero(fault[lo:hi])
        out.append(
            {
                "kind": kind,
                "channel": channel,
                "start": first,
                "end": end,
                "flagged": bool(len(hits)),
                "flag_delay_ms": float((t[lo + hits[0]] - first) * 1e3) if len(hits) else None,
            }
        )
    return out


def _ratio(signal: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """(T,) max_i |y_i| / threshold_i, the stop rule's test without debounce (non-finite samples count 0:
    the detector reports them as faults)."""
    with np.errstate(invalid="ignore"):
        return np.max(np.abs(np.where(np.isfinite(signal), signal, 0.0)) / thresholds, axis=1)


def _store_closed(
    rows: dict[str, dict],
    by_reaction: dict[str, dict],
    recorded: episodes.Episode,
    collisions: list,
    open_rows: dict[str, list[dict]],
    t: np.ndarray,
    first_alarm: dict[str, int | None],
    reactions: tuple[str, ...],
    extra: dict[str, dict] | None = None,
) -> None:
    """The closed-loop entries (`_closed`) of each detector of ``rows`` under each reaction: ``closed``
    for the default reaction, ``reactions[r]`` for each of ``reactions``. A detector missing from a
    reaction's episodes (it never alarmed) keeps the open loop, marked so. ``open_rows[name]``: the
    detector's per-collision delays; ``extra[name]``: fields added to each of its entries."""
    for reaction, episodes_of in by_reaction.items():
        for name, row in rows.items():
            episode = episodes_of.get(name, recorded)
            entry = _closed(episode, collisions, open_rows[name], t, first_alarm[name])
            entry.update((extra or {}).get(name, {}))
            if episode is recorded:
                entry["source"] = "open loop"
            if reaction == DEFAULT_REACTION:
                row["closed"] = entry
            if reaction in reactions:
                row.setdefault("reactions", {})[reaction] = entry


def _nearest(scale: float) -> float:
    return min(SCALES, key=lambda s: abs(s - scale))


def _above(contact, limit: float, after: float = -np.inf) -> tuple[float, float]:
    """Time (s) and impulse (N s) of ``contact``'s force above ``limit`` at control steps after ``after``."""
    t = np.asarray(getattr(contact, "force_t", ()), dtype=float)
    force = np.asarray(getattr(contact, "force_n", ()), dtype=float)
    if len(t) < 1:
        return 0.0, 0.0
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1e-3
    keep = t >= after - 1e-9
    excess = np.maximum(force[keep] - limit, 0.0)
    return float(np.count_nonzero(excess) * dt), float(excess.sum() * dt)


def _closed(
    episode: episodes.Episode,
    open_collisions: list,
    open_rows: list[dict],
    t: np.ndarray,
    first_alarm: int | None,
) -> dict:
    """Harm in the closed loop, per open-loop collision (matched to the closed-loop contact of the same
    kind, region and intended link that began within 1 s of it; a contact that the stop avoided has no
    force)."""
    stop_t = None if first_alarm is None else float(t[first_alarm])
    closed = [c for c in episode.contacts if c.collision]
    out = []
    for c, row in zip(open_collisions, open_rows, strict=True):
        twin = min(
            (
                k
                for k in closed
                if (k.kind, k.region, getattr(k, "intended_link", k.link))
                == (c.kind, c.region, getattr(c, "intended_link", c.link))
                and abs(k.onset - c.onset) < 1.0
            ),
            key=lambda k: abs(k.onset - c.onset),
            default=None,
        )
        entry = {
            "kind": c.kind,
            "region": c.region,
            "onset": c.onset,
            "limit": c.limit,
            "touched": twin is not None,
        }
        peak = twin.peak_force if twin is not None else 0.0
        entry.update(peak_force=peak, violation=peak > c.limit)
        if c.kind in QUASI_STATIC:
            detection = None if row["delay_ms"] is None else c.onset + row["delay_ms"] / 1e3
            entry["force_at_detection_n"] = None if detection is None else _force_at(c, detection)
            after = _series_after(twin, detection) if twin is not None and detection is not None else None
            entry["peak_after_detection_n"] = None if after is None else after
            later = None if detection is None else detection + FORCE_AFTER_S
            entry["force_0p5s_after_detection_n"] = (
                None if later is None else (_force_at(twin, later) if twin is not None else 0.0)
            )
            time_above, impulse = _above(twin, c.limit) if twin is not None else (0.0, 0.0)
            entry.update(time_above_limit_s=time_above, impulse_above_limit_ns=impulse)
        out.append(entry)
    return {"stop_time": stop_t if stop_t is not None else episode.stop_time, "collisions": out}


def _force_at(contact, t_query: float) -> float | None:
    """The contact's force (N) at the control step of ``t_query`` (s): 0 before its first and after its
    last step with force; None without a force series."""
    t = np.asarray(getattr(contact, "force_t", ()), dtype=float)
    if not len(t):
        return None
    if t_query < t[0] - 1e-9 or t_query > t[-1] + 1e-9:
        return 0.0
    k = int(np.searchsorted(t, t_query - 1e-9))
    return float(np.asarray(contact.force_n)[min(k, len(t) - 1)])


def _series_after(contact, t_query: float) -> float | None:
    t = np.asarray(getattr(contact, "force_t", ()), dtype=float)
    if not len(t):
        return None
    force = np.asarray(contact.force_n, dtype=float)[t >= t_query - 1e-9]
    return float(force.max()) if len(force) else 0.0


def closed_at(
    scenario: Scenario,
    detector_names: list[str],
    calibration: dict,
    scales: dict[str, float],
    reactions: tuple[str, ...] = (),
) -> list[dict]:
    """The closed loops of ``scenario`` at the operating points ``scales`` (detector -> threshold scale,
    chosen on validation: `scoring.stop_scales`): each detector stops the arm at its first alarm with its
    calibrated thresholds times its scale, under the default reaction and each of ``reactions``. One row
    per detector: ``{"key", "detector", "scale", "closed", "reactions"}``, the fields of `score_scenario`'s
    ``closed`` and ``reactions``, plus the stop's kind (`matching.event_kind`): a stop that is not a
    collision's alarm earns no credit for the harm after it (`scoring.harm`)."""
    branching = episodes.Branching(scenario)
    try:
        recorded = branching.episode
        robot, nominal = episodes.robot_and_nominal(scenario)
        rec = recorded.recording
        terms = nominal.terms_batch(rec.q, rec.dq)
        consequences = matching.limit_consequences(rec.t, rec.q, robot.q_min, robot.q_max, recorded.contacts)
        collisions = [c for c in recorded.contacts if c.collision]

        def make(name: str):
            th = np.array(calibration["thresholds"][name]) * scales[name]
            return detectors.make(name, robot, nominal=nominal, stop=StopRule(thresholds=th))

        first_alarm, delays, kinds = {}, {}, {}
        for name in detector_names:
            det = make(name)
            result = det.evaluate(rec, terms)
            fault = result.fault != ""
            ratio = _ratio(result.signal, np.asarray(det.stop.thresholds, dtype=float))
            m = matching.match(
                rec.t, (ratio > 1.0) | fault, fault, recorded.contacts, consequences=consequences
            )
            first_alarm[name] = m.first_alarm
            delays[name] = [{"delay_ms": d} for d in m.delay_ms]
            kinds[name] = (
                None
                if m.first_alarm is None
                else matching.event_kind(
                    float(rec.t[m.first_alarm]), bool(fault[m.first_alarm]), recorded.contacts, consequences
                )
            )
        stopped = {n: k for n, k in first_alarm.items() if k is not None}
        by_reaction = {DEFAULT_REACTION: branching.closed_loops(stopped) if stopped else {}}
        for reaction in reactions:
            if reaction not in by_reaction:
                by_reaction[reaction] = branching.closed_loops(stopped, reaction, make) if stopped else {}
        rows = {
            name: {"key": scenario.key, "detector": name, "scale": scales[name], "stop_kind": kinds[name]}
            for name in detector_names
        }
        extra = {name: {"stop_kind": kinds[name]} for name in detector_names}
        _store_closed(rows, by_reaction, recorded, collisions, delays, rec.t, first_alarm, reactions, extra)
        return list(rows.values())
    finally:
        branching.close()


# -- executors --
class LocalExecutor:
    """Run units in ``workers`` processes (1: in this process)."""

    def __init__(self, workers: int = 1) -> None:
        if not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be a positive integer, got {workers!r}")
        self.workers = workers

    def map(self, fn: Callable, jobs: list[tuple], on_result: Callable[[object], None]) -> None:
        if self.workers == 1:
            for job in jobs:
                on_result(fn(*job))
            return
        with ProcessPoolExecutor(self.workers, initializer=exit_with_parent, initargs=(os.getpid(),)) as pool:
            futures = [pool.submit(fn, *job) for job in jobs]
            for future in as_completed(futures):
                on_result(future.result())


class RayExecutor:
    """Run units as Ray tasks, locally or on the cluster at ``address`` (``ray`` extra)."""

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        try:
            import ray
        except ImportError as exc:
            raise ValueError("--executor ray needs the 'ray' extra: pip install 'bdob-gym[ray]'") from exc
        self.ray = ray
        if not ray.is_initialized():
            ray.init(
                address=address or "local",  # never join a cluster that merely happens to run here
                num_cpus=workers if address is None else None,
                ignore_reinit_error=True,
                log_to_driver=False,
            )

    def map(self, fn: Callable, jobs: list[tuple], on_result: Callable[[object], None]) -> None:
        remote = self.ray.remote(fn)
        pending = [remote.remote(*job) for job in jobs]
        while pending:
            done, pending = self.ray.wait(pending, num_returns=1)
            on_result(self.ray.get(done[0]))


# -- the run --
def run(
    suite: Suite,
    detector_names: list[str],
    out: Path | str,
    *,
    executor: LocalExecutor | RayExecutor | None = None,
    resume: bool = False,
    progress: bool = True,
    reactions: tuple[str, ...] = (),
) -> list[dict]:
    """Score ``detector_names`` on ``suite`` into ``out``; return all result rows (existing and new).
    ``reactions``: also score each detector with these stop reactions in the closed loop
    (`score_scenario`)."""
    out = Path(out)
    if not detector_names:
        raise ValueError("detectors is empty")
    for name in detector_names:
        detectors.detector_class(name)  # unknown names fail now, with the list of known ones
    reactions = tuple(dict.fromkeys((*suite.reactions, *reactions)))
    for name in reactions:
        reactions_mod.reaction_class(name)  # likewise
    if reactions and any(backends.name_of(s.task) is not None for s in suite.tests):
        raise ValueError(
            f"reactions: suite {suite.name!r} runs tasks of another backend, which keep their stop"
        )
    out.mkdir(parents=True, exist_ok=True)
    with _locked(out):
        return _run_locked(
            suite, detector_names, out, executor or LocalExecutor(), resume, progress, reactions
        )


@contextmanager
def _locked(out: Path):
    """Hold an exclusive lock on ``out`` for the whole run: a second run into the same folder is refused
    at once instead of writing every row twice."""
    import fcntl

    with open(out / ".lock", "w") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ValueError(f"{out} is in use by another bdob-gym bench run") from None
        yield


def _run_locked(
    suite: Suite,
    detector_names: list[str],
    out: Path,
    executor: LocalExecutor | RayExecutor,
    resume: bool,
    progress: bool,
    reactions: tuple[str, ...] = (),
) -> list[dict]:
    if not any(s.split == "test" for s in suite.tests):
        raise ValueError(
            f"suite {suite.name!r} holds validation scenarios only: nothing would be scored (give some "
            'scenarios split = "test")'
        )
    episodes_path = out / EPISODES_FILE
    if episodes_path.exists() and not resume:
        raise ValueError(f"{episodes_path} exists: pass --resume to continue it, or choose another --out")
    suite_path = out / "suite.json"
    fingerprint = suite_fingerprint(suite)
    if suite_path.exists() and episodes_path.exists():
        try:
            previous = json.loads(suite_path.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{suite_path}: not a suite file ({exc})") from None
        if (previous.get("suite"), previous.get("version")) != (suite.name, suite.version):
            raise ValueError(
                f"{out} holds suite {previous.get('suite')!r} version {previous.get('version')!r}, not "
                f"{suite.name!r} version {suite.version!r}: choose another --out"
            )
        if tuple(previous.get("reactions", ())) != reactions:
            raise ValueError(
                f"{out} was run with reactions {previous.get('reactions', [])}, not {list(reactions)}: "
                "resume with the same --reactions, or choose another --out"
            )
        if previous.get("detectors") != detector_names:
            raise ValueError(
                f"{out} was run with detectors {previous.get('detectors')}, not {detector_names}: resume "
                "with the same --detectors, or choose another --out"
            )
        _check_fingerprint(out, previous.get("fingerprint"), fingerprint)
    write_atomic(
        suite_path,
        json.dumps(
            {
                "suite": suite.name,
                "version": suite.version,
                "description": suite.description,
                "detectors": detector_names,
                "closed_loop": "none" if suite.stop_budget is not None else suite.closed_loop,
                "stop_budget": suite.stop_budget,
                "reactions": list(reactions),
                "fingerprint": fingerprint,
            },
            indent=2,
        ),
    )
    bar = _progress(progress)
    # 1. calibration
    calibration = suite.calibration()
    thresholds: dict[str, dict] = {}
    todo = []
    names_of = {
        key: suite.detectors_for(scenarios[0], detector_names) for key, scenarios in calibration.items()
    }
    for key, scenarios in calibration.items():
        path = calibration_path(out, key, names_of[key])
        if path.exists():
            try:
                thresholds[key] = json.loads(path.read_text())
            except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                raise ValueError(
                    f"{path}: a damaged calibration file ({exc}); delete it and rerun with --resume to "
                    "calibrate that robot again"
                ) from None
        else:
            todo.append((key, scenarios, names_of[key]))
    with bar(total=len(todo), desc="calibrate", unit="key") as pbar:

        def keep(result: dict) -> None:
            write_atomic(
                calibration_path(out, result["key"], names_of[result["key"]]), json.dumps(result, indent=1)
            )
            thresholds[result["key"]] = result
            pbar.update(1)

        executor.map(calibrate_key, todo, keep)
    # 2-4. test episodes
    done = {(row["key"], row["detector"]) for row in read_lines(episodes_path, repair=True)}
    rule = "none" if suite.stop_budget is not None else suite.closed_loop
    jobs = []
    for scenario in suite.tests:
        missing = [d for d in suite.detectors_for(scenario, detector_names) if (scenario.key, d) not in done]
        if missing:
            jobs.append((scenario, missing, thresholds[scenario.calibration_key], rule, None, reactions))
    with bar(total=len(jobs), desc="score", unit="episode") as pbar:

        def store(rows: list[dict]) -> None:
            for row in rows:
                row["suite"], row["suite_version"] = suite.name, suite.version
            append_lines(episodes_path, rows)
            pbar.update(1)

        executor.map(score_scenario, jobs, store)
    if suite.stop_budget is not None:
        _close_at_operating_points(suite, out, thresholds, executor, bar, reactions)
    return load_rows(out)


def _close_at_operating_points(
    suite: Suite, out: Path, thresholds: dict[str, dict], executor, bar, reactions: tuple[str, ...]
) -> None:
    """Step 4 of a suite with a stop budget: choose each detector's scale on the validation episodes of
    each sensor preset (`scoring.stop_scales`), then run the test episodes that need a closed loop
    (`_needs_closed_loop` under the suite's rule) at it (`closed_at`), into ``CLOSED_FILE``."""
    from bdob_gym.benchmark import scoring

    rows = read_lines(out / EPISODES_FILE)
    scales = scoring.stop_scales(rows, suite.stop_budget)
    closed_path = out / CLOSED_FILE
    done = {(r["key"], r["detector"], r["scale"]) for r in read_lines(closed_path, repair=True)}
    by_key: dict[str, list[dict]] = {}
    for row in rows:
        if row["status"] == "ok":
            by_key.setdefault(row["key"], []).append(row)
    jobs = []
    for scenario in suite.tests:
        stored = by_key.get(scenario.key, [])
        if scenario.split != "test" or not stored:
            continue
        collisions = stored[0]["collisions"]
        if not collisions or not _needs_closed_loop(scenario, collisions, suite.closed_loop):
            continue
        names = [r["detector"] for r in stored if (scenario.sensors, r["detector"]) in scales]
        at = {n: scales[(scenario.sensors, n)] for n in names}
        missing = [n for n in names if (scenario.key, n, at[n]) not in done]
        if missing:
            jobs.append((scenario, missing, thresholds[scenario.calibration_key], at, reactions))
    with bar(total=len(jobs), desc="closed loop", unit="episode") as pbar:

        def store(result: list[dict]) -> None:
            append_lines(closed_path, result)
            pbar.update(1)

        executor.map(closed_at, jobs, store)


def load_rows(out: Path | str) -> list[dict]:
    """A run's result rows, with the closed loops at the operating point (``CLOSED_FILE``) in place of
    the open-loop placeholders of a suite with a stop budget (the last line per episode and detector
    wins: a resumed run whose chosen scale changed appends new ones)."""
    out = Path(out)
    rows = read_lines(out / EPISODES_FILE)
    closed_path = out / CLOSED_FILE
    closed = {(c["key"], c["detector"]): c for c in read_lines(closed_path)} if closed_path.exists() else {}
    suite_path = out / "suite.json"
    deferred = suite_path.exists() and json.loads(suite_path.read_text()).get("stop_budget") is not None
    for row in rows:
        if row["status"] != "ok":
            continue
        c = closed.get((row["key"], row["detector"]))
        if c is None:
            # a test episode with a push or a clamp whose closed loop at the operating point has not run
            # (the run was stopped before its last step): its harm is pending, not the open loop's
            row["closed_pending"] = bool(
                deferred
                and row.get("split") == "test"
                and any(_kind(c) in QUASI_STATIC for c in row.get("collisions", []))
            )
            continue
        row["closed"], row["closed_scale"] = c["closed"], c["scale"]
        if "reactions" in c:
            row["reactions"] = c["reactions"]
    return rows


def _file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _mjcf_files(path: Path) -> list[Path]:
    """An MJCF file and the files its ``<include>`` elements name (recursively, relative to it)."""
    import re

    seen: list[Path] = []
    todo = [path.resolve()]
    while todo:
        p = todo.pop()
        if p in seen or not p.is_file():
            continue
        seen.append(p)
        for name in re.findall(r"<include\s+file\s*=\s*[\"']([^\"']+)[\"']", p.read_text(errors="replace")):
            todo.append((p.parent / name).resolve())
    return seen


def suite_fingerprint(suite: Suite) -> dict:
    """What a run folder's results rest on, as content hashes: the scenario list (tests and calibration,
    with the suite's calibration settings) and every MJCF file of its arms (includes too). A ``--resume``
    refuses a folder whose fingerprint differs: an edited suite file or arm would mix two works."""
    from bdob_gym.robots.registry import resolve

    scenarios = {
        "tests": [s.to_dict() for s in suite.tests],
        "calibration_episodes": suite.calibration_episodes,
        "calibration_s": suite.calibration_s,
        "closed_loop": suite.closed_loop,
    }
    if suite.stop_budget is not None or suite.monitored_sensors:  # (older suites keep their fingerprint)
        scenarios["stop_budget"] = suite.stop_budget
        scenarios["monitored_sensors"] = list(suite.monitored_sensors)
    text = json.dumps(scenarios, sort_keys=True)
    arms = {}
    for name in sorted({s.robot for s in suite.tests}):
        try:
            path = resolve(name).mjcf_path
        except ValueError:  # a backend's robot (robosuite's), not a bdob-gym arm
            continue
        main = Path(path).resolve()
        # keyed relative to the arm's own file, so that a folder moved to another clone still resumes
        arms[name] = {
            (f.name if f == main else os.path.relpath(f, main.parent)): _file_sha256(f)
            for f in _mjcf_files(main)
        }
    return {"scenarios_sha256": hashlib.sha256(text.encode()).hexdigest(), "mjcf_sha256": arms}


def _check_fingerprint(out: Path, previous: dict | None, current: dict) -> None:
    if previous is None:  # a folder written before fingerprints: nothing to compare
        return
    if previous.get("scenarios_sha256") != current["scenarios_sha256"]:
        raise ValueError(
            f"{out} was run with another scenario list (its suite file or suite was edited since): "
            "resuming would mix two works; choose another --out"
        )
    for robot, files in current["mjcf_sha256"].items():
        before = previous.get("mjcf_sha256", {}).get(robot, {})
        for f, digest in files.items():
            if before.get(f) not in (None, digest) or (before and f not in before):
                raise ValueError(
                    f"{out} was run on another version of {f} (robot {robot}): its calibration and episodes "
                    "belong to that arm; choose another --out"
                )


def _progress(enabled: bool):
    from contextlib import contextmanager

    @contextmanager
    def bar(total: int, desc: str, unit: str):
        if not enabled:

            class Quiet:
                def update(self, n):
                    pass

            yield Quiet()
            return
        from tqdm import tqdm

        with tqdm(total=total, desc=desc, unit=unit, dynamic_ncols=True) as pbar:
            yield pbar

    return bar
