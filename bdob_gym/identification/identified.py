"""The result of an identification: per-link inertial parameters, joint terms, held-out report, and the
model and MJCF file they make (`bdob_gym.identification.regressor.identify` fills it)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from bdob_gym.identification import inertia as inertia_mod
from bdob_gym.nominal import NominalModel
from bdob_gym.robots.robot import Robot


@dataclass(frozen=True)
class LinkParameters:
    """One moving link's inertial parameters in its joint's frame (= the MJCF body frame of the catalogue
    arms; `bdob_gym.identification.mjcf_write` transforms where they differ).

    Attributes:
        joint: the joint that moves the link.
        mass: kg.
        com: centre of mass, m.
        inertia_com: rotational inertia about the centre of mass, kg m^2 (3 x 3).
    """

    joint: str
    mass: float
    com: np.ndarray
    inertia_com: np.ndarray

    @classmethod
    def from_dynamic_parameters(cls, joint: str, pi: np.ndarray) -> LinkParameters:
        m, c, I_C = inertia_mod.inertia_about_com(np.asarray(pi, dtype=float))
        return cls(joint=joint, mass=m, com=c, inertia_com=I_C)

    def dynamic_parameters(self) -> np.ndarray:
        """Pinocchio's 10 (see the module docstring)."""
        c, m = self.com, self.mass
        about_origin = self.inertia_com + m * (float(c @ c) * np.eye(3) - np.outer(c, c))
        (xx, xy, xz), (_, yy, yz), (_, _, zz) = about_origin
        return np.array([m, *(m * c), xx, xy, yy, xz, yz, zz])

    def consistency(self) -> inertia_mod.Consistency:
        return inertia_mod.consistency(self.dynamic_parameters())


@dataclass(frozen=True)
class HoldoutReport:
    """Torque prediction error on the held-out rows, N m.

    Attributes:
        rows: held-out rows (all of them, not subsampled).
        seconds: their time, s.
        rms_nominal: RMS per joint of tau_meas minus the nominal model's torque.
        rms_identified: the same for the identified model (offsets included).
    """

    rows: int
    seconds: float
    rms_nominal: tuple[float, ...]
    rms_identified: tuple[float, ...]

    @property
    def ratio(self) -> float:
        """RMS over all joints of the identified model's error over the nominal model's."""
        nominal = math.sqrt(sum(v * v for v in self.rms_nominal))
        return math.sqrt(sum(v * v for v in self.rms_identified)) / nominal if nominal else math.nan


