"""Moved to `bdob_gym.simulation.mujoco_versions`; kept for one release (a thin re-export, so that external
code and pickles that name ``bdob_gym.mjcompat`` keep working). Import from the new path."""

from __future__ import annotations

from bdob_gym.simulation.mujoco_versions import (  # noqa: F401
    FULLM_FORM,
    _fullm_form,
    copy_data,
    full_inertia,
    fullm_pointers,
)

__all__ = ["FULLM_FORM", "copy_data", "full_inertia", "fullm_pointers"]
