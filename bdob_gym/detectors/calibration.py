"""Thresholds from collision-free data (the paper's protocol, Jung et al. 2014, section 4: the threshold
is set from the signal of the same motion without collision).

    threshold_i = (1 + margin) * max_k |y_i,k|   over every calibration recording,   at least ``floor``

Samples flagged as sensor faults are left out (they raise the stop signal by themselves).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from bdob_gym.detectors.base import Detector, Recording, StopRule
from bdob_gym.nominal import TermsBatch


def peak_signal(
    detector: Detector, recordings: Iterable[Recording | tuple[Recording, TermsBatch]]
) -> np.ndarray:
    """max |y_i| per channel over the valid samples of ``recordings``."""
    peak = np.zeros(detector.channels)
    count = 0
    for item in recordings:
        rec, terms = item if isinstance(item, tuple) else (item, None)
        result = detector.evaluate(rec, terms)
        valid = result.fault == ""
        if np.any(valid):
            peak = np.maximum(peak, np.max(np.abs(result.signal[valid]), axis=0))
        count += 1
    if count == 0:
        raise ValueError("recordings is empty: calibration needs at least one collision-free recording")
    return peak


def calibrate(
    detector: Detector,
    recordings: Iterable[Recording | tuple[Recording, TermsBatch]],
    *,
    margin: float = 0.25,
    floor: float = 1e-3,
    contact_ratio: float | None = None,
    debounce: int | None = None,
) -> StopRule:
    """Set ``detector.stop`` from collision-free ``recordings`` and return the new `StopRule`.

    Args:
        margin: relative margin above the collision-free peak (0.25: 25 % above).
        floor: smallest threshold, in the detector's units (guards an all-zero signal).
        contact_ratio: if given, contact thresholds at this fraction of the collision thresholds.
        debounce: consecutive samples above threshold (default: keep the detector's).
    """
    for name, value in (("margin", margin), ("floor", floor)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a non-negative number, got {value!r}")
    if floor == 0:
        raise ValueError("floor must be positive")
    if contact_ratio is not None and not (0 < contact_ratio <= 1):
        raise ValueError(f"contact_ratio must lie in (0, 1], got {contact_ratio!r}")
    thresholds = np.maximum((1.0 + margin) * peak_signal(detector, recordings), floor)
    rule = StopRule(
        thresholds=thresholds,
        contact_thresholds=None if contact_ratio is None else contact_ratio * thresholds,
        debounce=detector.stop.debounce if debounce is None else debounce,
    )
    rule.check(detector.channels)
    detector.stop = rule
    return rule
