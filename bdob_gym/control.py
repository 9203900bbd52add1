"""Joint-space reference trajectories and a tracking controller that knows only the nominal model, which
hands over to a stop reaction (`bdob_gym.reactions`) when stopped.

Controller (computed torque on the nominal model with integral action, Siciliano et al., Robotics,
sections 8.5.2 and 8.6):

    tau = M_nom(q) (q''_ref + K_d e' + K_p e + K_i int e dt) + C_nom(q, q') q' + G_nom(q) + tau_f,nom(q')

with e = q_ref - q and the gains placing the three poles of the nominal error dynamics at -w_n
(K_d = 3 w_n, K_p = 3 w_n^2, K_i = w_n^3), so that the friction and gravity the model lacks leave no
steady error. ``mode="pd_gravity"`` is the simplest industrial law instead, PD plus nominal gravity,
``tau = diag(M_nom(q_home)) (w_n^2 e + 2 zeta w_n e') + G_nom(q)``.

Stop: `Controller.stop` starts the reaction (default ``brake_hold``: brake to standstill within
``stop_time_s`` under the torque limits, then hold at the stiff bandwidth ``stop_omega_n``); while stopped,
`Controller.torque` is the reaction's torque. Reactions that keep an integral take the task controller's
over at the stop (`bdob_gym.reactions.TaskHandover`) and give it back on `Controller.resume`.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from bdob_gym import reactions
from bdob_gym.kernels import QUINTIC, TrackingLaw, quintic_sample
from bdob_gym.nominal import NominalTerms
from bdob_gym.reactions import Brake, Reaction, TaskHandover  # noqa: F401  (Brake: re-exported)
from bdob_gym.reactions.tracking import computed_torque_step
from bdob_gym.robots.robot import Robot


class Trajectory(Protocol):
    """A joint reference: ``sample(t)`` gives (q, q', q'') in rad, rad/s, rad/s^2."""

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class Hold:
    """Hold ``q`` forever."""

    q: np.ndarray

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        zero = np.zeros_like(self.q)
        return self.q, zero, zero

    def kernel_reference(self) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, bool]:
        """The hold as a compiled `reference_sample` reference: one still move from ``q`` to ``q``."""
        q = np.asarray(self.q, dtype=float)
        return QUINTIC, np.array([q, q]), np.array([0.0, 1.0, 2.0]), np.array([1.0, 1.0]), True