@dataclass(frozen=True)
class Identified:
    """The result of `identify`: parameters of the arm as its logs show it.

    Attributes:
        robot: the arm identified (its catalogue entry gives the kinematics and the starting point).
        parameters: x, ordered as `parameter_names` (14 n).
        holdout: prediction error on the held-out rows.
        training_rows: samples the fit used (at most ``max_samples``, drawn from the training blocks).
        training_seconds: time of the training blocks, s.
        sigma: per joint residual RMS of the first, unconstrained fit (the weights' noise level), N m.
        prior_weight: lambda of the prior.
        fitted: which groups were fitted (``inertia`` always; ``armature``, ``friction``, ``offset``); the
            others stay at the nominal values (offsets at 0).
        training_rms: per joint RMS of the identified model's error on the training rows, N m.
        newton_steps: Newton steps the interior-point solver took.
    """

    robot: Robot
    parameters: np.ndarray
    holdout: HoldoutReport
    training_rows: int
    training_seconds: float
    sigma: tuple[float, ...]
    prior_weight: float
    fitted: tuple[str, ...]
    training_rms: tuple[float, ...]
    newton_steps: int

    @property
    def _n(self) -> int:
        return self.robot.dof

    @property
    def links(self) -> tuple[LinkParameters, ...]:
        """Per joint, the parameters of the link it moves."""
        return tuple(
            LinkParameters.from_dynamic_parameters(name, self.parameters[10 * i : 10 * i + 10])
            for i, name in enumerate(self.robot.joint_names)
        )

    def _group(self, k: int) -> np.ndarray:
        n = self._n
        return self.parameters[10 * n + k * n : 10 * n + (k + 1) * n].copy()

    @property
    def armature(self) -> np.ndarray:
        """Rotor inertia per joint, kg m^2."""
        return self._group(0)

    @property
    def damping(self) -> np.ndarray:
        """Viscous friction D per joint, N m s/rad."""
        return self._group(1)

    @property
    def coulomb(self) -> np.ndarray:
        """Coulomb friction F_c per joint (of F_c tanh(q' / v_eps)), N m."""
        return self._group(2)

    @property
    def offset(self) -> np.ndarray:
        """Constant torque-sensor offset per joint, N m (a property of the sensor, not of the arm: it is not
        written into the MJCF)."""
        return self._group(3)

    def robot_with_joints(self) -> Robot:
        """``robot`` with the identified armature, damping and Coulomb friction (same MJCF)."""
        return replace(self.robot, armature=self.armature, damping=self.damping, frictionloss=self.coulomb)

    @cached_property
    def _model(self) -> NominalModel:
        return self.nominal_model()

    def nominal_model(self) -> NominalModel:
        """A new `NominalModel` with the identified link inertias, armature and friction (offsets
        excluded)."""
        import pinocchio as pin

        model = NominalModel(self.robot_with_joints())
        for i in range(self._n):
            pi = self.parameters[10 * i : 10 * i + 10]
            model.model.inertias[i + 1] = pin.Inertia.FromDynamicParameters(np.asarray(pi, dtype=float))
        model.data = model.model.createData()
        return model

    def predict(
        self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, *, include_offset: bool = True
    ) -> np.ndarray:
        """The identified torque M q'' + C q' + G + tau_f (+ o with ``include_offset``) at (q, q', q''),
        N m: one sample (n,) or rows (T x n) in, the same shape out."""
        single = np.ndim(q) == 1
        q, dq, ddq = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, dq, ddq))
        model = self._model
        tau = np.array([model.inverse_dynamics(*row) for row in zip(q, dq, ddq, strict=True)])
        if include_offset:
            tau = tau + self.offset
        return tau[0] if single else tau

    def write_mjcf(self, path: str | Path) -> Path:
        """Write the robot's MJCF with the identified link inertials and joint armature, damping and
        frictionloss (`bdob_gym.identification.mjcf_write.write_identified_mjcf`); returns the path."""
        from bdob_gym.identification.mjcf_write import write_identified_mjcf

        return write_identified_mjcf(
            self.robot,
            path,
            links=self.links,
            armature=self.armature,
            damping=self.damping,
            frictionloss=self.coulomb,
        )

    def to_text(self) -> str:
        """Small tables for a reader: the held-out report and the identified parameters."""
        h = self.holdout
        lines = [
            f"identified {self.robot.name}: {self.training_rows} training samples from "
            f"{self.training_seconds:.2f} s; held out {h.rows} rows, {h.seconds:.2f} s; fitted "
            f"{', '.join(self.fitted)}",
            f"held-out torque RMS, identified / nominal (all joints): {h.ratio:.3g}",
            "",
            f"{'joint':<22} {'RMS nominal':>12} {'RMS ident.':>12} {'armature':>10} {'damping':>10} "
            f"{'coulomb':>10} {'offset':>10} {'mass':>9}",
            f"{'':<22} {'N m':>12} {'N m':>12} {'kg m^2':>10} {'N m s/rad':>10} {'N m':>10} {'N m':>10} "
            f"{'kg':>9}",
        ]
        for j, link in enumerate(self.links):
            lines.append(
                f"{link.joint:<22} {h.rms_nominal[j]:>12.4g} {h.rms_identified[j]:>12.4g} "
                f"{self.armature[j]:>10.4g} {self.damping[j]:>10.4g} {self.coulomb[j]:>10.4g} "
                f"{self.offset[j]:>10.4g} {link.mass:>9.4g}"
            )
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able summary (NaN as None): per-link and per-joint parameters and the held-out report."""

        def clean(values: Sequence[float]) -> list[float | None]:
            return [float(v) if math.isfinite(v) else None for v in values]

        return {
            "robot": self.robot.name,
            "links": [
                {
                    "joint": link.joint,
                    "mass": link.mass,
                    "com": link.com.tolist(),
                    "inertia_com": link.inertia_com.tolist(),
                }
                for link in self.links
            ],
            "armature": self.armature.tolist(),
            "damping": self.damping.tolist(),
            "coulomb": self.coulomb.tolist(),
            "offset": self.offset.tolist(),
            "holdout": {
                "rows": self.holdout.rows,
                "seconds": self.holdout.seconds,
                "rms_nominal": clean(self.holdout.rms_nominal),
                "rms_identified": clean(self.holdout.rms_identified),
                "ratio": clean([self.holdout.ratio])[0],
            },
            "training_rows": self.training_rows,
            "training_seconds": self.training_seconds,
            "sigma": list(self.sigma),
            "prior_weight": self.prior_weight,
            "fitted": list(self.fitted),
        }
