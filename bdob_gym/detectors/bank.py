"""Several detectors on one arm sharing one evaluation of the nominal terms per control step."""

from __future__ import annotations

from collections.abc import Sequence

from bdob_gym.detectors.base import Detector, DetectorOutput, validate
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
        self._t_prev = None
        terms = self._terms(t, q, dq, tau, None)
        return {d.name: d.reset(t, q, dq, tau, terms=terms) for d in self.detectors}

    def update(self, t, q, dq, tau, tau_cmd=None) -> dict[str, DetectorOutput]:
        """One control step of every detector; each still validates and fails safe on its own."""
        terms = self._terms(t, q, dq, tau, tau_cmd)
        return {d.name: d.update(t, q, dq, tau, tau_cmd, terms=terms) for d in self.detectors}

    def _terms(self, t, q, dq, tau, tau_cmd):
        if not self._needs_terms:
            return None
        if validate(self.detectors[0].robot.dof, t, self._t_prev, q=q, dq=dq, tau=tau, tau_cmd=tau_cmd):
            return None  # each detector reports the fault itself
        self._t_prev = float(t)
        return self.nominal.terms(q, dq)
