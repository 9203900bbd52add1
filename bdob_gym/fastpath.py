"""Moved to `bdob_gym.simulation.compiled.libmujoco`, `bdob_gym.simulation.mujoco_versions`,
`bdob_gym.simulation.compiled.mj_nominal`, `bdob_gym.simulation.compiled.free`,
`bdob_gym.simulation.sensors`; kept for one release (a thin re-export, so that external code and pickles
that name ``bdob_gym.fastpath`` keep working). Import from the new path."""

from __future__ import annotations

from bdob_gym.simulation.compiled.free import (
    coarse_physics,
    free_block,
)
from bdob_gym.simulation.compiled.libmujoco import (  # noqa: F401
    _fn,
    _lib,
    _load_lib,
    _vp,
    mj_comPos,
    mj_comVel,
    mj_fullM,
    mj_kinematics,
    mj_makeM,
    mj_rne,
    mj_step,
)
from bdob_gym.simulation.compiled.mj_nominal import (
    MjNominal,
    nominal_terms,
)
from bdob_gym.simulation.mujoco_versions import (
    DISABLE_CONTACT,
)
from bdob_gym.simulation.sensors import (
    NOISE_BLOCK,
)

__all__ = [
    "DISABLE_CONTACT",
    "NOISE_BLOCK",
    "MjNominal",
    "coarse_physics",
    "free_block",
    "mj_comPos",
    "mj_comVel",
    "mj_fullM",
    "mj_kinematics",
    "mj_makeM",
    "mj_rne",
    "mj_step",
    "nominal_terms",
]
