"""Event matching: which alarms detect which collisions, and which are false. Stated once, here.

- A **collision** is a contact of a collision type (transient, push, clamp) from its first touch (onset) to
  its last touch (end). Its **detection window** runs from the onset to ``end + AFTER_S`` (at most
  ``MAX_WINDOW_S`` after the onset). It is **detected** when the alarm is raised at any sample in the
  window; the **delay** is the time from the onset to the first such sample (ms). An alarm already raised
  at the onset counts as a detection with zero delay (and was a false alarm before).
- **Alarm events** are the rising edges of the alarm; edges within ``REFRACTORY_S`` of the previous event
  merge into it (a stopped arm, or a chattering alarm, is one event).
- An alarm event is a **fault stop** when the detector reported a sensor fault at that sample (the correct
  fail-safe reaction, not counted as false), an **interaction stop** when it falls in the window of an
  intended (guiding) contact, a **true alarm** when it falls in a collision's window, and otherwise a
  **false alarm**.
- **Collision-free time** is the episode minus the windows of all contacts; false alarms per hour are
  counted on it. For ROC curves it is cut into ``ROC_WINDOW_S`` windows; the false-positive rate is the
  share of those windows with a false alarm.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from bdob_gym.benchmark.episodes import Contact

AFTER_S = 0.1
MAX_WINDOW_S = 1.0
REFRACTORY_S = 0.5
ROC_WINDOW_S = 1.0


@dataclass(frozen=True)
class Match:
    """Scored alarms of one detector on one episode."""

    detected: tuple[bool, ...]  # per collision, in order
    delay_ms: tuple[float | None, ...]
    false_alarms: int
    fault_stops: int
    interaction_stops: int
    interactions: int
    free_time_s: float
    free_windows: int
    false_windows: int


def alarm_events(t: np.ndarray, alarm: np.ndarray) -> np.ndarray:
    """Indices of alarm events: rising edges; a run of alarm that starts less than REFRACTORY_S after the
    previous run ended merges into that event."""
    edges = np.diff(np.concatenate([[0], alarm.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    events: list[int] = []
    last_end = -np.inf
    for start, end in zip(starts, ends, strict=True):
        if not events or t[start] - last_end >= REFRACTORY_S:
            events.append(int(start))
        last_end = t[end]
    return np.array(events, dtype=int)


def window(contact: Contact) -> tuple[float, float]:
    return contact.onset, min(contact.end + AFTER_S, contact.onset + MAX_WINDOW_S)


def match(t: np.ndarray, alarm: np.ndarray, fault: np.ndarray, contacts: tuple[Contact, ...]) -> Match:
    """Score ``alarm`` (T,) against ``contacts``; ``fault`` (T,) marks samples the detector reported as
    sensor faults."""
    collisions = [c for c in contacts if c.collision]
    detected, delays = [], []
    for c in collisions:
        lo, hi = window(c)
        inside = np.flatnonzero(alarm & (t >= lo - 1e-9) & (t <= hi + 1e-9))
        detected.append(bool(len(inside)))
        delays.append(float((t[inside[0]] - c.onset) * 1e3) if len(inside) else None)
    false_alarms = fault_stops = interaction_stops = 0
    windows = [(*window(c), c.collision) for c in contacts]
    event_times = []
    for k in alarm_events(t, alarm):
        tk = t[k]
        if fault[k]:
            fault_stops += 1
            continue
        hit = [collision for lo, hi, collision in windows if lo - 1e-9 <= tk <= hi + 1e-9]
        if any(hit):
            continue
        if hit:
            interaction_stops += 1
            continue
        false_alarms += 1
        event_times.append(tk)
    # collision-free time and windows for the false-positive rate
    free = np.ones(len(t), dtype=bool)
    for lo, hi, _ in windows:
        free &= ~((t >= lo) & (t <= hi))
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    free_time = float(free.sum() * dt)
    edges = np.arange(t[0], t[-1] + ROC_WINDOW_S, ROC_WINDOW_S)
    free_windows = false_windows = 0
    for lo, hi in itertools.pairwise(edges):
        in_window = (t >= lo) & (t < hi)
        if in_window.any() and free[in_window].mean() > 0.5:
            free_windows += 1
            if any(lo <= e < hi for e in event_times):
                false_windows += 1
    return Match(
        detected=tuple(detected),
        delay_ms=tuple(delays),
        false_alarms=false_alarms,
        fault_stops=fault_stops,
        interaction_stops=interaction_stops,
        interactions=sum(not c.collision for c in contacts),
        free_time_s=free_time,
        free_windows=free_windows,
        false_windows=false_windows,
    )
