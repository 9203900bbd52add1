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
- A collision is **detected** when the alarm *rises* (a sample with the alarm on after one with it off)
  inside its window; the **delay** is from the onset to the first such rise (ms). An alarm that is
  already on at the onset (it rose before the first touch) is not a detection: the collision is counted
  as **masked** (and not detected) unless the alarm falls and rises again inside the window, and the
  alarm's own event, which began before the onset, is a false alarm (next rule).
- **Alarm events** are the rising edges of the alarm; edges within ``REFRACTORY_S`` of the end of the
  previous alarm run merge into its event (a stopped arm, or a chattering alarm, is one event). An event
  is classified by the sample at which it began: a **fault stop** when the detector reported a sensor
  fault there (the correct fail-safe reaction, not counted as false), **true** inside a collision's
  span (its whole contact, which for a long push outlasts its detection window, plus ``AFTER_S`` and
  ``SETTLE_S``, the recovery of the arm and the filters; base collisions included: a contact did
  happen), an **interaction stop** inside the span of an intended (guiding) contact, and otherwise a
  **false alarm**.
- **Collision-free time** is the episode minus the spans of all contacts; false alarms per hour are
  counted on it. (Version 0 also cut it into ``ROC_WINDOW_S`` windows for a false-positive rate; the
  ``free_windows`` and ``false_windows`` counts are kept for that v0 field.)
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
    edges = np.diff(np.concatenate([[0], alarm.astype(np.int8), [0]]))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1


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


def window(contact: ContactLabel) -> tuple[float, float]:
    """The detection window: onset to ``end + AFTER_S``, at most ``MAX_WINDOW_S`` after the onset."""
    return contact.onset, min(contact.end + AFTER_S, contact.onset + MAX_WINDOW_S)


def span(contact: ContactLabel) -> tuple[float, float]:
    """The whole contact, ``AFTER_S`` and ``SETTLE_S`` after it: an alarm raised in it is not false, and it
    is not collision-free time (a push may last longer than a detection window; see ``SETTLE_S``)."""
    return contact.onset, contact.end + AFTER_S + SETTLE_S


def match(t: np.ndarray, alarm: np.ndarray, fault: np.ndarray, contacts: Sequence[ContactLabel]) -> Match:
    """Score ``alarm`` (T,) against ``contacts``; ``fault`` (T,) marks samples the detector reported as
    sensor faults. Per-collision results cover every collision (base ones too: the caller leaves those
    out of the rates)."""
    alarm = np.asarray(alarm, dtype=bool)
    starts, _ = alarm_runs(alarm)
    rise_times = t[starts]
    detected, masked, delays = [], [], []
    collisions = [c for c in contacts if c.collision]
    for c in collisions:
        lo, hi = window(c)
        rises = rise_times[(rise_times >= lo - _EPS) & (rise_times <= hi + _EPS)]
        on_at_onset = _alarm_on_at(t, alarm, c.onset)
        detected.append(bool(len(rises)))
        masked.append(bool(on_at_onset and not len(rises)))
        delays.append(float((rises[0] - c.onset) * 1e3) if len(rises) else None)
    false_alarms = fault_stops = interaction_stops = 0
    windows = [(*span(c), c.collision) for c in contacts]
    false_times = []
    for k in alarm_events(t, alarm):
        tk = t[k]
        if fault[k]:
            fault_stops += 1
            continue
        hit = [collision for lo, hi, collision in windows if lo - _EPS <= tk <= hi + _EPS]
        if any(hit):
            continue
        if hit:
            interaction_stops += 1
            continue
        false_alarms += 1
        false_times.append(tk)
    free = np.ones(len(t), dtype=bool)
    for lo, hi, _ in windows:
        free &= ~((t >= lo) & (t <= hi))
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    free_windows, false_windows = _roc_windows(t, free, false_times)
    return Match(
        detected=tuple(detected),
        masked=tuple(masked),
        delay_ms=tuple(delays),
        false_alarms=false_alarms,
        fault_stops=fault_stops,
        interaction_stops=interaction_stops,
        interactions=sum(not c.collision for c in contacts),
        free_time_s=float(free.sum() * dt),
        free_windows=free_windows,
        false_windows=false_windows,
        first_alarm=int(starts[0]) if len(starts) else None,
    )


def _alarm_on_at(t: np.ndarray, alarm: np.ndarray, onset: float) -> bool:
    """Whether the alarm was already on at the last sample before ``onset`` (it rose before the touch)."""
    k = int(np.searchsorted(t, onset - _EPS)) - 1
    return bool(k >= 0 and alarm[k])


def _roc_windows(t: np.ndarray, free: np.ndarray, false_times: list[float]) -> tuple[int, int]:
    """Version 0's false-positive windows: ``ROC_WINDOW_S`` windows mostly collision-free, and those
    holding a false alarm."""
    if len(t) < 2:
        return 0, 0
    edges = np.arange(t[0], t[-1] + ROC_WINDOW_S, ROC_WINDOW_S)
    index = np.searchsorted(edges, t, side="right") - 1
    counts = np.bincount(index, minlength=len(edges))
    free_counts = np.bincount(index, weights=free, minlength=len(edges))
    free_window = (counts > 0) & (free_counts > 0.5 * counts)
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
) -> list[Match]:
    """`match` at every threshold scale: the alarm at scale s is ``ratio > s`` or a reported fault, with
    ``ratio`` (T,) = max_i |y_i| / threshold_i (the stop rule without debounce)."""
    return [match(t, (ratio > s) | fault, fault, contacts) for s in scales]
