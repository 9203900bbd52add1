"""DOB: Ohnishi's per-joint disturbance observer with a constant nominal inertia (Ohnishi, Shibata &
Murakami, IEEE/ASME T-Mech 1996; Jung et al. 2014, eqs. 1-4), in this project's sign convention:

    d_i = K_D / (s + K_D) ( M_i s q'_i - tau_i )
        = K_D / (s + K_D) ( tau_ext,i - (C q')_i - G_i - coupling_i - tau_f,i )

M_i is the diagonal of the nominal M(q_home), constant. There is no gravity, Coriolis or coupling
compensation (as in the paper), so these terms appear in the signal: it is the model-free reference.
Pseudo-differentiation without differentiating: d = K_D (M_i q' - int (tau + d) dt), discretised like
ROB (`bdob_gym.detectors.residual`, `bdob_gym.detectors.filters.LowPass1`).

Default K_D = 50 1/s, the same bandwidth as ROB so that the two differ only by the model they use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bdob_gym.detectors import checks, kernels
from bdob_gym.detectors.base import Detector, Recording
from bdob_gym.detectors.filters import LowPass1, LowPassParams, _positive
from bdob_gym.detectors.residual import Increment
from bdob_gym.nominal import TermsBatch


@dataclass(frozen=True)
class DobParams(LowPassParams):
    """``gain``: K_D, 1/s; ``inertia``: M_i per joint, kg m^2 (None: diag M_nom(q_home));
    ``dt_max``, ``discretisation``: see `LowPassParams`."""

    inertia: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.inertia is not None:
            _positive("inertia", self.inertia)
        super().__post_init__()


def diagonal_inertia(detector: Detector, inertia) -> np.ndarray:
    """M_i: the given values, or the diagonal of the nominal M(q_home)."""
    n = detector.robot.dof
    if inertia is None:
        return np.diag(detector.nominal.mass_matrix(detector.robot.home)).copy()
    value = checks.positive("inertia", inertia)
    if value.shape != (n,):
        raise ValueError(f"inertia has shape {value.shape}, expected ({n},)")
    return value


class DOB(Detector):
    """Per-joint disturbance observer, model-free."""

    name = "dob"
    Params = DobParams
    needs_terms = False

    def _setup(self) -> None:
        n = self.robot.dof
        self.filter = LowPass1(checks.per_joint("gain", self.params.gain, n), self.params.discretisation)
        self.increment = Increment("dob", diagonal_inertia(self, self.params.inertia))

    @property
    def warmup_s(self) -> float:
        """3 / K_D: the low-pass restarts in steady state, 95 % settled after three time constants."""
        return 3.0 / float(np.min(self.filter.gain))

    def _init(self, t, q, dq, tau, terms) -> np.ndarray:
        self.increment.init(dq, None)
        self.state = self.increment.packed(self.filter, self.increment.steady(dq, tau, None))
        return self.state[kernels.Y].copy()

    def _step(self, t, dt, q, dq, tau, tau_cmd, terms) -> np.ndarray:
        self.increment.step_packed(self.state, dt, dq, tau, None)
        return self.state[kernels.Y].copy()

    def _run(self, rec: Recording, terms: TermsBatch | None, start: int, stop: int) -> np.ndarray:
        dt = float(rec.t[start + 1] - rec.t[start])
        u = self.increment.run(rec.dq[start:stop], rec.tau[start:stop], None, dt)
        out = np.empty((stop - start, self.robot.dof))
        out[0] = self.increment.steady(rec.dq[start], rec.tau[start], None)
        out[1:] = self.filter.run(u / dt, dt, out[0])
        return out
