"""The learned detectors behind the `Detector` interface: ``learned_cnn`` (supervised) and ``learned_ae``
(trained on collision-free motion only).

Both compute the ROB momentum residual with the nominal model (`bdob_gym.detectors.rob`), turn it and the
signals into per-joint features (`bdob_gym.learn.features`) and run a trained model on them
(`bdob_gym.learn.models`). Inference is numpy and numba: torch is needed only to train
(`bdob_gym.learn.train`). The model's weights come from ``params.model`` (a file written by
``bdob-gym fit``) or, by default, from the package (see docs/learned.md for how they were trained).

The fail-safe, the time line and the calibration are the base class's: a bad sample stops the arm and the
estimator (residual, trend and model history) restarts in steady state from the next valid one. A model was
trained at a 1 kHz control rate; its window is counted in samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bdob_gym.detectors import checks
from bdob_gym.detectors.base import Detector, Recording
from bdob_gym.detectors.rob import ROB, RobParams
from bdob_gym.learn import features, models
from bdob_gym.nominal import NominalTerms, TermsBatch


@dataclass(frozen=True)
class LearnedParams:
    """``model``: a model file written by ``bdob-gym fit`` (None: the weights shipped in the package);
    ``dt_max``: largest control step, s."""

    model: str | None = None
    dt_max: float = 5e-3

    def __post_init__(self) -> None:
        if self.model is not None:
            if not isinstance(self.model, (str, Path)):
                raise ValueError(f"model must be a path to a model file or None, got {self.model!r}")
            if not Path(self.model).is_file():
                raise ValueError(f"model {str(self.model)!r} is not a file (write one with bdob-gym fit)")
        checks.scalar("dt_max", self.dt_max)


class LearnedDetector(Detector):
    """Shared part: the residual, the features and the model's history; subclasses run the model."""

    Params = LearnedParams
    units = "1"
    kind: str

    def _setup(self) -> None:
        path = models.shipped_path(self.kind) if self.params.model is None else Path(self.params.model)
        if self.params.model is None and not path.is_file():
            raise ValueError(
                f"{self.kind}: no weights at {path}; train them with bdob-gym fit {self.kind} "
                "(docs/learned.md)"
            )
        try:
            model = models.load(path)
        except ValueError as exc:
            raise ValueError(f"model {exc}") from None
        if model.kind != self.kind:
            raise ValueError(f"model {str(path)!r} holds a {model.kind} model, not {self.kind}")
        self.model = model
        self._rob = ROB(
            self.robot, RobParams(gain=model.rob_gain, dt_max=self.params.dt_max), nominal=self.nominal
        )
        self._inv_torque, self._inv_speed = features.scales(self.robot.tau_max, self.robot.dq_max)
        self._mean = np.ascontiguousarray(model.mean, dtype=float)
        self._inv_std = model.inv_std
        n = self.robot.dof
        self._slow = np.zeros(n)
        self._x = np.zeros((n, features.N_FEATURES))
        self._tick = np.zeros(1, dtype=np.int64)
        self._setup_model()

    def _setup_model(self) -> None:
        """Lay out the weights and the history buffers (called once per restart)."""

    @property
    def warmup_s(self) -> float:
        """The residual's settling (3 / K_R) plus the model's window at the training rate."""
        return self._rob.warmup_s + self.model.history * self.model.dt

    # -- features -------------------------------------------------------------------------------------------
    def _features_now(self, r, dt, dq, tau, tau_cmd, terms: NominalTerms) -> np.ndarray:
        cmd = tau if tau_cmd is None else tau_cmd
        features.online(
            r, self._slow, tau, cmd, terms.G, terms.Cdq, terms.friction, dq, dt,
            self._inv_torque, self._inv_speed, self._mean, self._inv_std, self._x,
        )  # fmt: skip
        return self._x

    def segment_features(self, rec: Recording, terms: TermsBatch, start: int, stop: int) -> np.ndarray:
        """Standardised features (stop - start, n, F) of a valid, uniformly sampled segment of ``rec``."""
        r = self._rob._run(rec, terms, start, stop)
        return self.features_of(r, rec, terms, start, stop)

    def features_of(
        self, r: np.ndarray, rec: Recording, terms: TermsBatch, start: int, stop: int
    ) -> np.ndarray:
        """As `segment_features`, with the segment's ROB residual ``r`` given."""
        dt = float(rec.t[start + 1] - rec.t[start]) if stop - start > 1 else self.model.dt
        s = slice(start, stop)
        raw = features.offline(
            r, rec.tau[s], None if rec.tau_cmd is None else rec.tau_cmd[s], terms.G[s], terms.Cdq[s],
            terms.friction[s], rec.dq[s], dt, self._inv_torque, self._inv_speed,
        )  # fmt: skip
        return features.standardise(raw, self._mean, self._inv_std)

    # -- the estimator --------------------------------------------------------------------------------------
    def _init(self, t, q, dq, tau, terms: NominalTerms) -> np.ndarray:
        r = self._rob._init(t, q, dq, tau, terms)
        self._tick[0] = 0
        return self._model_step(self._features_now(r, 0.0, dq, tau, None, terms), fill=True)

    def _step(self, t, dt, q, dq, tau, tau_cmd, terms: NominalTerms) -> np.ndarray:
        r = self._rob._step(t, dt, q, dq, tau, tau_cmd, terms)
        return self._model_step(self._features_now(r, dt, dq, tau, tau_cmd, terms), fill=False)

    def _run(self, rec: Recording, terms: TermsBatch, start: int, stop: int) -> np.ndarray:
        return self._model_run(self.segment_features(rec, terms, start, stop))

    def _model_step(self, x: np.ndarray, fill: bool) -> np.ndarray:
        raise NotImplementedError

    def _model_run(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class LearnedCNN(LearnedDetector):
    """Supervised per-joint dilated CNN (Heo et al., RA-L 2019; MAD-CNN, 2023); one channel: the arm's
    score softplus(max_i z_i) = -log(1 - p), p the collision probability (`bdob_gym.learn.models`)."""

    name = "learned_cnn"
    kind = "learned_cnn"

    @property
    def channels(self) -> int:
        return 1

    def _setup_model(self) -> None:
        self._packed = models.CnnPacked.of(self.model)
        R = models.ring_size(self.model.history)
        self._ring = np.zeros((len(self.model.config.dilations) + 1, R, self.robot.dof, self._packed.width))
        self._out = np.zeros(1)

    def _model_step(self, x: np.ndarray, fill: bool) -> np.ndarray:
        p = self._packed
        z = models.cnn_step(
            x, self._ring, self._tick, fill, p.w, p.b, p.c_in, p.dilations, p.head_w, p.head_b
        )
        self._out[0] = max(z, 0.0) + math.log1p(math.exp(-abs(z)))
        return self._out.copy()

    def _model_run(self, x: np.ndarray) -> np.ndarray:
        return models.cnn_score(self.model, x)


class LearnedAE(LearnedDetector):
    """Per-joint autoencoder trained on collision-free motion only (Park et al., IEEE/ASME T-Mech 2022);
    one channel per joint: the RMS reconstruction error of the joint's window."""

    name = "learned_ae"
    kind = "learned_ae"

    def _setup_model(self) -> None:
        config, a = self.model.config, self.model.arrays
        R = models.ring_size(self.model.history)
        self._ring = np.zeros((R, self.robot.dof, features.N_FEATURES))
        self._inputs = np.asarray(config.inputs, dtype=np.int64)
        self._weights = tuple(
            np.ascontiguousarray(a[name])
            for name in ("enc1_w", "enc1_b", "enc2_w", "enc2_b", "dec1_w", "dec1_b", "dec2_w", "dec2_b")
        )
        self._out = np.zeros(self.robot.dof)

    def _model_step(self, x: np.ndarray, fill: bool) -> np.ndarray:
        config = self.model.config
        models.ae_step(
            x,
            self._ring,
            self._tick,
            fill,
            self._inputs,
            config.window,
            config.stride,
            *self._weights,
            self._out,
        )
        return self._out.copy()

    def _model_run(self, x: np.ndarray) -> np.ndarray:
        return models.ae_score(self.model, x)
