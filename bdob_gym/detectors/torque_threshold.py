"""The naive baseline, as practitioners run it: the direct estimate of the external torque against fixed
per-joint thresholds as a vendor ships them (Haddadin et al., T-RO 2017, section IV-A, "direct
estimation"):

    y = M(q) q''_est + C(q, q') q' + G(q) + tau_f(q') - tau,     q''_est,k = (q'_k - q'_{k-1}) / dt

unfiltered by default: its transfer function from tau_ext to y is 1 (with an exact model), so every
model error and the noise of the differenced velocity reach the signal at full bandwidth. The alarm is

    |y_i| > th_i,    th_i = rho tau_max,i,    rho = sum(th_franka) / sum(tau_max,franka) = 118 / 384

where th_franka = (20, 20, 18, 18, 16, 14, 12) N m are libfranka's default lower torque thresholds and
tau_max,franka = (87, 87, 87, 87, 12, 12, 12) N m the Panda's torque limits: the vendor's thresholds as a
fraction of the torque limits, applied to the limits of the arm at hand (``robot.tau_max``). A single
ratio, because libfranka's per-joint ratios (0.21 to 1.33) belong to its own joint sizes; on another
arm they would put a threshold above a large wrist joint's limit. Pass ``vendor_thresholds`` to use an
arm's shipped values (e.g. `LIBFRANKA_LOWER_TORQUE_THRESHOLDS`).

The thresholds are shipped, not calibrated (``calibrated = False``): a benchmark keeps them and reports
the detector at its own operating point. Optional ``gain``: a first-order low-pass K / (s + K) on y; with
K equal to ROB's gain the filtered estimate has ROB's transfer function K / (s + K) and differs from ROB
only by rounding and the q'' estimate (see docs/detectors.md), so the default leaves it off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bdob_gym.detectors import checks, kernels
from bdob_gym.detectors.base import Detector, Recording, StopRule
from bdob_gym.detectors.filters import DISCRETISATIONS, LowPass1, check_lowpass
from bdob_gym.nominal import NominalTerms, TermsBatch

LIBFRANKA_LOWER_TORQUE_THRESHOLDS = (20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0)
"""libfranka's default lower torque thresholds of the 7-joint Panda, N m."""

FRANKA_TORQUE_LIMITS = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
"""The 7-joint Panda's joint torque limits, N m."""

VENDOR_RATIO = sum(LIBFRANKA_LOWER_TORQUE_THRESHOLDS) / sum(FRANKA_TORQUE_LIMITS)
"""rho = 118 / 384 = 0.307: libfranka's thresholds as a fraction of the torque limits."""


def vendor_thresholds(tau_max: np.ndarray) -> np.ndarray:
    """th_i = rho tau_max,i (N m), the default shipped thresholds for an arm with limits ``tau_max``."""
    return VENDOR_RATIO * np.asarray(tau_max, dtype=float)


@dataclass(frozen=True)
class TorqueThresholdParams:
    """``gain``: None (default: unfiltered, the practitioners' form) or K, 1/s, of a first-order
    low-pass (scalar or one per joint); ``vendor_thresholds``: fixed thresholds, N m (scalar or one per
    joint; None: rho ``robot.tau_max``, see the module); ``dt_max``: the largest control step, s (a
    larger one is a fault); ``discretisation`` of the optional low-pass, ``"exact"`` or ``"euler"``."""

    gain: float | tuple[float, ...] | None = None
    vendor_thresholds: float | tuple[float, ...] | None = None
    dt_max: float = 5e-3
    discretisation: str = "exact"

    def __post_init__(self) -> None:
        checks.choice("discretisation", self.discretisation, DISCRETISATIONS)
        checks.scalar("dt_max", self.dt_max)
        if self.gain is not None:
            check_lowpass("gain", self.gain, self.discretisation, self.dt_max)
        if self.vendor_thresholds is not None:
            checks.positive("vendor_thresholds", self.vendor_thresholds)


class TorqueThreshold(Detector):
    """Direct estimate (measured torque minus nominal inverse dynamics) against vendor thresholds."""

    name = "torque_threshold"
    Params = TorqueThresholdParams
    calibrated = False

    def _setup(self) -> None:
        n, p = self.robot.dof, self.params
        self.filter = (
            None if p.gain is None else LowPass1(checks.per_joint("gain", p.gain, n), p.discretisation)
        )
        given = p.vendor_thresholds
        self.vendor = (
            vendor_thresholds(self.robot.tau_max)
            if given is None
            else checks.per_joint("vendor_thresholds", given, n)
        )
        self.y = np.zeros(n)

    def _default_stop(self) -> StopRule:
        return StopRule(thresholds=self.vendor.copy())

    @property
    def warmup_s(self) -> float:
        """Unfiltered: 0 (only the restart sample, whose q''_est is 0, is flagged); filtered: 3 / K."""
        return 0.0 if self.filter is None else 3.0 / float(np.min(self.filter.gain))

    def _init(self, t, q, dq, tau, terms: NominalTerms) -> np.ndarray:
        self.dq = np.array(dq, dtype=float)
        self.y = np.array(terms.Cdq + terms.G + terms.friction - tau, dtype=float)  # q'' = 0
        self._x = np.zeros(self.robot.dof)
        return self.y.copy()

    def _step(self, t, dt, q, dq, tau, tau_cmd, terms: NominalTerms) -> np.ndarray:
        kernels.direct_residual(terms.M, dq, self.dq, dt, terms.Cdq, terms.G, terms.friction, tau, self._x)
        if self.filter is None:
            return self._x.copy()
        self.filter.step_increment(self.y, self._x * dt, dt)
        return self.y.copy()

    def _run(self, rec: Recording, terms: TermsBatch, start: int, stop: int) -> np.ndarray:
        dt = float(rec.t[start + 1] - rec.t[start])
        sl = slice(start + 1, stop)
        ddq = np.diff(rec.dq[start:stop], axis=0) / dt
        x = np.einsum("tij,tj->ti", terms.M[sl], ddq) + terms.Cdq[sl] + terms.G[sl] + terms.friction[sl]
        out = np.empty((stop - start, self.robot.dof))
        out[0] = terms.Cdq[start] + terms.G[start] + terms.friction[start] - rec.tau[start]
        out[1:] = x - rec.tau[sl] if self.filter is None else self.filter.run(x - rec.tau[sl], dt, out[0])
        return out
