"""The human body model of ISO/TS 15066:2016, Annex A (values as published in public sources;
docs/body_model.md): per body region the effective spring constant k, the effective mass m_H, the quasi-static
force limit and the factor of the transient limit.

Two-body impact model (ISO/TS 15066 A.3): for a free impact of the robot's effective mass m_R on the body
part at relative speed v, with reduced mass mu = (1/m_H + 1/m_R)^-1,

    F_peak = v sqrt(mu k),    contact duration ~ pi sqrt(mu / k),    v_max = F_limit / sqrt(mu k).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class BodyRegion:
    """One body region.

    Attributes:
        name: region name.
        stiffness: effective spring constant k, N/m.
        mass: effective mass m_H, kg.
        quasi_static_limit: permissible quasi-static force, N.
        transient_factor: transient limit = factor x quasi-static limit; 0 where transient contact is not
            permitted (skull, face).
        radius: radius of the sphere that stands for the region in the simulation, m.
    """

    name: str
    stiffness: float
    mass: float
    quasi_static_limit: float
    transient_factor: float
    radius: float

    @property
    def transient_limit(self) -> float:
        """Permissible transient force, N (the quasi-static limit where transient contact is not
        permitted, so that any contact above it counts as a violation)."""
        return self.quasi_static_limit * (self.transient_factor or 1.0)

    def limit(self, transient: bool) -> float:
        return self.transient_limit if transient else self.quasi_static_limit


_N_PER_MM = 1000.0
REGIONS: dict[str, BodyRegion] = {
    r.name: r
    for r in (
        BodyRegion("skull", 150 * _N_PER_MM, 4.4, 130.0, 0.0, 0.09),
        BodyRegion("face", 75 * _N_PER_MM, 4.4, 65.0, 0.0, 0.08),
        BodyRegion("neck", 50 * _N_PER_MM, 1.2, 150.0, 2.0, 0.05),
        BodyRegion("back", 35 * _N_PER_MM, 40.0, 210.0, 2.0, 0.15),
        BodyRegion("chest", 25 * _N_PER_MM, 40.0, 140.0, 2.0, 0.15),
        BodyRegion("abdomen", 10 * _N_PER_MM, 40.0, 110.0, 2.0, 0.15),
        BodyRegion("pelvis", 25 * _N_PER_MM, 40.0, 180.0, 2.0, 0.15),
        BodyRegion("upper_arm", 30 * _N_PER_MM, 3.0, 150.0, 2.0, 0.05),
        BodyRegion("lower_arm", 40 * _N_PER_MM, 2.0, 160.0, 2.0, 0.04),
        BodyRegion("hand", 75 * _N_PER_MM, 0.6, 140.0, 2.0, 0.04),
        BodyRegion("thigh", 50 * _N_PER_MM, 75.0, 220.0, 2.0, 0.08),
        BodyRegion("lower_leg", 60 * _N_PER_MM, 75.0, 130.0, 2.0, 0.06),
    )
}


def region(name: str) -> BodyRegion:
    """The body region called ``name`` (see `REGIONS`)."""
    if name not in REGIONS:
        raise ValueError(f"unknown body region {name!r}; known: {', '.join(REGIONS)}")
    return REGIONS[name]


def reduced_mass(m_human: float, m_robot: float) -> float:
    """mu = (1/m_H + 1/m_R)^-1, kg."""
    return 1.0 / (1.0 / m_human + 1.0 / m_robot)


def two_body_peak_force(speed: float, mu: float, stiffness: float) -> float:
    """F = v sqrt(mu k), N (speed in m/s)."""
    return speed * math.sqrt(mu * stiffness)


def two_body_duration(mu: float, stiffness: float) -> float:
    """Half period of the contact spring, pi sqrt(mu / k), s."""
    return math.pi * math.sqrt(mu / stiffness)
