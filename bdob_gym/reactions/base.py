"""The interface of a stop reaction: what the arm does from the moment a detector stops it.

A reaction is built once for a robot with typed parameters (`Reaction.Params`, validated at construction),
then, for each stop, `start` is called once with the sample the stop was decided on and `torque` at every
control step after. Both see only what a real controller has: the step's nominal terms (measured q and q',
nominal M, C q', G and friction) and the detector's latest estimate of the external joint torque (N m per
joint, or None when the detector gives no per-joint estimate). Never ground truth.

The base class clips every command to the robot's torque limits and drops an estimate that is missing,
of the wrong size or not finite (a sensor fault), so that no reaction has to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from bdob_gym.kernels import TrackingLaw
from bdob_gym.nominal import NominalTerms
from bdob_gym.robots.robot import Robot


class TaskHandover(NamedTuple):
    """The tracking controller's state at the stop, for a bumpless transfer to a reaction that keeps an
    integral (`Reaction.take_over`).

    Attributes:
        integral: the controller's own integral of the position error (rad s); a reaction may integrate it
            in place, so that a later resume continues from it.
        t_last: time of the controller's last command (s), None before the first.
        omega_n: the task's closed-loop bandwidth (rad/s).
        zeta: damping ratio of the ``pd_gravity`` law.
        pd_diag: diag M_nom(q_home) when the task law is ``pd_gravity``, None for computed torque.
    """

    integral: np.ndarray
    t_last: float | None
    omega_n: float
    zeta: float
    pd_diag: np.ndarray | None


def check_positive(owner: str, name: str, value: object, *, allow_zero: bool = False) -> None:
    """Raise ``ValueError`` naming ``owner``'s parameter ``name`` unless it is a finite number > 0 (>= 0)."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < 0 or (value == 0 and not allow_zero):
        bound = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{owner}: {name} must be a {bound} finite number, got {value!r}")


def deadband(estimate: np.ndarray, width: float) -> np.ndarray:
    """The part of ``estimate`` beyond +-``width`` (N m) per joint: an estimate's standing offsets (sensor
    offsets of a few N m, model error) must not drive a light joint to its limit."""
    return np.sign(estimate) * np.maximum(np.abs(estimate) - width, 0.0)


def gravity(terms: NominalTerms) -> np.ndarray:
    """Nominal G(q) from ``terms``.

    ``G + Cdq - C q'`` is G when the terms carry G and C q' apart, and still G when a fast path has folded
    gravity into ``Cdq`` (the bias C q' + G, from MuJoCo's inverse dynamics) and zeroed ``G``."""
    return terms.G + terms.Cdq - terms.C @ terms.dq


class Reaction:
    """Base class of the stop reactions (`bdob_gym.reactions`).

    Subclasses set ``name``, nest a frozen ``Params`` dataclass that validates itself in ``__post_init__``
    (its errors name the parameter), extend `start` (call ``super().start``) and implement `_torque`.

    Attributes set by `start`: ``t0`` (s), ``q0``, ``dq0`` (the measured state the stop began from) and
    ``tau_learned`` (N m): the integral torque of the task controller at the stop, ``M(q_0) w^3 int e``, what
    it had learned of the model's error (mostly gravity and friction); zero without a task controller or
    under ``pd_gravity``. Reactions that compensate gravity without an integral of their own add it.
    """

    name: ClassVar[str] = "reaction"
    follows_estimate: ClassVar[bool] = False
    """Whether the law reads the detector's estimate (then a closed loop must run the detector online)."""

    @dataclass(frozen=True)
    class Params:
        pass

    def __init__(self, robot: Robot, params: Params | None = None) -> None:
        if not isinstance(robot, Robot):
            raise ValueError(f"{self.name}: robot must be a Robot, got {robot!r}")
        params = self.Params() if params is None else params
        if not isinstance(params, self.Params):
            raise ValueError(f"{self.name}: params must be a {type(self).__name__}.Params, got {params!r}")
        self.robot, self.params = robot, params
        self.tau_max = np.ascontiguousarray(robot.tau_max, dtype=float)
        self.t0: float | None = None
        self.q0 = np.zeros(robot.dof)
        self.dq0 = np.zeros(robot.dof)

    def take_over(self, task: TaskHandover) -> None:
        """Receive the tracking controller's state at the stop (before `start`); the base class keeps the
        integral's acceleration ``w^3 int e`` for ``tau_learned``. Overrides call ``super().take_over``."""
        if task.pd_diag is None:
            self._learned_accel = task.omega_n**3 * np.array(task.integral, dtype=float)

    def hand_back(self, task: TaskHandover) -> None:
        """Give the tracking controller its state back when the task resumes; the default does nothing."""

    def start(self, t: float, terms: NominalTerms, estimate: np.ndarray | None = None) -> None:
        """Begin the reaction at time ``t`` (s) from the sample the stop was decided on."""
        self.t0 = float(t)
        self.q0, self.dq0 = np.array(terms.q, dtype=float), np.array(terms.dq, dtype=float)
        accel = getattr(self, "_learned_accel", None)
        self.tau_learned = np.zeros(self.robot.dof) if accel is None else terms.M @ accel

    def torque(self, t: float, terms: NominalTerms, estimate: np.ndarray | None = None) -> np.ndarray:
        """Commanded joint torque (N m) at time ``t`` (s), clipped to ``robot.tau_max``."""
        if self.t0 is None:
            raise RuntimeError(f"{self.name}: call start() before torque()")
        tau = self._torque(t, terms, self._usable(estimate))
        return np.clip(tau, -self.tau_max, self.tau_max, out=tau)

    def _torque(self, t: float, terms: NominalTerms, estimate: np.ndarray | None) -> np.ndarray:
        raise NotImplementedError

    def tracking_law(self) -> TrackingLaw | None:
        """This stop as a computed-torque law that compiled steps can run (`bdob_gym.kernels.
        TrackingLaw`), or None (the default: the reaction runs in Python, step by step). A reaction that
        returns one must command exactly that law's torque, and take the clock back in `compiled_to`."""
        return None

    def compiled_to(self, t_last: float) -> None:
        """After compiled steps of `tracking_law`: the time of their last command (s)."""

    def _usable(self, estimate: np.ndarray | None) -> np.ndarray | None:
        if estimate is None:
            return None
        e = np.asarray(estimate, dtype=float)
        if e.shape != (self.robot.dof,) or not math.isfinite(float(e @ e)):
            return None
        return e

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.robot.name!r}, {self.params!r})"
