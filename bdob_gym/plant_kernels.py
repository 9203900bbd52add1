"""Compiled per-substep work of the plant (numba): the smooth Coulomb friction at the substep midpoint."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def coulomb_midpoint(qvel, qacc, acc_factor, v_eps, neg_coulomb, applied):  # pragma: no cover - compiled
    """applied = -F_c tanh((q' + acc_factor v_eps q'') / v_eps), in place (acc_factor = h/(2 v_eps) or 0)."""
    for i in range(qvel.shape[0]):
        applied[i] = neg_coulomb[i] * math.tanh(qacc[i] * acc_factor + qvel[i] / v_eps)
