"""Moved to `bdob_gym.kernels`, `bdob_gym.friction`; kept for one release (a thin re-export, so that
external code and pickles that name ``bdob_gym.plant_kernels`` keep working). Import from the new path."""

from __future__ import annotations

from bdob_gym.friction import (
    coulomb_midpoint,
)
from bdob_gym.kernels import (
    BRAKE,
    QUINTIC,
    TrackingLaw,
    all_finite,
    brake_sample,
    computed_torque,
    nominal_products,
    quintic_sample,
    reference_sample,
)

__all__ = [
    "BRAKE",
    "QUINTIC",
    "TrackingLaw",
    "all_finite",
    "brake_sample",
    "computed_torque",
    "coulomb_midpoint",
    "nominal_products",
    "quintic_sample",
    "reference_sample",
]
