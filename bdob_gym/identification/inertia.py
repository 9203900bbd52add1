"""Physically consistent rigid-body inertial parameters: the pseudo-inertia.

Pinocchio's dynamic parameters of one body (``pinocchio.Inertia.toDynamicParameters``, the order of
``computeJointTorqueRegressor``'s columns) are

    pi = [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]

with I = I_C + m S(c)^T S(c) the rotational inertia about the joint frame's origin (I_C about the centre of
mass c; all in the joint frame). The body is physically consistent (a non-negative mass density can realise
it) if and only if its pseudo-inertia

    J = [[Sigma, h], [h^T, m]],   Sigma = tr(I)/2 * 1 - I,   h = m c

is positive semi-definite (Wensing, Kim & Slotine 2018, "Linear matrix inequalities for physically
consistent inertial parameter identification", IEEE RA-L 3(1)). J > 0 is equivalent to m > 0 and
Sigma_C = Sigma - m c c^T > 0, i.e. I_C positive definite *and* obeying the strict triangle inequalities
I_1 + I_2 > I_3 between its principal moments. J is linear in pi, so J > 0 is a linear matrix inequality
(LMI) on pi: `bdob_gym.identification.regressor` keeps every link inside it with a log-det barrier.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def pseudo_inertia(pi: np.ndarray) -> np.ndarray:
    """The 4 x 4 pseudo-inertia J of the 10 dynamic parameters ``pi`` (Pinocchio's order)."""
    m, h = pi[0], pi[1:4]
    inertia = rotational_inertia(pi)
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = h
    J[3, 3] = m
    return J


def rotational_inertia(pi: np.ndarray) -> np.ndarray:
    """I about the frame origin (3 x 3) from ``pi`` = [m, h, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]."""
    xx, xy, yy, xz, yz, zz = pi[4:10]
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def from_pseudo_inertia(J: np.ndarray) -> np.ndarray:
    """The dynamic parameters of pseudo-inertia ``J`` (`pseudo_inertia` inverted): I = tr(Sigma) 1 - Sigma."""
    sigma = J[:3, :3]
    inertia = np.trace(sigma) * np.eye(3) - sigma
    return np.array(
        [
            J[3, 3],
            J[0, 3],
            J[1, 3],
            J[2, 3],
            inertia[0, 0],
            inertia[0, 1],
            inertia[1, 1],
            inertia[0, 2],
            inertia[1, 2],
            inertia[2, 2],
        ]
    )


def nearest_consistent(pi: np.ndarray, relative_floor: float = 1e-6) -> np.ndarray:
    """``pi`` itself if its pseudo-inertia J has every eigenvalue above ``relative_floor`` times its largest,
    else the parameters of J with its eigenvalues raised to that floor (a point mass or a thin rod has a
    singular J, from which an interior-point method cannot start)."""
    J = pseudo_inertia(pi)
    values, vectors = np.linalg.eigh(J)
    floor = relative_floor * max(float(values.max()), 1e-12)
    if values.min() > floor:
        return np.asarray(pi, dtype=float).copy()
    return from_pseudo_inertia((vectors * np.maximum(values, floor)) @ vectors.T)


@dataclass(frozen=True)
class Consistency:
    """Physical consistency of one body's parameters.

    Attributes:
        mass: kg.
        principal_moments: eigenvalues of the inertia about the centre of mass I_C, ascending, kg m^2.
        triangle_margin: min over permutations of I_1 + I_2 - I_3 (>= 0: the triangle inequalities hold).
        pseudo_inertia_min: the smallest eigenvalue of J (> 0: consistent).
    """

    mass: float
    principal_moments: np.ndarray
    triangle_margin: float
    pseudo_inertia_min: float

    @property
    def ok(self) -> bool:
        """mass > 0, I_C > 0 and the triangle inequalities hold."""
        return bool(self.mass > 0 and self.principal_moments[0] > 0 and self.triangle_margin >= 0)


def inertia_about_com(pi: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(m, c, I_C) of ``pi``: mass (kg), centre of mass (m) and inertia about it (3 x 3, kg m^2)."""
    m = float(pi[0])
    c = np.asarray(pi[1:4]) / m
    I_C = rotational_inertia(pi) - m * (float(c @ c) * np.eye(3) - np.outer(c, c))
    return m, c, 0.5 * (I_C + I_C.T)


def consistency(pi: np.ndarray) -> Consistency:
    """The `Consistency` of ``pi``."""
    m = float(pi[0])
    moments = np.linalg.eigvalsh(inertia_about_com(pi)[2]) if m > 0 else np.full(3, np.nan)
    margin = float(moments[0] + moments[1] - moments[2])  # ascending: the tightest of the three
    return Consistency(
        mass=m,
        principal_moments=moments,
        triangle_margin=margin,
        pseudo_inertia_min=float(np.linalg.eigvalsh(pseudo_inertia(pi)).min()),
    )
