"""Fixed-band DOB (Jung et al., "Collision detection using band designed disturbance observer", IEEE
CASE 2012): the band-pass of `bdob_gym.detectors.band` with a constant high-pass corner,

    Q_band(s) = s K_noise / ((s + K_noise)(s + w_L)),   w_L constant.

Defaults: K_noise = 100 rad/s (the low-pass corner, 16 Hz: a collision's force rises within 5-10 ms and
crosses a threshold of a fraction of its peak within a few ms, while the momentum's velocity noise,
amplified by K_noise M, stays a fraction of a N m with `realistic` sensors), w_L = 10 rad/s (a corner
that passes a collision and removes offsets and slow model error on slow motions only: the adaptive
band lifts it with speed), base ``momentum``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bdob_gym.detectors import checks
from bdob_gym.detectors.band import BandPassDetector, check_band


@dataclass(frozen=True)
class FixedBandParams:
    """``base``: ``"momentum"`` or ``"dob"``; ``k_noise``: low-pass corner, rad/s; ``order``: 1 or 2;
    ``w_low``: the constant high-pass corner w_L, rad/s; ``inertia``: DOB inertia (dob base);
    ``dt_max``: largest control step, s;
    ``discretisation``: of the order-1 low-pass, ``"exact"`` or ``"euler"``."""

    base: str = "momentum"
    k_noise: float = 100.0
    order: int = 1
    w_low: float = 10.0
    inertia: tuple[float, ...] | None = None
    dt_max: float = 5e-3
    discretisation: str = "exact"

    def __post_init__(self) -> None:
        check_band(self)
        checks.scalar("w_low", self.w_low)


class FixedBandDOB(BandPassDetector):
    """Band-pass disturbance observer with a constant high-pass corner w_L."""

    name = "fixed_band_dob"
    Params = FixedBandParams

    def corner_law(self) -> tuple[float, float]:
        return 0.0, float(self.params.w_low)

    def corner(self, dq: np.ndarray) -> float:
        return float(self.params.w_low)
