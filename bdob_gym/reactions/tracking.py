"""Pieces the tracking reactions share: the braking reference and the computed-torque law that follows it.

Braking reference (a controlled stop): on a stop at t_0 with measured speed v_0 the reference velocity is
``q'_ref(t) = v_0 (1 - 3 s^2 + 2 s^3)``, ``s = (t - t_0) / T``, and ``q_ref`` its integral from the
measured q_0, so that the arm reaches standstill with zero acceleration at ``t_0 + T`` and then holds the
position it stopped at (it does not creep back to a planned end point). The path is the straight line
tangent to the task's path at the stop. T is lengthened when the nominal torque for the peak deceleration
``1.5 |v_0| / T`` would exceed the torque limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bdob_gym.kernels import BRAKE, TrackingLaw, brake_sample, computed_torque
from bdob_gym.nominal import NominalTerms
from bdob_gym.reactions.base import Reaction, TaskHandover


def computed_torque_step(
    q_ref, dq_ref, ddq_ref, terms: NominalTerms, integral: np.ndarray, dt_int: float, wn: float, tau_max
) -> np.ndarray:
    """One step of the computed-torque law of `bdob_gym.control` (poles at -wn), clipped to ``tau_max``;
    ``integral`` (the integral of the tracking error) advances by e dt_int in place."""
    tau = np.empty(len(tau_max))
    computed_torque(
        np.asarray(q_ref, dtype=float),
        np.asarray(dq_ref, dtype=float),
        np.asarray(ddq_ref, dtype=float),
        terms.q,
        terms.dq,
        terms.M,
        terms.Cdq,
        terms.G,
        terms.friction,
        integral,
        dt_int,
        wn,
        tau_max,
        tau,
    )
    return tau


@dataclass(frozen=True)
class Brake:
    """Braking reference from (q_0, v_0) at t_0 to standstill at t_0 + T (see the module docstring)."""

    q0: np.ndarray
    v0: np.ndarray
    t0: float
    duration: float

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = len(self.q0)
        q, dq, ddq = np.empty(n), np.empty(n), np.empty(n)
        brake_sample(self.q0, self.v0, self.t0, self.duration, float(t), q, dq, ddq)
        return q, dq, ddq

    def kernel_reference(self) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, bool]:
        """(kind, waypoints, starts, durations, cycle) for the compiled `reference_sample`."""
        return BRAKE, np.array([self.q0, self.v0]), np.array([self.t0]), np.array([self.duration]), False


def braking(t: float, terms: NominalTerms, tau_max: np.ndarray, stop_time_s: float) -> Brake:
    """The braking reference from the measured state in ``terms``, at most ``stop_time_s`` long unless the
    torque limits need longer."""
    v0 = terms.dq.copy()
    T = stop_time_s
    # Peak deceleration of the profile is 1.5 |v0| / T; lengthen T until its nominal torque fits.
    tau_brake = np.abs(terms.M @ (1.5 * v0 / T))
    headroom = np.maximum(tau_max - np.abs(terms.G + terms.Cdq + terms.friction), 1e-6)
    T *= max(1.0, float(np.max(tau_brake / headroom)))
    return Brake(q0=np.array(terms.q, dtype=float), v0=np.array(v0, dtype=float), t0=float(t), duration=T)


class Tracker:
    """The task controller's law applied to a new reference at bandwidth ``omega_n``: computed torque with
    integral action, ``tau = M (q''_ref + 3 w e' + 3 w^2 e + w^3 int e) + C q' + G + tau_f``, or PD plus
    gravity ``diag(M_home) (w^2 e + 2 zeta w e') + G`` when the task ran ``pd_gravity``.

    The integral is the controller's own array (`TaskHandover`), rescaled by ``(w_task / w)^3`` at the
    start so that the integral torque is continuous, and back by `release`."""

    def __init__(self, omega_n: float, integral: np.ndarray, t_last: float | None, task_omega_n: float,
                 zeta: float, pd_diag: np.ndarray | None) -> None:  # fmt: skip
        self.omega_n, self.integral, self.t_last = float(omega_n), integral, t_last
        self.task_omega_n, self.zeta, self.pd_diag = float(task_omega_n), float(zeta), pd_diag
        self.integral *= (self.task_omega_n / self.omega_n) ** 3

    def release(self) -> None:
        self.integral *= (self.omega_n / self.task_omega_n) ** 3

    def torque(self, t: float, terms: NominalTerms, ref: Brake, tau_max: np.ndarray) -> np.ndarray:
        q_ref, dq_ref, ddq_ref = ref.sample(t)
        wn = self.omega_n
        if self.pd_diag is not None:
            e, de = q_ref - terms.q, dq_ref - terms.dq
            return self.pd_diag * (wn * wn * e + 2 * self.zeta * wn * de) + terms.G
        dt_int = 0.0 if self.t_last is None else t - self.t_last
        self.t_last = t
        return computed_torque_step(q_ref, dq_ref, ddq_ref, terms, self.integral, dt_int, wn, tau_max)


class BrakeTracking(Reaction):
    """A stop that tracks the braking reference `Brake` with the task's law (`Tracker`) at the bandwidth
    `omega_n` gives: the shared body of `bdob_gym.reactions.brake_hold` and `bdob_gym.reactions.cat2`.
    Subclasses' ``Params`` have ``stop_time_s``; under computed torque the stop runs compiled
    (`tracking_law`)."""

    def omega_n(self, task_omega_n: float) -> float:
        """The stop's bandwidth (rad/s), given the task's."""
        raise NotImplementedError

    def take_over(self, task: TaskHandover) -> None:
        super().take_over(task)
        wn = self.omega_n(task.omega_n)
        self._tracker = Tracker(wn, task.integral, task.t_last, task.omega_n, task.zeta, task.pd_diag)

    def hand_back(self, task: TaskHandover) -> None:
        self._tracker.release()

    def start(self, t: float, terms: NominalTerms, estimate: np.ndarray | None = None) -> None:
        super().start(t, terms, estimate)
        if not hasattr(self, "_tracker"):  # used on its own, without a task controller
            wn = self.omega_n(30.0)
            self._tracker = Tracker(wn, np.zeros(self.robot.dof), None, wn, 1.0, None)
        self.reference: Brake = braking(t, terms, self.tau_max, self.params.stop_time_s)
        self._kernel_reference = self.reference.kernel_reference()  # once per stop, not per block

    def _torque(self, t: float, terms: NominalTerms, estimate: np.ndarray | None) -> np.ndarray:
        return self._tracker.torque(t, terms, self.reference, self.tau_max)

    def tracking_law(self) -> TrackingLaw | None:
        tracker = self._tracker
        if tracker.pd_diag is not None:
            return None
        return TrackingLaw(*self._kernel_reference, tracker.omega_n, tracker.integral, tracker.t_last)

    def compiled_to(self, t_last: float) -> None:
        self._tracker.t_last = t_last
