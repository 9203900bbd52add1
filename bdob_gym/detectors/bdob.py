"""BdDOB: the adaptive band-designed disturbance observer (Jung, Koo, Choi & Moon, J. Mech. Sci.
Technol. 28(11):4389-4395, 2014, eq. 20):

    Q_band(s) = s K_noise / ((s + K_noise)(s + V w_max(t) + U)),
    w_max(t) = max_i |q'_i(t)|  (eq. 17, rad/s),   V = 2(n - 1)  (Table 1),   U > 0

The high-pass corner follows the frequency boundary of the manipulator dynamics: every term of M and C
oscillates at most at 2(n - 1) w_max, so the model error lives below the corner while a collision
transient lies above it. U keeps the corner above zero at standstill, which removes the torque-sensor
offset and makes the output settle at rest.

Defaults: K_noise = 100 rad/s (as `FixedBandDOB`), order 1 (eq. 20), V = 2(n - 1), U = 2 rad/s (a 0.5 s
time constant at rest: an offset or a slow drift is gone within about 1.5 s, a collision of tens of ms
passes), base ``momentum`` (model-compensated: gravity and coupling are removed by the model before
filtering, so the high-pass only has to remove the model *error*).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bdob_gym.detectors import checks
from bdob_gym.detectors.band import BandPassDetector, check_band


@dataclass(frozen=True)
class BdDOBParams:
    """``base``: ``"momentum"`` or ``"dob"``; ``k_noise``: rad/s; ``order``: 1 or 2; ``V``: corner per
    unit w_max (None: 2(n - 1)); ``U``: corner at standstill, rad/s; ``inertia``: DOB inertia (dob base);
    ``dt_max``: largest control step, s;
    ``discretisation``: of the order-1 low-pass, ``"exact"`` or ``"euler"``."""

    base: str = "momentum"
    k_noise: float = 100.0
    order: int = 1
    V: float | None = None
    U: float = 2.0
    inertia: tuple[float, ...] | None = None
    dt_max: float = 5e-3
    discretisation: str = "exact"

    def __post_init__(self) -> None:
        check_band(self)
        if self.V is not None:
            checks.number("V", self.V, inclusive=True)
        checks.number("U", self.U)  # the corner at standstill, > 0


class BdDOB(BandPassDetector):
    """Adaptive band-pass disturbance observer, corner V w_max(t) + U."""

    name = "bdob"
    Params = BdDOBParams

    def _setup(self) -> None:
        self.V = 2.0 * (self.robot.dof - 1) if self.params.V is None else float(self.params.V)
        super()._setup()

    def corner_law(self) -> tuple[float, float]:
        return self.V, float(self.params.U)

    def corner(self, dq: np.ndarray) -> np.ndarray | float:
        """w_c = V max_i |q'_i| + U (rad/s), per row of ``dq``."""
        if dq.ndim == 1:
            return self.V * float(np.abs(dq).max()) + self.params.U
        return self.V * np.max(np.abs(dq), axis=-1) + self.params.U
