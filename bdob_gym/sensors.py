"""Moved to `bdob_gym.simulation.sensors`; kept for one release (a thin re-export, so that external code
and pickles that name ``bdob_gym.sensors`` keep working). Import from the new path."""

from __future__ import annotations

from bdob_gym.simulation.sensors import (  # noqa: F401
    CHANNELS,
    FAULT_KINDS,
    FAULTY_RARE_RATE_PER_S,
    MOTOR_ENCODER_COUNTS,
    NOISE_BLOCK,
    PRESETS,
    Fault,
    FaultSpec,
    Sensors,
    SensorSpec,
    _add_settled_drift,
    _is_vector,
    _measure,
    _nonneg,
    _quantise,
    preset,
    resolve,
)

__all__ = [
    "CHANNELS",
    "FAULTY_RARE_RATE_PER_S",
    "FAULT_KINDS",
    "MOTOR_ENCODER_COUNTS",
    "NOISE_BLOCK",
    "PRESETS",
    "Fault",
    "FaultSpec",
    "SensorSpec",
    "Sensors",
    "preset",
    "resolve",
]