def quintic(s: float) -> tuple[float, float, float]:
    """Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 and its first two derivatives in s, for s in [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return (
        s**3 * (10 - 15 * s + 6 * s * s),
        30 * s * s * (1 - s) ** 2,
        60 * s * (1 - s) * (1 - 2 * s),
    )


@dataclass(frozen=True)
class PointToPoint:
    """Quintic (minimum-jerk) moves through ``waypoints`` (k x n, rad), each taking ``durations[i]`` s.

    With ``cycle=True`` the path closes back to the first waypoint and repeats forever: the paper's
    experiment is ``PointToPoint([q_start, q_end], [2.0, 2.0], cycle=True)``. Peak speed of a move of
    length d over T seconds is 1.875 d / T.
    """

    waypoints: np.ndarray
    durations: tuple[float, ...]
    cycle: bool = False

    def __post_init__(self) -> None:
        w = np.atleast_2d(np.asarray(self.waypoints, dtype=float))
        legs = len(w) if self.cycle else len(w) - 1
        if len(w) < 2 or len(self.durations) != legs:
            raise ValueError(f"durations must have one entry per move ({legs}), got {len(self.durations)}")
        if not all(math.isfinite(d) and d > 0 for d in self.durations):
            raise ValueError(f"durations must be positive seconds, got {self.durations}")
        if not np.all(np.isfinite(w)):
            raise ValueError("waypoints must be finite")
        object.__setattr__(self, "waypoints", w)
        object.__setattr__(self, "_starts", np.concatenate([[0.0], np.cumsum(self.durations)]))
        object.__setattr__(self, "_durations", np.array(self.durations, dtype=float))
        # per move: start point, displacement, duration (precomputed: sample() runs every control step)
        object.__setattr__(
            self,
            "_legs",
            [(w[i], w[(i + 1) % len(w)] - w[i], float(T)) for i, T in enumerate(self.durations)],
        )

    @property
    def period(self) -> float:
        return float(self._starts[-1])

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = self.waypoints.shape[1]
        q, dq, ddq = np.empty(n), np.empty(n), np.empty(n)
        quintic_sample(self.waypoints, self._starts, self._durations, self.cycle, float(t), q, dq, ddq)
        return q, dq, ddq

    def kernel_reference(self) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, bool]:
        """(kind, waypoints, starts, durations, cycle): what the compiled `reference_sample` needs."""
        return QUINTIC, self.waypoints, self._starts, self._durations, self.cycle


@dataclass(frozen=True)
class ControllerGains:
    """Tracking gains: closed-loop bandwidth ``omega_n`` (rad/s) while following the task, ``stop_omega_n``
    while stopping and holding (rad/s); ``zeta`` is used by ``pd_gravity``.

    At 1 ms control, ``stop_omega_n dt = 0.1`` keeps the discrete poles well damped."""

    omega_n: float = 30.0
    stop_omega_n: float = 100.0
    zeta: float = 1.0

    def __post_init__(self) -> None:
        for name in ("omega_n", "stop_omega_n", "zeta"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")


class Controller:
    """Tracking controller on the nominal model with a stop reaction (`stop`).

    Args:
        robot: the arm (torque limits).
        trajectory: the task reference.
        gains: tracking gains.
        mode: ``"computed_torque"`` (default) or ``"pd_gravity"``.
        stop_time_s: time to brake to standstill after a stop, s (given to a reaction named by string
            whose parameters have ``stop_time_s``).
        M_home: nominal M(q_home), used by ``pd_gravity`` to scale its gains per joint.
        reaction: the stop reaction, a name of `bdob_gym.reactions` (built with its defaults, but
            ``stop_time_s`` and, for ``brake_hold``, ``omega_n = gains.stop_omega_n``) or a `Reaction`.

    Every stop runs on a fresh copy of the reaction (``active``), so that a state saved before a stop
    (`bdob_gym.simulation.ArmSimulation.save_state`) can be branched into several stops.
    """

    def __init__(
        self,
        robot: Robot,
        trajectory: Trajectory,
        *,
        gains: ControllerGains | None = None,
        mode: Literal["computed_torque", "pd_gravity"] = "computed_torque",
        stop_time_s: float = 0.2,
        M_home: np.ndarray | None = None,
        reaction: str | Reaction = reactions.DEFAULT,
    ) -> None:
        if mode not in ("computed_torque", "pd_gravity"):
            raise ValueError(f"mode must be 'computed_torque' or 'pd_gravity', got {mode!r}")
        if not (isinstance(stop_time_s, (int, float)) and math.isfinite(stop_time_s) and stop_time_s > 0):
            raise ValueError(f"stop_time_s must be a positive number of seconds, got {stop_time_s!r}")
        if mode == "pd_gravity" and M_home is None:
            raise ValueError("M_home is required for mode='pd_gravity'")
        self.robot, self.task, self.mode = robot, trajectory, mode
        self.gains = gains or ControllerGains()
        self.stop_time_s = float(stop_time_s)
        self.reaction = self._reaction(reaction)
        self.active: Reaction | None = None
        self._diag = None if M_home is None else np.diag(M_home).copy()
        self.reference: Trajectory = trajectory
        self.stopped_at: float | None = None
        self._integral = np.zeros(robot.dof)
        self._tau_max = np.ascontiguousarray(robot.tau_max, dtype=float)
        self._t_last: float | None = None

    def _reaction(self, reaction: str | Reaction) -> Reaction:
        if isinstance(reaction, Reaction):
            if reaction.robot.dof != self.robot.dof:
                raise ValueError(
                    f"reaction is built for {reaction.robot.dof} joints, the robot has {self.robot.dof}"
                )
            return reaction
        if not isinstance(reaction, str):
            raise ValueError(f"reaction must be a reaction name or a Reaction, got {reaction!r}")
        fields = getattr(reactions.reaction_class(reaction).Params, "__dataclass_fields__", {})
        params: dict[str, float] = {}
        if "stop_time_s" in fields:
            params["stop_time_s"] = self.stop_time_s
        if reaction == "brake_hold":
            params["omega_n"] = self.gains.stop_omega_n
        return reactions.make(reaction, self.robot, **params)

    def set_reaction(self, reaction: str | Reaction) -> None:
        """The reaction of the next stop: a `bdob_gym.reactions` name (built as in the constructor) or a
        `Reaction`; a stop in progress keeps its own."""
        self.reaction = self._reaction(reaction)

    def reset(self) -> None:
        self.reference = self.task
        self.stopped_at = None
        self.active = None
        self._integral[:] = 0.0
        self._t_last = None

    def settle(self, terms: NominalTerms, ddq_ref: np.ndarray, tau: np.ndarray) -> None:
        """Set the integral so that, with zero tracking error, the computed-torque law outputs ``tau``:
        the steady state of an arm that has followed its reference for long."""
        if self.mode != "computed_torque":
            return
        feedforward = terms.M @ ddq_ref + terms.Cdq + terms.G + terms.friction
        self._integral = np.linalg.solve(terms.M, tau - feedforward) / self.gains.omega_n**3

    @property
    def stopped(self) -> bool:
        return self.stopped_at is not None

    def _handover(self) -> TaskHandover:
        return TaskHandover(
            integral=self._integral,
            t_last=self._t_last,
            omega_n=self.gains.omega_n,
            zeta=self.gains.zeta,
            pd_diag=self._diag if self.mode == "pd_gravity" else None,
        )

    def stop(self, t: float, terms: NominalTerms, estimate: np.ndarray | None = None) -> Reaction:
        """Start the stop reaction at time ``t`` from the measured state in ``terms`` and the detector's
        ``estimate`` of the external joint torque (N m, or None); idempotent."""
        if self.active is not None:
            return self.active
        active = copy.copy(self.reaction)
        active.take_over(self._handover())
        active.start(t, terms, estimate)
        self.active, self.stopped_at = active, t
        return active

    def resume(self, trajectory: Trajectory) -> None:
        """End a stop: follow ``trajectory`` (which should start where the arm holds) with the task gains;
        a reaction that took the integral over gives it back so that its torque stays continuous."""
        if self.active is not None:
            self.active.hand_back(self._handover())
        self.task = self.reference = trajectory
        self.stopped_at = None
        self.active = None

    def tracking_law(self) -> TrackingLaw | None:
        """The law of the next command as compiled steps can run it: the task's computed torque, or the
        stop reaction's where it has one (`bdob_gym.reactions.Reaction.tracking_law`); None otherwise
        (``pd_gravity``, a task reference without a compiled form, a reaction that is not computed
        torque). `compiled_to` takes the clock back after the steps."""
        if self.active is not None:
            return self.active.tracking_law()
        if self.mode != "computed_torque" or not hasattr(self.reference, "kernel_reference"):
            return None
        return TrackingLaw(
            *self.reference.kernel_reference(), self.gains.omega_n, self._integral, self._t_last
        )

    def compiled_to(self, t_last: float) -> None:
        """After compiled steps of `tracking_law`: the time of their last command (s)."""
        self._t_last = t_last
        if self.active is not None:
            self.active.compiled_to(t_last)

    def torque(self, t: float, terms: NominalTerms, estimate: np.ndarray | None = None) -> np.ndarray:
        """Commanded joint torque (N m, clipped to the torque limits) at time ``t``; while stopped, the
        reaction's, given the detector's latest ``estimate`` (N m per joint, or None)."""
        if self.active is not None:
            self._t_last = t
            return self.active.torque(t, terms, estimate)
        q_ref, dq_ref, ddq_ref = self.reference.sample(t)
        wn = self.gains.omega_n
        zeta = self.gains.zeta
        if self.mode == "computed_torque":
            dt_int = 0.0 if self._t_last is None else t - self._t_last
            self._t_last = t
            return computed_torque_step(
                q_ref, dq_ref, ddq_ref, terms, self._integral, dt_int, wn, self._tau_max
            )
        e, de = q_ref - terms.q, dq_ref - terms.dq
        tau = self._diag * (wn * wn * e + 2 * zeta * wn * de) + terms.G
        return np.clip(tau, -self.robot.tau_max, self.robot.tau_max)
