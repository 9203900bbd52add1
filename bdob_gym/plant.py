"""Moved to `bdob_gym.simulation.plant`; kept for one release (a thin re-export, so that external code and
pickles that name ``bdob_gym.plant`` keep working). Import from the new path."""

from __future__ import annotations

from bdob_gym.simulation.plant import (  # noqa: F401
    _CONTACT_TYPES,
    _OPTION_FIELDS,
    _STAT_FIELDS,
    DISABLE_CONTACT,
    RUNTIME_FIELD_BYTES,
    Plant,
    _copied,
    restore_attributes,
    saved_attributes,
)

__all__ = ["DISABLE_CONTACT", "RUNTIME_FIELD_BYTES", "Plant", "restore_attributes", "saved_attributes"]
