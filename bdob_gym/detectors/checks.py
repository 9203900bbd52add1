"""Validation of detector parameters, once at construction: each check names the parameter and says in
one line what it must be, whatever the wrong value (a string, a complex number, a bool, an array of the
wrong length, NaN)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np

BOUNDS: dict[str, tuple[float, float, str]] = {
    "dt_max": (1e-5, 1.0, "s"),
    "k_noise": (1e-2, 1e5, "rad/s"),
    "gain": (1e-3, 1e5, "1/s"),
    "w_low": (1e-3, 1e4, "rad/s"),
    "U": (1e-3, 1e4, "rad/s"),
    "V": (0.0, 1e3, ""),
    "inertia": (1e-6, 1e4, "kg m^2"),
    "vendor_thresholds": (1e-3, 1e5, "N m"),
}
"""Physically meaningful range of each named detector parameter (SI): a control period from 10 us to 1 s;
filter corners and observer gains from 1 mrad/s (a 17-minute time constant) to 1e5 rad/s (beyond any
control rate's Nyquist frequency); DOB inertias from a gram-millimetre-scale wrist to a large base axis;
thresholds from 1 mN m to 100 kN m. A value outside is a typo or an exponent slip, refused at construction
(1e-300 or 1e300 would pass every positivity check and silently disable the detector)."""


def bounded(name: str, array: np.ndarray) -> None:
    """Refuse values of parameter ``name`` outside its `BOUNDS` (if it has one)."""
    if name not in BOUNDS:
        return
    low, high, unit = BOUNDS[name]
    values = np.atleast_1d(np.asarray(array, dtype=float))
    bad = values[(values < low) | (values > high)]
    if len(bad):
        unit = f" {unit}" if unit else ""
        raise ValueError(f"{name} must lie in [{low:g}, {high:g}]{unit}, got {float(bad[0])!r}")


def _is_real(value: Any) -> bool:
    """A real number that is not a bool (``True`` is an int to Python, never a gain to a user)."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def number(name: str, value: Any, *, minimum: float = 0.0, inclusive: bool = False) -> float:
    """One finite real number above ``minimum`` (or at it, with ``inclusive``), as a float."""
    if not _is_real(value) or not math.isfinite(float(value)):
        raise ValueError(f"{name} must be a finite real number, got {value!r}")
    value = float(value)
    if value < minimum or (value == minimum and not inclusive):
        bound = ">=" if inclusive else ">"
        raise ValueError(f"{name} must be {bound} {minimum:g}, got {value!r}")
    bounded(name, np.array(value))
    return value


def positive(name: str, value: Any) -> np.ndarray:
    """A positive finite real number or a flat sequence of them, as a float array (shape () or (k,))."""
    if isinstance(value, (str, bytes)) or value is None:
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    if isinstance(value, np.ndarray):
        items = list(value.ravel()) if value.ndim <= 1 else None
    elif isinstance(value, Sequence):
        items = list(value)
    else:
        items = [value]
    if items is None or not items or not all(_is_real(v) for v in items):
        raise ValueError(f"{name} must be positive and finite (a real number or a flat list), got {value!r}")
    array = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(array)) or np.any(array <= 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    bounded(name, array)
    return array


def scalar(name: str, value: Any) -> float:
    """One positive finite real number (not a list)."""
    if isinstance(value, (np.ndarray, Sequence)) and not isinstance(value, str):
        raise ValueError(f"{name} must be a single positive number, got {value!r}")
    return float(positive(name, value))


def per_joint(name: str, value: Any, n: int) -> np.ndarray:
    """A positive value per joint: a scalar (broadcast) or ``n`` values, as an (n,) float array."""
    array = positive(name, value)
    if array.shape not in ((), (1,), (n,)):
        raise ValueError(f"{name} has {array.size} values, expected 1 or {n} (one per joint)")
    return np.broadcast_to(array.reshape(-1) if array.ndim else array, (n,)).astype(float)


def choice(name: str, value: Any, options: tuple) -> Any:
    """One of ``options`` (compared by type and value, so that ``True`` is not ``1``)."""
    if not any(type(value) is type(option) and value == option for option in options):
        raise ValueError(f"{name} must be one of {options}, got {value!r}")
    return value
