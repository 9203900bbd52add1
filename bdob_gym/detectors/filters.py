"""Discrete filters of the detectors, each with an online step and an offline (whole-array) form that
give the same numbers.

As in ``scipy.signal``, a filter's design is data (a frozen dataclass) and its state is separate (arrays the
detector owns). All filters act per joint on vectors; offline forms take arrays of shape (T, n).

- `LowPass1`: y' = K (x - y) with x held over each step, ``y_k = a y_{k-1} + (1 - a) x_k`` with
  ``a = exp(-K dt)`` (``"exact"``: the zero-order-hold equivalent, a step input gives exactly
  1 - exp(-K t) at the samples, stable for any K dt) or ``a = 1 - K dt`` (``"euler"``: forward Euler, De
  Luca & Mattone's discrete residual, stable for K dt < 1).
- `Butterworth2`: second-order Butterworth low-pass K^2 / (s^2 + sqrt(2) K s + K^2), bilinear transform
  with the corner pre-warped, direct form II transposed.
- `HighPass1`: s / (s + w_c) with a corner that may change every sample, Tustin:
  ``a = w_c,k dt / 2;  y_k = ((x_k - x_{k-1}) + (1 - a) y_{k-1}) / (1 + a)`` (Jung et al. 2014,
  eq. 20, discretised).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from bdob_gym.detectors import checks, kernels


def _positive(name: str, value) -> np.ndarray:
    return checks.positive(name, value)


DISCRETISATIONS = ("exact", "euler")


@dataclass(frozen=True)
class LowPass1:
    """First-order low-pass K / (s + K). ``gain`` K in rad/s (per channel); ``method`` ``"exact"``
    (zero-order-hold equivalent) or ``"euler"`` (forward Euler)."""

    gain: np.ndarray
    method: str = "exact"

    def pole(self, dt: float) -> np.ndarray:
        cache = self.__dict__.setdefault("_cache", {})
        cached = cache.get("dt")
        # The control step rarely changes: compute the pole once per step size (time stamps differ in the
        # last bits from one step to the next, which must not count as a change).
        if cached is None or not abs(dt - cached) <= 1e-12 * dt:  # NaN recomputes
            gain = np.asarray(self.gain, dtype=float)
            a = np.exp(-gain * dt) if self.method == "exact" else 1.0 - gain * dt
            cache.update(dt=dt, a=np.ascontiguousarray(a), b=np.ascontiguousarray(1.0 - a))
        return cache["a"]

    def pole_cache(self, n: int, step_dt: float) -> kernels.PoleCache:
        """The pole as `pole` holds it (call `pole` first), asked last at ``step_dt``, for a compiled loop
        over n channels that keeps it by the same rule (`bdob_gym.detectors.kernels.PoleCache`)."""
        gain = np.ascontiguousarray(np.broadcast_to(np.asarray(self.gain, dtype=float), (n,)))
        return kernels.PoleCache(gain, self.method == "exact", float(step_dt), float(self._cache["dt"]))

    def hold(self, dt: float, a: np.ndarray, b: np.ndarray) -> None:
        """Take over the pole (a, b) that a compiled loop computed at step ``dt``, as `pole` would have."""
        self.__dict__.setdefault("_cache", {}).update(dt=float(dt), a=a.copy(), b=b.copy())

    def step_increment(self, y: np.ndarray, u: np.ndarray, dt: float) -> None:
        """In place, compiled: y = a y + (1 - a) u / dt, for an increment u over the step."""
        a = self.pole(dt)
        kernels.lowpass(y, u, dt, a, self._cache["b"])

    def run(self, x: np.ndarray, dt: float, y0: np.ndarray) -> np.ndarray:
        """y_1..y_T from x_1..x_T (rows) and y_0, for a constant step ``dt``."""
        a = np.broadcast_to(self.pole(dt), x.shape[1:])
        b = 1.0 - a
        out = np.empty_like(x)
        for j in range(x.shape[1]):  # lfilter needs scalar coefficients per column
            out[:, j] = lfilter([b[j]], [1.0, -a[j]], x[:, j], zi=[a[j] * y0[j]])[0]
        return out


@dataclass(frozen=True)
class Butterworth2:
    """Second-order Butterworth low-pass at ``corner`` rad/s (scalar), bilinear with pre-warping."""

    corner: float

    def coefficients(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Digital (b, a) for step ``dt``; requires corner dt < pi (below Nyquist)."""
        c = 2.0 / dt
        w = c * math.tan(self.corner * dt / 2.0)  # pre-warped analog corner
        k0 = c * c + math.sqrt(2.0) * w * c + w * w
        b = np.array([w * w, 2 * w * w, w * w]) / k0
        a = np.array([1.0, (2 * w * w - 2 * c * c) / k0, (c * c - math.sqrt(2.0) * w * c + w * w) / k0])
        return b, a

    def step(self, state: np.ndarray, x: np.ndarray, dt: float) -> np.ndarray:
        """Advance ``state`` (2 x n, direct form II transposed) in place by input ``x``; return y."""
        b, a = self.coefficients(dt)
        y = b[0] * x + state[0]
        state[0] = b[1] * x - a[1] * y + state[1]
        state[1] = b[2] * x - a[2] * y
        return y

    def run(self, x: np.ndarray, dt: float, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Filter rows of ``x`` from ``state`` (2 x n); return outputs and the final state."""
        b, a = self.coefficients(dt)
        y, zf = lfilter(b, a, x, axis=0, zi=state)
        return y, zf


@dataclass(frozen=True)
class HighPass1:
    """First-order high-pass s / (s + w_c), Tustin, with a per-sample corner w_c (rad/s)."""

    def run(self, x: np.ndarray, x0: np.ndarray, y0: np.ndarray, corner: np.ndarray, dt: float) -> np.ndarray:
        """Outputs y_1..y_T for inputs x_1..x_T (rows, T x n), corners w_c,1..T (rad/s, (T,) or a scalar),
        from x_0 and y_0: the online kernel's recursion over the rows, compiled
        (`bdob_gym.detectors.kernels.highpass_rows`; a coefficient that changes every sample has no
        ``lfilter`` form)."""
        x = np.ascontiguousarray(x, dtype=float)
        a = np.ascontiguousarray(np.broadcast_to(np.asarray(corner, dtype=float) * dt / 2.0, (len(x),)))
        out = np.empty_like(x)
        kernels.highpass_rows(
            x, np.ascontiguousarray(x0, dtype=float), np.ascontiguousarray(y0, dtype=float), a, out
        )
        return out


def check_lowpass(name: str, gain, method: str, dt: float) -> None:
    """Validate a first-order low-pass: positive gain, a known method, and gain * dt < 1 for Euler."""
    checks.choice("discretisation", method, DISCRETISATIONS)
    gain = checks.positive(name, gain)
    checks.scalar("dt_max", dt)
    if method == "euler" and np.any(gain * dt >= 1.0):
        raise ValueError(
            f"{name} * dt must be below 1 for the explicit (forward Euler) integrator, got "
            f"{name} = {np.max(gain)} 1/s at dt = {dt} s"
        )


@dataclass(frozen=True)
class LowPassParams:
    """Parameters of a detector built on a first-order low-pass K / (s + K): ``gain`` K, 1/s (scalar or
    one per joint); ``dt_max``, the largest control step it supports, s (a larger one is a fault; the
    default 5 ms admits control rates down to 200 Hz); ``discretisation``:
    ``"exact"`` (zero-order-hold equivalent, any K dt) or ``"euler"`` (forward Euler, K dt < 1 checked
    here). Detectors subclass it, adding their own fields."""

    gain: float | tuple[float, ...] = 50.0
    dt_max: float = 5e-3
    discretisation: str = "exact"

    def __post_init__(self) -> None:
        check_lowpass("gain", self.gain, self.discretisation, self.dt_max)


__all__ = [
    "DISCRETISATIONS",
    "Butterworth2",
    "HighPass1",
    "LowPass1",
    "LowPassParams",
    "_positive",
    "check_lowpass",
]
