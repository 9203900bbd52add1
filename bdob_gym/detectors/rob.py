"""ROB: the generalized-momentum residual observer (De Luca & Mattone, ICRA 2005; Haddadin et al.,
T-RO 2017, eq. 19; Jung et al. 2014, eqs. 5-7).

    r(t) = K_R ( p(t) - p(0) - int_0^t ( tau + C(q, q')^T q' - G(q) - tau_f(q') + r ) ds ),   p = M(q) q'
    =>  r = K_R / (s + K_R) (tau_ext + tau_err)          per joint, K_R diagonal

No joint acceleration is needed; C is Pinocchio's Coriolis matrix (``computeCoriolisMatrix``). Discrete
form (forward Euler on r, exact zero-order hold on tau, Adams-Moulton on the state terms; see
`bdob_gym.detectors.residual`): r_k = a r_{k-1} + (1 - a) u_k / dt with a = exp(-K_R dt) (default, the
zero-order-hold equivalent: a constant tau_ext gives exactly 1 - exp(-K_R t) at the samples) or
a = 1 - K_R dt (forward Euler, the classic form, stable for K_R dt < 1).

Default K_R = 50 1/s: a 20 ms time constant (63 % of a step in 20 ms, 95 % in 60 ms), with sensor noise
above 8 Hz attenuated; K_R dt = 0.05 at 1 kHz, far from the explicit limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bdob_gym.detectors import checks, kernels
from bdob_gym.detectors.base import Detector, Recording
from bdob_gym.detectors.filters import LowPass1, LowPassParams
from bdob_gym.detectors.residual import Increment, slice_terms
from bdob_gym.nominal import NominalTerms, TermsBatch


@dataclass(frozen=True)
class RobParams(LowPassParams):
    """``gain``: K_R, 1/s (scalar or one per joint); ``dt_max``, ``discretisation``: see `LowPassParams`
    (``"euler"`` is De Luca's form)."""


class ROB(Detector):
    """Generalized-momentum residual observer with the nominal M, C, G and friction."""

    name = "rob"
    Params = RobParams

    def _setup(self) -> None:
        gain = checks.per_joint("gain", self.params.gain, self.robot.dof)
        self.filter = LowPass1(gain, self.params.discretisation)
        self.increment = Increment("momentum", np.zeros(self.robot.dof))

    @property
    def warmup_s(self) -> float:
        """3 / K_R: the residual restarts in steady state (q'' = 0), 95 % settled after three time
        constants."""
        return 3.0 / float(np.min(self.filter.gain))

    def _init(self, t, q, dq, tau, terms: NominalTerms) -> np.ndarray:
        self.increment.init(dq, terms)
        self.state = self.increment.packed(self.filter, self.increment.steady(dq, tau, terms))
        return self.state[kernels.Y].copy()

    def _step(self, t, dt, q, dq, tau, tau_cmd, terms: NominalTerms) -> np.ndarray:
        self.increment.step_packed(self.state, dt, dq, tau, terms)
        return self.state[kernels.Y].copy()

    def _run(self, rec: Recording, terms: TermsBatch, start: int, stop: int) -> np.ndarray:
        dt = float(rec.t[start + 1] - rec.t[start])
        segment = slice_terms(terms, start, stop)
        u = self.increment.run(rec.dq[start:stop], rec.tau[start:stop], segment, dt)
        out = np.empty((stop - start, self.robot.dof))
        out[0] = self.increment.steady(
            rec.dq[start], rec.tau[start], terms.at(start, rec.q[start], rec.dq[start])
        )
        out[1:] = self.filter.run(u / dt, dt, out[0])
        return out
