"""The robot's own external-torque estimate as a baseline row: thresholds on what the vendor's controller
already computes (Franka: ``tau_ext_hat_filtered``, the ``tau_ext0..6`` of its loggers).

    alarm_k  <=>  |tau_vendor,i,k| > threshold_i   for some joint i

at Franka's shipped thresholds (`FRANKA_DEFAULTS`, the collision thresholds of libfranka's examples) or
calibrated on collision-free data like every other detector. A sample whose estimate is not a finite
number is a fault (the stop is raised and reported). It runs only on a log that carries the estimate: the
simulation has no vendor.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the detectors' package loads numba: imported where a row is scored
    from bdob_gym.detectors.base import OfflineResult, StopRule

NAME = "vendor_estimate"
FRANKA_DEFAULTS = (20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0)
"""Franka's collision torque thresholds (N m, joints 1-7) in libfranka's examples
(``setDefaultBehavior``: ``setCollisionBehavior`` with 20, 20, 18, 18, 16, 14, 12 N m)."""


class VendorEstimate:
    """Thresholds on the robot's own external-torque estimate (see the module docstring).

    Args:
        dof: the arm's joint count.
        stop: the stop rule (None: uncalibrated).
        name: the row's name (``vendor_estimate``, or ``vendor_estimate@defaults``).
    """

    units = "N m"
    calibrated = True

    def __init__(self, dof: int, stop: StopRule | None = None, name: str = NAME) -> None:
        from bdob_gym.detectors.base import StopRule

        self.dof, self.name = dof, name
        self.stop = stop if stop is not None else StopRule()

    @property
    def channels(self) -> int:
        return self.dof

    @property
    def stop(self) -> StopRule:
        return self._stop

    @stop.setter
    def stop(self, rule: StopRule) -> None:
        rule.check(self.dof)
        self._stop = rule

    @property
    def thresholds(self) -> np.ndarray:
        th = self._stop.thresholds
        return np.full(self.dof, np.inf) if th is None else np.broadcast_to(th, (self.dof,)).copy()

    def evaluate(self, tau_vendor: np.ndarray) -> OfflineResult:
        """The stop rule over the estimate (T x n); a non-finite row is a fault."""
        from bdob_gym.detectors.base import OfflineResult

        signal = np.asarray(tau_vendor, dtype=float)
        if signal.ndim != 2 or signal.shape[1] != self.dof:
            raise ValueError(f"the vendor estimate has shape {signal.shape}, expected (T, {self.dof})")
        bad = ~np.all(np.isfinite(signal), axis=1)
        level = self._stop.levels(np.where(bad[:, None], 0.0, signal))
        level[bad] = 2
        fault = np.where(bad, "vendor estimate is not finite", "").astype(object)
        return OfflineResult(
            signal=signal, threshold=self.thresholds, level=level, alarm=level == 2, fault=fault
        )

    @classmethod
    def franka_defaults(cls, dof: int) -> VendorEstimate:
        """The row at Franka's shipped thresholds (a 7-joint arm only)."""
        if dof != len(FRANKA_DEFAULTS):
            raise ValueError(f"Franka's default thresholds are for 7 joints, the robot has {dof}")
        from bdob_gym.detectors.base import StopRule

        return cls(dof, StopRule(thresholds=np.array(FRANKA_DEFAULTS)), name=f"{NAME}@franka_defaults")
