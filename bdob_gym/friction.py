"""The smooth Coulomb friction law, F_c tanh(q' / v_eps), shared by the plant (`bdob_gym.simulation.plant`
and the compiled steps, `bdob_gym.simulation.compiled`) and the nominal model (`bdob_gym.nominal`), in its
three forms: the numpy form (`coulomb_friction`), the nominal friction of one joint in compiled code
(`friction_torque`: D q' + F_c tanh(q'/v_eps)) and the plant's law at a step's midpoint speed
(`coulomb_midpoint`). Below both: it imports nothing of bdob_gym."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

COULOMB_VELOCITY = 0.05
"""v_eps (rad/s) of the smooth Coulomb friction F_c tanh(q' / v_eps), shared by plant and nominal model.

0.05 rad/s (about 3 deg/s) is the width of the Stribeck zone of identified harmonic-drive friction models;
it is also resolved by 1 kHz samples, so that a momentum observer with the exact model stays below
1e-6 N m (a narrower zone puts its curvature beyond what 1 ms samples can integrate)."""


def coulomb_friction(coulomb: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Smooth Coulomb friction torque F_c tanh(q' / v_eps), N m."""
    return coulomb * np.tanh(dq / COULOMB_VELOCITY)


@njit(cache=True, inline="always")
def friction_torque(damping, coulomb, dq, v_eps):  # pragma: no cover - compiled
    """One joint's nominal friction D q' + F_c tanh(q'/v_eps), N m (scalars)."""
    return damping * dq + coulomb * math.tanh(dq / v_eps)


@njit(cache=True)
def coulomb_midpoint(qvel, qacc, acc_factor, v_eps, neg_coulomb, applied):  # pragma: no cover - compiled
    """applied = -F_c tanh((q' + acc_factor v_eps q'') / v_eps), in place (acc_factor = h/(2 v_eps) or 0)."""
    for i in range(qvel.shape[0]):
        applied[i] = neg_coulomb[i] * math.tanh(qacc[i] * acc_factor + qvel[i] / v_eps)


__all__ = ["COULOMB_VELOCITY", "coulomb_friction", "coulomb_midpoint", "friction_torque"]
