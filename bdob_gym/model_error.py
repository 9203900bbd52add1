"""Moved to `bdob_gym.simulation.model_error`; kept for one release (a thin re-export, so that external
code and pickles that name ``bdob_gym.model_error`` keep working). Import from the new path."""

from __future__ import annotations

from bdob_gym.simulation.model_error import (  # noqa: F401
    PRESETS,
    CatalogueValues,
    ModelError,
    ModelErrorSpec,
    _check,
    preset,
    resolve,
)

__all__ = ["PRESETS", "CatalogueValues", "ModelError", "ModelErrorSpec", "preset", "resolve"]
