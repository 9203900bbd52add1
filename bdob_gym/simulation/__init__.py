"""The simulated world: one arm in closed loop with its true plant, imperfect sensors and model error.

- `loop`: `ArmSimulation`, plant -> sensors -> nominal terms -> controller (+ stop) -> plant, per control
  step or in compiled blocks;
- `plant`: the true plant (MuJoCo with the model-error parameters, the smooth Coulomb law, contact labels);
- `sensors`: the joint sensors (noise, quantisation, faults) and their presets;
- `model_error`: the model error between catalogue and true plant;
- `mujoco_versions`: what differs between the MuJoCo releases the package runs on;
- `compiled`: whole control steps in numba calling libmujoco (free motion, contact events, the MuJoCo copy
  of the nominal model).

The per-step and per-episode ground-truth types (`Signals`, `Truth`, `Recording`, `Contact`, `Episode`)
live below the simulation, in `bdob_gym.truth`, so that detectors and scoring load without it; they are
re-exported here.
"""

from __future__ import annotations

from bdob_gym.simulation.loop import CONTROLLER_MODELS, PHYSICS, ArmSimulation, Sample
from bdob_gym.simulation.model_error import ModelError, ModelErrorSpec
from bdob_gym.simulation.plant import Plant
from bdob_gym.simulation.sensors import Fault, FaultSpec, Sensors, SensorSpec
from bdob_gym.truth import Signals, Truth

__all__ = [
    "CONTROLLER_MODELS",
    "PHYSICS",
    "ArmSimulation",
    "Fault",
    "FaultSpec",
    "ModelError",
    "ModelErrorSpec",
    "Plant",
    "Sample",
    "SensorSpec",
    "Sensors",
    "Signals",
    "Truth",
]
