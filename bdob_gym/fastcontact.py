"""Moved to `bdob_gym.simulation.compiled.libmujoco`, `bdob_gym.simulation.mujoco_versions`,
`bdob_gym.simulation.compiled.contact`; kept for one release (a thin re-export, so that external code
and pickles that name ``bdob_gym.fastcontact`` keep working). Import from the new path."""

from __future__ import annotations

from bdob_gym.simulation.compiled.contact import (
    AVAILABLE,
    CONTACT_TYPES,
    LAYOUT,
    contact_block,
    external_torque,
    log_contacts,
    timestep_view,
)
from bdob_gym.simulation.compiled.libmujoco import (  # noqa: F401
    _PRIMITIVES,
    LayoutError,
    _ctype,
    _layout,
    _load_f64,
    _load_i32,
    _load_i64,
    _loader,
    _struct,
    mj_contactForce,
    mj_geomDistance,
    mj_jac,
    mj_mulJacTVec,
    mj_step,
)
from bdob_gym.simulation.mujoco_versions import (
    DISABLE_CONTACT,
)

__all__ = [
    "AVAILABLE",
    "CONTACT_TYPES",
    "DISABLE_CONTACT",
    "LAYOUT",
    "LayoutError",
    "contact_block",
    "external_torque",
    "log_contacts",
    "mj_contactForce",
    "mj_geomDistance",
    "mj_jac",
    "mj_mulJacTVec",
    "mj_step",
    "timestep_view",
]
