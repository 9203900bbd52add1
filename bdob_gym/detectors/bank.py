"""Several detectors on one arm sharing one evaluation of the nominal terms per control step."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from bdob_gym.detectors.base import Detector, DetectorOutput, behind, fast_valid, validate
from bdob_gym.nominal import NominalModel


class DetectorBank:
    """Run ``detectors`` (all of the same robot) on the same samples; M, C, G, ... are computed once."""

    def __init__(self, detectors: Sequence[Detector], nominal: NominalModel | None = None) -> None:
        if not detectors:
            raise ValueError("detectors is empty")
        robot = detectors[0].robot
        if any(d.robot.joint_names != robot.joint_names for d in detectors):
            raise ValueError("all detectors of a bank must belong to the same robot")
        self.detectors = list(detectors)
        self.nominal = nominal if nominal is not None else detectors[0].nominal
        self._needs_terms = any(d.needs_terms for d in detectors)
        self._t_prev: float | None = None

    def reset(self, t, q, dq, tau) -> dict[str, DetectorOutput]:
        """Start every detector with the first sample."""
        self._t_prev = None
        for d in self.detectors:
            d._fresh()
        return self.update(t, q, dq, tau)

    def update(self, t, q, dq, tau, tau_cmd=None) -> dict[str, DetectorOutput]:
        """One control step of every detector: the sample is validated once and M, C, G computed once."""
        try:
            dof = self.detectors[0].robot.dof
            if fast_valid(dof, t, self._t_prev, q, dq, tau, tau_cmd):
                fault = None
            else:
                fault = validate(dof, t, self._t_prev, q=q, dq=dq, tau=tau, tau_cmd=tau_cmd)
            if fault is None:
                q, dq, tau = (np.asarray(v, dtype=float) for v in (q, dq, tau))
                tau_cmd = None if tau_cmd is None else np.asarray(tau_cmd, dtype=float)
                terms = self.nominal.terms(q, dq) if self._needs_terms else None
                self._t_prev = t = float(t)
                return {d.name: d.advance(t, q, dq, tau, tau_cmd, terms) for d in self.detectors}
            if behind(t, self._t_prev, min(d._dt_max for d in self.detectors)):
                self._t_prev = None  # the time line restarts, as `Detector.update`
        except Exception as exc:  # fail safe, as Detector.update
            fault = f"{type(exc).__name__}: {exc}"
        return {d.name: d.fail(fault) for d in self.detectors}
