"""Event matching: which alarms detect which collisions, and which are false. Stated once, here.

Ground truth comes from the physics (`bdob_gym.benchmark.episodes`): a contact's onset is its first touch,
its end its last touch, its link the body that carried the force, and its true external joint torque is
recorded. The rules (benchmark version 1):

- A **collision** is a contact of a collision type (transient, push, clamp). Its **detection window** runs
  from the onset to ``end + AFTER_S``, at most ``MAX_WINDOW_S`` after the onset.
- A collision is **base** when all of its force went into bodies that no joint moves (the fixed base):
  no joint-torque signal can see it. Base collisions are left out of the detection metrics; their count
  is reported.
- A collision is **observable** when its true external torque rises above ``OBSERVABLE_FLOOR_NM`` on some
  joint during the contact (max_i max_t |tau_ext,i| >= floor). Detection rates are reported on
  observable collisions, and stratified by the true peak torque relative to the detector's threshold.
- A collision is **detected** when an alarm *event* (next rule) starts inside its window, at a sample
  the detector did not report as a sensor fault; the **delay** is from the onset to the first such start
  (ms). A fault alarm is never a detection: a collision whose window holds only fault-alarm rises is
  **fault-stopped** (and not detected). The rises of a chattering alarm that merge into an earlier event
  detect nothing, with one exception: a rise that follows a run which ended after an earlier
  collision's onset, inside that collision's span, and before this collision's onset, starts this
  collision's detection (the alarm fell after the earlier touch, then a new touch began: successive
  touches of a log, which an open-loop replay does not stop at). An alarm that is already on at the
  onset (it rose before the first touch) is not a detection: the collision is counted as **masked**
  (and not detected) unless the alarm falls and rises again inside the window, and the alarm's own
  event, which began before the onset, is a false alarm (next rule). A rise that merges only into a
  fault alarm's event is not a chattering rise: it detects.
- ``tolerance_s`` (0 in the simulation, whose labels come from the physics) moves every window's and
  span's start that long before the labelled onset: a hand-made label (a button, a glove) lags the touch,
  and an alarm that beats a late label detects it (with a negative delay).
- **Alarm events** are the rising edges of the alarm; edges within ``REFRACTORY_S`` of the end of the
  previous alarm run merge into its event (a stopped arm, or a chattering alarm, is one event). An event
  is classified by the sample at which it began: a **fault stop** when the detector reported a sensor
  fault there (the correct fail-safe reaction, not counted as false), **true** inside a collision's
  span (its whole contact, which for a long push outlasts its detection window, plus ``AFTER_S`` and
  ``SETTLE_S``, the recovery of the arm and the filters; base collisions included: a contact did
  happen), an **interaction stop** inside the span of an intended (guiding) contact, and otherwise a
  **false alarm**.
- **A joint limit reached because of a contact** is that contact's consequence: in the open-loop replay
  the unstopped arm, pushed by a contact, can run into a joint limit and stay there, and the limit's
  constraint torque (which is not in tau_ext) lies outside every contact span. `limit_consequences` labels
  it from the physics: MuJoCo's joint-limit constraint acts exactly while a joint sits at (or beyond) its
  range, so a run of samples with some joint within ``LIMIT_TOL_RAD`` of its range end that begins inside
  a collision's span is excluded, with ``SETTLE_S`` after it; an alarm event that starts there is a
  **consequence stop** (neither a detection nor a false alarm), and that time is not collision-free. A
  limit reached in collision-free motion stays collision-free time.
- **Collision-free time** is the episode minus the spans of all contacts and their consequences; false
  alarms per hour are counted on it. (Version 0 also cut it into ``ROC_WINDOW_S`` windows for a
  false-positive rate; the ``free_windows`` and ``false_windows`` counts are kept for that v0 field.)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

AFTER_S = 0.1
MAX_WINDOW_S = 1.0
REFRACTORY_S = 0.5
ROC_WINDOW_S = 1.0
SETTLE_S = 1.0
"""Time after a contact (beyond ``AFTER_S``) in which the arm and the filters recover from it: in the
open-loop replay the arm is not stopped, so an alarm raised by the recovery is a late reaction to the
contact, which a deployed arm, stopped at its first alarm, would never see. It is neither a detection nor
a false alarm, and not collision-free time."""
OBSERVABLE_FLOOR_NM = 0.05
"""Smallest true external joint torque (N m, on some joint, at some instant of the contact) for which a
collision counts as observable by a joint-torque method."""
_EPS = 1e-9


class ContactLabel(Protocol):
    """What matching needs of a contact (`bdob_gym.benchmark.episodes.Contact` has it)."""

    onset: float
    end: float
    collision: bool


@dataclass(frozen=True)
class Match:
    """Scored alarms of one detector on one episode (per collision in the order of ``contacts``)."""

    detected: tuple[bool, ...]
    masked: tuple[bool, ...]
    delay_ms: tuple[float | None, ...]
    false_alarms: int
    fault_stops: int
    interaction_stops: int
    interactions: int
    free_time_s: float
    free_windows: int
    false_windows: int
    first_alarm: int | None  # sample index of the first alarm (the closed loop's stop), None if none
    fault_stopped: tuple[bool, ...] = ()
    """Per collision: met only by fault alarms inside its window (not a detection)."""
    alarm_time_s: float = 0.0
    """Time with the alarm on (fault alarms included), s: a stuck alarm shows here, not as events."""
    fault_time_s: float = 0.0
    """Time with a reported sensor fault, s."""
    consequence_stops: int = 0
    """Alarm events inside a contact's consequence (a joint limit it pushed the arm into)."""
    false_alarm_times: tuple[float, ...] = ()
    """The time each false alarm began, s (to tell, for instance, those that began in a sensor fault)."""


