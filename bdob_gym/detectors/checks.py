"""Validation of detector parameters, once at construction: each check names the parameter and says in
one line what it must be, whatever the wrong value (a string, a complex number, a bool, an array of the
wrong length, NaN)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np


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