def is_base(contact) -> bool:
    return bool(getattr(contact, "base_only", False))


def is_observable(contact) -> bool:
    """Base collisions are never observable; otherwise the true peak torque decides."""
    if is_base(contact):
        return False
    peak = getattr(contact, "tau_ext_peak", None)
    if peak is None or not len(peak):  # no true torque recorded: counted observable
        return True
    return float(np.max(np.abs(peak))) >= OBSERVABLE_FLOOR_NM


def alarm_runs(alarm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and last sample index of every run of consecutive alarm samples."""
    on = np.flatnonzero(alarm)
    if not len(on):
        return on, on
    gap = np.diff(on) != 1
    return on[np.concatenate([[True], gap])], on[np.concatenate([gap, [True]])]


def alarm_events(t: np.ndarray, alarm: np.ndarray) -> np.ndarray:
    """Indices of alarm events: rising edges; a run of alarm that starts less than REFRACTORY_S after the
    previous run ended merges into that event."""
    starts, ends = alarm_runs(alarm)
    events: list[int] = []
    last_end = -np.inf
    for start, end in zip(starts, ends, strict=True):
        if not events or t[start] - last_end >= REFRACTORY_S:
            events.append(int(start))
        last_end = t[end]
    return np.array(events, dtype=int)


def window(contact: ContactLabel, tolerance_s: float = 0.0) -> tuple[float, float]:
    """The detection window: ``onset - tolerance_s`` to ``end + AFTER_S``, at most ``MAX_WINDOW_S`` after
    the onset."""
    return contact.onset - tolerance_s, min(contact.end + AFTER_S, contact.onset + MAX_WINDOW_S)


def span(contact: ContactLabel, tolerance_s: float = 0.0) -> tuple[float, float]:
    """The whole contact, ``AFTER_S`` and ``SETTLE_S`` after it: an alarm raised in it is not false, and it
    is not collision-free time (a push may last longer than a detection window; see ``SETTLE_S``)."""
    return contact.onset - tolerance_s, contact.end + AFTER_S + SETTLE_S


LIMIT_TOL_RAD = 1e-3
"""A joint within this of its range end (rad) counts as at its limit: the constraint is active there, and
a 20-bit encoder's count (6e-6 rad) or a soft constraint's penetration stays well inside it."""


def limit_consequences(
    t: np.ndarray,
    q: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    contacts: Sequence[ContactLabel],
    tol: float = LIMIT_TOL_RAD,
) -> list[tuple[float, float]]:
    """Intervals (s) in which some joint sits at its limit after a collision pushed it there: runs of
    samples with a joint within ``tol`` of its range end that begin inside a collision's span, each with
    ``SETTLE_S`` after it (see the module docstring)."""
    q = np.asarray(q, dtype=float)
    at = np.any((q <= np.asarray(q_min) + tol) | (q >= np.asarray(q_max) - tol), axis=1)
    if not at.any():
        return []
    spans = [span(c) for c in contacts if c.collision]
    starts, ends = alarm_runs(at)
    out = []
    for a, b in zip(starts, ends, strict=True):
        if any(lo - _EPS <= t[a] <= hi + _EPS for lo, hi in spans):
            out.append((float(t[a]), float(t[b]) + SETTLE_S))
    return out


def _step_s(t: np.ndarray) -> np.ndarray:
    """The time each sample stands for (its step to the next; the last one the median)."""
    if len(t) < 2:
        return np.zeros(len(t))
    dt = np.diff(t)
    return np.append(dt, np.median(dt))


def match(
    t: np.ndarray,
    alarm: np.ndarray,
    fault: np.ndarray,
    contacts: Sequence[ContactLabel],
    *,
    tolerance_s: float = 0.0,
    consequences: Sequence[tuple[float, float]] = (),
    _free: tuple | None = None,
) -> Match:
    """Score ``alarm`` (T,) against ``contacts``; ``fault`` (T,) marks samples the detector reported as
    sensor faults. Per-collision results cover every collision (base ones too: the caller leaves those
    out of the rates). ``tolerance_s``: see the module docstring. (``_free``: `_free_time` of the same
    arguments, which `sweep` computes once for all its scales.)"""
    alarm = np.asarray(alarm, dtype=bool)
    fault = np.asarray(fault, dtype=bool)
    starts, ends = alarm_runs(alarm)
    events = set(alarm_events(t, alarm).tolist())
    collisions = [c for c in contacts if c.collision]
    onsets = [c.onset for c in collisions]
    spans = [span(c, tolerance_s) for c in collisions]
    detected, masked, delays, fault_stopped = [], [], [], []
    for i, c in enumerate(collisions):
        lo, hi = window(c, tolerance_s)
        inside = np.flatnonzero((t[starts] >= lo - _EPS) & (t[starts] <= hi + _EPS))
        found = None
        for r in inside:
            k = int(starts[r])
            if fault[k]:
                continue
            # a rise merged only into a fault alarm's event is the first collision alarm of its own
            after_fault = r > 0 and fault[ends[r - 1]]
            if k in events or after_fault or _after_other_touch(t, ends, r, i, onsets, spans, c.onset):
                found = k
                break
        fault_only = found is None and any(fault[starts[r]] for r in inside)
        detected.append(found is not None)
        fault_stopped.append(bool(fault_only))
        masked.append(bool(found is None and not fault_only and _alarm_on_at(t, alarm, lo)))
        delays.append(float((t[found] - c.onset) * 1e3) if found is not None else None)
    false_alarms = fault_stops = interaction_stops = consequence_stops = 0
    windows = [(*span(c, tolerance_s), c.collision) for c in contacts]
    false_times = []
    for k in sorted(events):
        kind = _event_kind(float(t[k]), bool(fault[k]), windows, consequences)
        if kind == "fault":
            fault_stops += 1
        elif kind == "interaction":
            interaction_stops += 1
        elif kind == "consequence":
            consequence_stops += 1
        elif kind == "false":
            false_alarms += 1
            false_times.append(float(t[k]))
    _, free_time_s, step, roc = (
        _free if _free is not None else _free_time(t, contacts, tolerance_s, consequences)
    )
    free_windows, false_windows = _roc_windows(roc, false_times)
    return Match(
        detected=tuple(detected),
        masked=tuple(masked),
        delay_ms=tuple(delays),
        false_alarms=false_alarms,
        fault_stops=fault_stops,
        interaction_stops=interaction_stops,
        interactions=sum(not c.collision for c in contacts),
        free_time_s=free_time_s,
        free_windows=free_windows,
        false_windows=false_windows,
        first_alarm=int(starts[0]) if len(starts) else None,
        fault_stopped=tuple(fault_stopped),
        alarm_time_s=float(step[alarm].sum()),
        fault_time_s=float(step[fault].sum()),
        consequence_stops=consequence_stops,
        false_alarm_times=tuple(float(x) for x in false_times),
    )


def free_samples(t: np.ndarray, contacts, consequences=(), tolerance_s: float = 0.0) -> np.ndarray:
    """(T,) bool: the collision-free samples (outside every contact's span and every consequence)."""
    return _free_time(t, contacts, tolerance_s, consequences)[0]


def _free_time(
    t: np.ndarray, contacts, tolerance_s: float, consequences
) -> tuple[np.ndarray, float, np.ndarray]:
    """Collision-free samples (outside every contact's span and every consequence), their time (s), and
    the time each sample stands for."""
    free = np.ones(len(t), dtype=bool)
    for lo, hi in [span(c, tolerance_s) for c in contacts] + list(consequences):
        free &= ~((t >= lo) & (t <= hi))
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return free, float(free.sum() * dt), _step_s(t), _roc_grid(t, free)


EVENT_KINDS = ("fault", "collision", "interaction", "consequence", "false")


def event_kind(
    time_s: float,
    fault: bool,
    contacts: Sequence[ContactLabel],
    consequences: Sequence[tuple[float, float]] = (),
    tolerance_s: float = 0.0,
) -> str:
    """How an alarm event that began at ``time_s`` is classified (the module docstring's rule), one of
    ``EVENT_KINDS``: a fault stop, inside a collision's span, inside an intended contact's span, inside a
    contact's consequence, or false. ``fault``: the detector reported a sensor fault at that sample."""
    windows = [(*span(c, tolerance_s), c.collision) for c in contacts]
    return _event_kind(time_s, fault, windows, consequences)


def _event_kind(time_s: float, fault: bool, windows, consequences) -> str:
    if fault:
        return "fault"
    hit = [collision for lo, hi, collision in windows if lo - _EPS <= time_s <= hi + _EPS]
    if any(hit):
        return "collision"
    if hit:
        return "interaction"
    if any(lo - _EPS <= time_s <= hi + _EPS for lo, hi in consequences):
        return "consequence"
    return "false"


def _after_other_touch(t, ends, r: int, i: int, onsets, spans, onset: float) -> bool:
    """Whether the alarm run before run ``r`` ended after another collision's onset, inside its span, and
    before ``onset`` (the alarm fell after an earlier touch; see the module docstring)."""
    if r == 0:
        return False
    e = t[ends[r - 1]]
    if e >= onset - _EPS:
        return False
    return any(
        j != i and onsets[j] < onset and onsets[j] - _EPS <= e and lo - _EPS <= e <= hi + _EPS
        for j, (lo, hi) in enumerate(spans)
    )


def _alarm_on_at(t: np.ndarray, alarm: np.ndarray, onset: float) -> bool:
    """Whether the alarm was already on at the last sample before ``onset`` (it rose before the touch)."""
    k = int(np.searchsorted(t, onset - _EPS)) - 1
    return bool(k >= 0 and alarm[k])


def _roc_grid(t: np.ndarray, free: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Version 0's ``ROC_WINDOW_S`` windows: their edges and which are mostly collision-free."""
    if len(t) < 2:
        return None
    edges = np.arange(t[0], t[-1] + ROC_WINDOW_S, ROC_WINDOW_S)
    index = np.searchsorted(edges, t, side="right") - 1
    counts = np.bincount(index, minlength=len(edges))
    free_counts = np.bincount(index, weights=free, minlength=len(edges))
    return edges, (counts > 0) & (free_counts > 0.5 * counts)


def _roc_windows(roc, false_times: list[float]) -> tuple[int, int]:
    """Version 0's false-positive windows: ``ROC_WINDOW_S`` windows mostly collision-free, and those
    holding a false alarm."""
    if roc is None:
        return 0, 0
    edges, free_window = roc
    false_index = set((np.searchsorted(edges, false_times, side="right") - 1).tolist())
    free_windows = int(free_window[:-1].sum())
    false_windows = sum(1 for i in false_index if 0 <= i < len(edges) - 1 and free_window[i])
    return free_windows, false_windows


def sweep(
    t: np.ndarray,
    ratio: np.ndarray,
    fault: np.ndarray,
    contacts: Sequence[ContactLabel],
    scales: Sequence[float],
    consequences: Sequence[tuple[float, float]] = (),
) -> list[Match]:
    """`match` at every threshold scale: the alarm at scale s is ``ratio > s`` or a reported fault, with
    ``ratio`` (T,) = max_i |y_i| / threshold_i (the stop rule without debounce)."""
    fault = np.asarray(fault, dtype=bool)
    free = _free_time(t, contacts, 0.0, consequences)
    return [
        match(t, (ratio > s) | fault, fault, contacts, consequences=consequences, _free=free) for s in scales
    ]
