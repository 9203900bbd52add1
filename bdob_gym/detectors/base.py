"""The detector interface: joint signals and the nominal model in, an estimate and a stop signal out.

A detector sees only what a real controller has (time, q, q', measured joint torque, optionally the
commanded torque) and the *nominal* model, never the simulator or ground truth, so it runs unchanged on a
log from a real robot. Its signal converges to +tau_ext (N m per joint; the energy observer: W) when the
model is exact.

Life cycle: ``reset(t, q, dq, tau)`` with the first sample, then ``update(t, q, dq, tau, tau_cmd)`` once
per control step; ``evaluate(recording)`` scores a whole recorded episode offline, vectorised, with the
same numbers as stepping online (within 1e-9).

Fail-safe: a NaN, infinite, complex or boolean value, a wrong shape, an implausible magnitude, a time stamp
that does not increase, or a time step above ``dt_max`` never raises from ``update`` (nor ``reset``): the
output has ``alarm=True`` and ``fault`` says why; the estimator restarts from the next valid sample (its
integrals cannot bridge a sample it could not trust). A time stamp more than ``dt_max`` behind the last
valid one (a clock that restarted, or a glitched stamp that was accepted) also restarts the time line: the
sample after it is accepted again. After a fault restart the estimator's transient is flagged for
``warmup_s``, and then until its output has stayed within its thresholds for ``warmup_s`` (at most
``WARMUP_MAX_S``; ``fault = "warm-up after <reason>"``, alarm raised), so that an estimator that settles
slower on a moving arm than at rest raises no unflagged alarm. Bad *parameters* raise ``ValueError`` at
construction, in one line naming the parameter; so does a nominal model of another robot.

Sensor faults that pass these checks (a dropout that repeats the last sample, a stuck channel, a spike, a
drift) are a `bdob_gym.detectors.monitor.FaultMonitor`'s: a detector built with ``monitor=`` consults its
own monitor on every sample that passes them (online in `Detector.advance`, offline in `_valid_rows`,
the same compiled checks), and a flagged sample is an input fault like the others: alarm, reason (the
monitor's, e.g. ``spike: tau[2] jumped ...``), restart with the warm-up. Without a monitor (the default)
nothing changes.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar, NamedTuple

import numpy as np

from bdob_gym.detectors import kernels
from bdob_gym.detectors import monitor as monitor_mod
from bdob_gym.nominal import NominalModel, NominalTerms, TermsBatch
from bdob_gym.robots.robot import Robot
from bdob_gym.truth import Recording

# Magnitudes no sensor of an arm produces: beyond them an input is a fault, not a measurement.
PLAUSIBLE = {"q": 1e3, "dq": 1e3, "tau": 1e5, "tau_cmd": 1e5}  # rad, rad/s, N m, N m
DT_MIN_S = 1e-6
"""Shortest time step accepted, s (a 1 MHz sample rate): a shorter one is a duplicated or glitched stamp,
whose differences (q'' by differencing, u / dt) would turn sensor noise into huge estimates."""
WARMUP_MAX_S = 2.0
"""Longest warm-up flag after a fault restart, s (see `warm_on`)."""
Q_SLACK_RAD = 0.5
"""How far (rad) a measured joint position may lie outside the robot's joint range before it is a fault:
a limit's soft constraint and an encoder's calibration stay well inside it; q + 100 rad does not."""


class DetectorOutput(NamedTuple):
    """One update's result.

    Attributes:
        signal: the estimate per channel (N m per joint; W for the energy observer).
        threshold: collision threshold per channel (inf while uncalibrated).
        alarm: the stop signal: a collision, or a fault.
        level: 0 nothing, 1 contact (above the contact threshold), 2 collision (alarm).
        fault: why the input could not be trusted, or None.
    """

    signal: np.ndarray
    threshold: np.ndarray
    alarm: bool
    level: int = 0
    fault: str | None = None

    def joint_estimate(self, dof: int) -> np.ndarray | None:
        """The signal as an estimate of the external torque per joint (N m) when it has one value per
        joint of a ``dof``-joint arm, else None (a scalar detector): what a stop reaction that follows
        the estimate reads."""
        signal = np.asarray(self.signal, dtype=float)
        return signal if signal.shape == (dof,) else None


@dataclass(frozen=True)
class StopRule:
    """Stop decision over a detector's signal.

    alarm at sample k when ``|y_i| > thresholds_i`` for some channel i in each of the last ``debounce``
    samples; ``contact_thresholds`` (optional, lower) mark a contact level 1 that does not stop the arm,
    as industrial arms offer (e.g. Franka's lower "contact" and upper "collision" torque thresholds).

    Attributes:
        thresholds: collision threshold per channel, or None (uncalibrated: never a collision alarm).
        contact_thresholds: contact threshold per channel, or None.
        debounce: consecutive samples above threshold needed, >= 1.
    """

    thresholds: np.ndarray | None = None
    contact_thresholds: np.ndarray | None = None
    debounce: int = 1

    def __post_init__(self) -> None:
        for name in ("thresholds", "contact_thresholds"):
            value = getattr(self, name)
            if value is None:
                continue
            array = np.atleast_1d(np.asarray(value, dtype=float))
            if not np.all(np.isfinite(array)) or np.any(array <= 0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
            object.__setattr__(self, name, array)
        if not isinstance(self.debounce, int) or self.debounce < 1:
            raise ValueError(f"debounce must be an integer >= 1, got {self.debounce!r}")
        if self.thresholds is not None and self.contact_thresholds is not None:
            if np.any(np.broadcast_to(self.contact_thresholds, self.thresholds.shape) > self.thresholds):
                raise ValueError("contact_thresholds must not exceed thresholds")

    def check(self, channels: int) -> None:
        for name in ("thresholds", "contact_thresholds"):
            value = getattr(self, name)
            if value is not None and value.shape not in ((1,), (channels,)):
                raise ValueError(f"{name} has shape {value.shape}, expected ({channels},) or a scalar")

    def levels(self, signal: np.ndarray) -> np.ndarray:
        """Level (0, 1, 2) of every row of ``signal`` (T x channels), with debounce, vectorised."""
        magnitude = np.abs(signal)
        level = np.zeros(len(signal), dtype=np.int8)
        if self.contact_thresholds is not None:
            level[np.any(magnitude > self.contact_thresholds, axis=1)] = 1
        if self.thresholds is not None:
            above = np.any(magnitude > self.thresholds, axis=1)
            if self.debounce > 1:
                run = np.convolve(above.astype(int), np.ones(self.debounce, dtype=int))[: len(above)]
                above = run >= self.debounce
            level[above] = 2
        return level


@dataclass(frozen=True)
class OfflineResult:
    """A detector's outputs over a whole recording: ``signal`` (T x channels), ``level`` (T,), ``alarm``
    (T,), ``fault`` (T,) with the reason or ""."""

    signal: np.ndarray
    threshold: np.ndarray
    level: np.ndarray
    alarm: np.ndarray
    fault: np.ndarray = field(repr=False)

    @property
    def first_alarm(self) -> int | None:
        hits = np.flatnonzero(self.alarm)
        return int(hits[0]) if len(hits) else None


def _is_vector(value: Any, n: int) -> bool:
    return type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (n,)


def _fast_ok(n: int, channels: dict) -> bool:
    q, dq, tau, cmd = channels.get("q"), channels.get("dq"), channels.get("tau"), channels.get("tau_cmd")
    if len(channels) != 4 or not (_is_vector(q, n) and _is_vector(dq, n) and _is_vector(tau, n)):
        return False
    if cmd is None:
        cmd = tau
    elif not _is_vector(cmd, n):
        return False
    return kernels.plausible(q, dq, tau, cmd)


def fast_valid(n: int, t: Any, t_prev: float | None, q: Any, dq: Any, tau: Any, tau_cmd: Any) -> bool:
    """Whether a sample passes `validate`'s fast path (a finite float time stamp that increases; float
    vectors of shape (n,), finite and plausible: one compiled check); False says nothing: ask `validate`."""
    time_type = type(t)
    return (
        (time_type is float or time_type is np.float64)
        and -math.inf < t < math.inf  # NaN fails the comparison too
        and (t_prev is None or t > t_prev)
        and type(q) is np.ndarray
        and q.dtype == np.float64
        and q.shape == (n,)
        and type(dq) is np.ndarray
        and dq.dtype == np.float64
        and dq.shape == (n,)
        and type(tau) is np.ndarray
        and tau.dtype == np.float64
        and tau.shape == (n,)
        and (tau_cmd is None or _is_vector(tau_cmd, n))
        and kernels.plausible(q, dq, tau, tau if tau_cmd is None else tau_cmd)
    )


def validate(robot_dof: int, t: Any, t_prev: float | None, **channels: Any) -> str | None:
    """The reason a sample cannot be trusted, or None."""
    # Fast path for the common case (float arrays of the right shape), one compiled check for all values.
    if (
        type(t) in (float, np.float64)
        and -math.inf < t < math.inf
        and (t_prev is None or t > t_prev)
        and _fast_ok(robot_dof, channels)
    ):
        return None
    if not _real_time(t):
        return f"time stamp t is not a finite number ({t!r})"
    if t_prev is not None and float(t) <= t_prev:
        return f"time stamp t = {float(t)!r} does not increase (previous {t_prev!r})"
    for name, value in channels.items():
        if value is None:
            if name == "tau_cmd":  # optional
                continue
            return f"{name} is missing"
        kind = getattr(value, "dtype", np.asarray(value).dtype).kind
        if kind == "c":
            return f"{name} is complex"
        if kind == "b":
            return f"{name} is boolean, not numeric"
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            return f"{name} is not numeric"
        if array.shape != (robot_dof,):
            return f"{name} has shape {array.shape}, expected ({robot_dof},)"
        bad = np.flatnonzero(~np.isfinite(array))
        if len(bad):
            return f"{name}[{bad[0]}] is not finite ({array[bad[0]]})"
        big = np.flatnonzero(np.abs(array) > PLAUSIBLE[name])
        if len(big):
            return f"{name}[{big[0]}] = {array[big[0]]:.3g} is implausible (> {PLAUSIBLE[name]:g})"
    return None


def _real_time(t: Any) -> bool:
    """A finite real time stamp (a bool is not one)."""
    return (
        isinstance(t, (int, float, np.floating, np.integer))
        and not isinstance(t, (bool, np.bool_))
        and math.isfinite(float(t))
    )


def behind(t: Any, t_prev: float | None, dt_max: float) -> bool:
    """Whether the time stamp of a rejected sample lies more than ``dt_max`` before the last valid one: the
    clock restarted, or the last valid stamp was a glitch; the time line then restarts."""
    return t_prev is not None and _real_time(t) and t_prev - float(t) > dt_max


def warm_on(since: float, quiet: float, warmup: float) -> bool:
    """Whether the warm-up flag is still on, ``since`` seconds after a fault restart, the output having been
    within its thresholds for the last ``quiet`` seconds (NaN: above them now): on for ``warmup``, then
    until the output has stayed within its thresholds for ``warmup`` (a transient that settles slower on a
    moving arm than at rest), at most `WARMUP_MAX_S`."""
    if since == 0.0 or since < warmup:
        return True
    if since >= WARMUP_MAX_S:
        return False
    return not quiet >= warmup  # NaN (above now) keeps it on


def dt_fault(dt: float, dt_max: float) -> str:
    if dt < DT_MIN_S:
        return f"time step dt = {dt:.3g} s is below dt_min = {DT_MIN_S:g} s (a duplicated or glitched stamp)"
    return f"time step dt = {dt:.3g} s exceeds dt_max = {dt_max:g} s"


class Detector(ABC):
    """Base of all detectors. Subclasses set ``name``, ``Params`` and implement the estimator.

    Args:
        robot: the arm (its nominal model is built from the catalogue MJCF).
        params: a ``Params`` instance (or None for the defaults).
        stop: the stop rule (thresholds, debounce, contact level).
        nominal: a shared `NominalModel` of the same robot (built if None).
        monitor: a `FaultMonitor` (the detector keeps a fresh one with its parameters, never a shared
            history), True (the defaults) or None (no sensor-fault monitor).

    ``params.dt_max`` (if the parameters have it) is enforced: a larger time step is a fault.
    """

    name: ClassVar[str]
    Params: ClassVar[type]
    units: ClassVar[str] = "N m"
    needs_terms: ClassVar[bool] = True
    calibrated: ClassVar[bool] = True
    """Whether its thresholds are meant to be calibrated on collision-free data (the paper's protocol).
    False: the detector ships fixed thresholds (its `_default_stop`), as a vendor does; a benchmark keeps
    them and reports it at that operating point."""

    def __init__(
        self,
        robot: Robot,
        params: Any = None,
        *,
        stop: StopRule | None = None,
        nominal: NominalModel | None = None,
        monitor: monitor_mod.FaultMonitor | bool | None = None,
    ) -> None:
        if not isinstance(robot, Robot):
            raise ValueError(f"robot must be a Robot, got {type(robot).__name__}")
        params = self.Params() if params is None else params
        if not isinstance(params, self.Params):
            raise ValueError(f"params must be a {self.Params.__name__}, got {type(params).__name__}")
        self.robot, self.params = robot, params
        if nominal is not None and not isinstance(nominal, NominalModel):
            raise ValueError(f"nominal must be a NominalModel, got {type(nominal).__name__}")
        self.nominal = nominal if nominal is not None else NominalModel(robot)
        other = self.nominal.robot
        if (other.name, other.dof, other.joint_names) != (robot.name, robot.dof, robot.joint_names):
            raise ValueError(
                f"nominal model belongs to robot {other.name!r} ({other.dof} joints), not {robot.name!r} "
                f"({robot.dof} joints)"
            )
        self._dof = robot.dof
        self._dt_max = float(getattr(params, "dt_max", math.inf))
        self._q_low = np.asarray(robot.q_min, dtype=float) - Q_SLACK_RAD
        self._q_high = np.asarray(robot.q_max, dtype=float) + Q_SLACK_RAD
        self._monitor = monitor_mod.resolve(monitor)
        self._monitoring = True  # off while `evaluate` runs the estimator on rows the monitor already saw
        self._restart_state()
        self._setup()
        self.stop = stop if stop is not None else self._default_stop()

    def _restart_state(self) -> None:
        self._t_prev: float | None = None
        self._above = 0
        self._live = False
        self._restart: str | None = None  # the fault the estimator restarts after
        self._warm: str | None = None  # the warm-up flag, while it lasts
        self._quiet_from = math.nan  # since when the output is within its thresholds (in a warm-up)
        self._t_restart = math.nan

    def _fresh(self) -> None:
        """A fresh estimator, as constructed (filter designs and their caches rebuilt; the monitor's
        history forgotten)."""
        self._restart_state()
        self._setup()
        if self._monitor is not None:
            self._monitor.reset()

    @property
    def monitor(self) -> monitor_mod.FaultMonitor | None:
        """The detector's own sensor-fault monitor, or None."""
        return self._monitor

    @property
    def warmup_s(self) -> float:
        """How long the output is flagged after a fault restart, s: the settling time of the estimator's
        filters from their steady-state start (`_init`); the restart sample itself is always flagged."""
        return 0.0

    # -- to implement -------------------------------------------------------------------------------
    def _setup(self) -> None:  # noqa: B027 - optional hook
        """Validate parameters against the robot and build filter designs (called once)."""

    def _default_stop(self) -> StopRule:
        """The stop rule without a ``stop`` argument: none (uncalibrated), or a vendor's shipped one."""
        return StopRule()

    @property
    def channels(self) -> int:
        """Number of signal channels (joints, or 1 for a scalar observer)."""
        return self.robot.dof

    @abstractmethod
    def _init(
        self, t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, terms: NominalTerms
    ) -> np.ndarray:
        """Initialise the estimator's state at a first (or first valid) sample; return its signal there.

        Filters start in steady state for the sample as if the arm had been in it for long (q'' = 0), as
        ``scipy.signal.lfilter_zi`` does: a residual starts at its static value, a high-pass at zero. So a
        detector armed on an arm at rest does not see the start itself as a step."""

    @abstractmethod
    def _step(
        self,
        t: float,
        dt: float,
        q: np.ndarray,
        dq: np.ndarray,
        tau: np.ndarray,
        tau_cmd: np.ndarray | None,
        terms: NominalTerms,
    ) -> np.ndarray:
        """Advance the estimator by one sample; return the signal."""

    @abstractmethod
    def _run(self, rec: Recording, terms: TermsBatch, start: int, stop: int) -> np.ndarray:
        """Signal over the valid, uniformly sampled segment [start, stop) of ``rec`` (first row: init)."""

    # -- online ---------------------------------------------------------------------------------------
    @property
    def thresholds(self) -> np.ndarray:
        return self._thresholds

    @property
    def stop(self) -> StopRule:
        """The stop rule (assign a new one to recalibrate)."""
        return self._stop

    @stop.setter
    def stop(self, rule: StopRule) -> None:
        if not isinstance(rule, StopRule):
            raise ValueError(f"stop must be a StopRule, got {type(rule).__name__}")
        rule.check(self.channels)
        self._stop = rule
        th = rule.thresholds
        self._thresholds = (
            np.full(self.channels, np.inf) if th is None else np.broadcast_to(th, (self.channels,)).copy()
        )
        self._thresholds.setflags(write=False)
        # The compiled decision's limits (an infinite one stands for none: never exceeded).
        never = np.full(1, np.inf)
        self._contact_limit = never if rule.contact_thresholds is None else rule.contact_thresholds
        self._collision_limit = never if th is None else th

    def reset(self, t: float, q, dq, tau, *, terms: NominalTerms | None = None) -> DetectorOutput:
        """Start with the first sample (its signal is the static estimate); whatever came before, the
        detector is then as freshly constructed."""
        self._fresh()
        return self.update(t, q, dq, tau, None, terms=terms)

    def update(
        self, t: float, q, dq, tau, tau_cmd=None, *, terms: NominalTerms | None = None
    ) -> DetectorOutput:
        """One control step. Never raises on bad input: a fault raises the stop signal instead."""
        try:
            if fast_valid(self._dof, t, self._t_prev, q, dq, tau, tau_cmd):
                return self.advance(float(t), q, dq, tau, tau_cmd, terms)
            fault = validate(self.robot.dof, t, self._t_prev, q=q, dq=dq, tau=tau, tau_cmd=tau_cmd)
            if fault is None:
                q, dq, tau = (np.asarray(v, dtype=float) for v in (q, dq, tau))
                tau_cmd = None if tau_cmd is None else np.asarray(tau_cmd, dtype=float)
                return self.advance(float(t), q, dq, tau, tau_cmd, terms)
            if behind(t, self._t_prev, self._dt_max):
                self._t_prev = None
        except Exception as exc:  # fail safe: nothing escapes update
            fault = f"{type(exc).__name__}: {exc}"
        return self.fail(fault)

    def advance(self, t: float, q, dq, tau, tau_cmd, terms: NominalTerms | None) -> DetectorOutput:
        """`update` for a sample already validated (by `validate`, e.g. once for a `DetectorBank`)."""
        try:
            if self._live and not DT_MIN_S <= t - self._t_prev <= self._dt_max:
                return self.fail(dt_fault(t - self._t_prev, self._dt_max))
            if not kernels.within(q, self._q_low, self._q_high):
                return self.fail(self.range_fault(q))
            if self._monitor is not None and self._monitoring:
                fault = self._monitor.check(t, q, dq, tau, tau_cmd)
                if fault is not None:
                    return self.fail(fault)
            if terms is None and self.needs_terms:
                terms = self.nominal.terms(q, dq)
            if self._live:
                signal = self._step(t, t - self._t_prev, q, dq, tau, tau_cmd, terms)
            else:
                signal = self._init(t, q, dq, tau, terms)
                self._live = True
                if self._restart is not None:  # a restart after a fault: flag the warm-up
                    self._warm, self._t_restart, self._restart = f"warm-up after {self._restart}", t, None
                    self._quiet_from = math.nan
            tests = kernels.decide(signal, self._contact_limit, self._collision_limit)
            if tests < 0:
                return self.fail("estimate is not finite (inputs out of the model's range)")
            self._t_prev = t
            out = self._decide(signal, tests)
            if self._warm is not None:
                if tests & 2:
                    self._quiet_from = math.nan
                elif math.isnan(self._quiet_from):
                    self._quiet_from = t
                if warm_on(t - self._t_restart, t - self._quiet_from, self.warmup_s):
                    return DetectorOutput(out.signal, out.threshold, True, 2, self._warm)
                self._warm = None
            return out
        except Exception as exc:  # fail safe: nothing escapes update
            return self.fail(f"{type(exc).__name__}: {exc}")

    def range_fault(self, q: np.ndarray) -> str:
        """Why ``q`` is implausible for this robot (outside its joint range by more than `Q_SLACK_RAD`)."""
        j = int(np.flatnonzero(~((q >= self._q_low) & (q <= self._q_high)))[0])
        return (
            f"q[{j}] = {q[j]:.4g} rad lies outside the joint range [{self.robot.q_min[j]:.3g}, "
            f"{self.robot.q_max[j]:.3g}] rad by more than {Q_SLACK_RAD:g} rad"
        )

    def fail(self, fault: str) -> DetectorOutput:
        """The fail-safe output: stop, with the reason; the estimator restarts at the next valid sample,
        flagged for `warmup_s`."""
        self._live = False
        self._above = 0
        self._restart, self._warm = fault, None
        return DetectorOutput(np.full(self.channels, np.nan), self._thresholds, True, 2, fault)

    def _decide(self, signal: np.ndarray, tests: int) -> DetectorOutput:
        """The stop rule on a finite signal; ``tests`` from `kernels.decide` (bit 0: above the contact
        thresholds, bit 1: above the thresholds)."""
        rule = self._stop
        level = 0
        if rule.thresholds is None and rule.contact_thresholds is None:
            return DetectorOutput(signal, self._thresholds, False, 0, None)
        if tests & 1:
            level = 1
        if tests & 2:
            self._above += 1
        else:
            self._above = 0
        if self._above >= rule.debounce:
            level = 2
        return DetectorOutput(signal, self._thresholds, level == 2, level, None)

    # -- offline --------------------------------------------------------------------------------------
    def evaluate(self, rec: Recording, terms: TermsBatch | None = None) -> OfflineResult:
        """Outputs over a whole recording, vectorised; equal to `reset` + `update` on every row."""
        if rec.q.shape[1] != self.robot.dof:
            raise ValueError(f"recording has {rec.q.shape[1]} joints, the robot {self.robot.dof}")
        T = len(rec)
        if terms is None and self.needs_terms:
            terms = self.nominal.terms_batch(rec.q, rec.dq)
        signal = np.full((T, self.channels), np.nan)
        fault = np.full(T, "", dtype=object)
        valid = self._valid_rows(rec, fault)
        level = np.full(T, 2, dtype=np.int8)
        self._fresh()
        warmup = self.warmup_s
        self._monitoring = False  # `_valid_rows` ran it: the rows left are the ones it let through
        try:
            self._segments(rec, terms, valid, signal, level, fault, warmup)
        finally:
            self._monitoring = True
        broken = valid & ~np.all(np.isfinite(signal), axis=1)
        fault[broken] = "estimate is not finite (inputs out of the model's range)"
        level[broken] = 2
        return OfflineResult(
            signal=signal, threshold=self.thresholds, level=level, alarm=level == 2, fault=fault
        )

    def _segments(
        self,
        rec: Recording,
        terms: TermsBatch | None,
        valid: np.ndarray,
        signal: np.ndarray,
        level: np.ndarray,
        fault: np.ndarray,
        warmup: float,
    ) -> None:
        """The estimator over each valid segment of ``rec`` (into ``signal``, ``level``, ``fault``)."""
        for start, stop in _segments(valid):
            self._t_prev, self._above, self._live, self._restart = None, 0, False, None
            if stop - start == 1:
                k = start
                signal[k] = self.advance(
                    float(rec.t[k]),
                    rec.q[k],
                    rec.dq[k],
                    rec.tau[k],
                    None,
                    None if terms is None else terms.at(k, rec.q[k], rec.dq[k]),
                ).signal
            elif _uniform(rec.t[start:stop]):
                signal[start:stop] = self._run(rec, terms, start, stop)
            else:  # the time step changes: replay this segment online, sample by sample
                self._replay(rec, terms, start, stop, signal)
            # Debounce restarts after a fault, as online.
            level[start:stop] = self.stop.levels(signal[start:stop])
            if start > 0:  # a restart after the fault of the row before: its warm-up is flagged
                end = self._warm_end(rec.t[start:stop], signal[start:stop], warmup)
                warm = start + np.arange(end)
                fault[warm] = f"warm-up after {fault[start - 1]}"
                level[warm] = 2

    def _warm_end(self, t: np.ndarray, signal: np.ndarray, warmup: float) -> int:
        """How many rows of a segment that restarts after a fault are flagged as warm-up (as online)."""
        quiet_from = math.nan
        for p in range(len(t)):  # the restart row too: online sets its quiet time there
            above = bool(np.any(np.abs(signal[p]) > self._collision_limit))
            if above:
                quiet_from = math.nan
            elif math.isnan(quiet_from):
                quiet_from = t[p]
            if not warm_on(t[p] - t[0], t[p] - quiet_from, warmup):
                return p
        return len(t)

    def _valid_rows(self, rec: Recording, fault: np.ndarray) -> np.ndarray:
        """Rows that `update` accepts from `reset` on (the reasons are filled in for the others): the
        values pass `validate`, the time stamp increases, the step from the previous accepted row is at
        most ``dt_max`` (unless that row was a fault), and the monitor (if any) does not flag the row;
        vectorised (the monitor: one compiled scan) when nothing else is wrong."""
        ok = np.isfinite(rec.t)
        for name in ("q", "dq", "tau", "tau_cmd"):
            value = getattr(rec, name)
            if value is not None:
                good = np.all(np.isfinite(value) & (np.abs(value) <= PLAUSIBLE[name]), axis=1)
                if name == "tau_cmd":  # `reset` takes no tau_cmd: row 0's is never read online either
                    good[0] = True
                ok &= good
        in_range = np.all((rec.q >= self._q_low) & (rec.q <= self._q_high), axis=1)
        ok &= in_range
        dt = np.diff(rec.t)
        monitor = self._monitor
        if np.all(ok) and np.all((dt >= DT_MIN_S) & (dt <= self._dt_max)):
            if monitor is None:
                return ok
            # every row reaches the monitor, as online (a flagged row only skips the next row's dt test)
            has_cmd = np.full(len(rec), rec.tau_cmd is not None)
            has_cmd[0] = False  # `reset` takes no tau_cmd
            reasons = monitor.scan(rec, has_cmd)
            flagged = reasons != ""
            fault[flagged] = reasons[flagged]
            return ~flagged
        # Something is wrong: follow `update`'s time line row by row (plain floats, no arrays).
        valid = np.zeros(len(rec), dtype=bool)
        t_prev: float | None = None
        live = False
        dt_max = self._dt_max
        if monitor is not None:
            monitor.reset()
        for k, tk in enumerate(rec.t.tolist()):
            before = t_prev
            if (
                ok[k]
                and (t_prev is None or tk > t_prev)
                and not (live and not DT_MIN_S <= tk - t_prev <= dt_max)
            ):
                if monitor is not None:
                    cmd = None if k == 0 or rec.tau_cmd is None else rec.tau_cmd[k]
                    reason = monitor.check(tk, rec.q[k], rec.dq[k], rec.tau[k], cmd)
                    if reason is not None:  # as `fail`: the time line keeps the last accepted stamp
                        fault[k], live = reason, False
                        continue
                valid[k], t_prev, live = True, tk, True
                continue
            live = False
            if ok[k] and (t_prev is None or tk > t_prev):
                fault[k] = dt_fault(tk - t_prev, dt_max)
                continue
            fault[k] = validate(
                self.robot.dof,
                rec.t[k],
                before,
                q=rec.q[k],
                dq=rec.dq[k],
                tau=rec.tau[k],
                tau_cmd=None if rec.tau_cmd is None else rec.tau_cmd[k],
            ) or self.range_fault(rec.q[k])
            if behind(tk, t_prev, dt_max):
                t_prev = None
        return valid

    def _replay(
        self, rec: Recording, terms: TermsBatch | None, start: int, stop: int, signal: np.ndarray
    ) -> None:
        for k in range(start, stop):
            out = self.update(
                rec.t[k],
                rec.q[k],
                rec.dq[k],
                rec.tau[k],
                None if rec.tau_cmd is None else rec.tau_cmd[k],
                terms=None if terms is None else terms.at(k, rec.q[k], rec.dq[k]),
            )
            signal[k] = out.signal


def _segments(valid: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) runs of True in ``valid``."""
    edges = np.diff(np.concatenate([[0], valid.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def _uniform(t: np.ndarray, rtol: float = 1e-9) -> bool:
    """Whether the time step is constant over ``t`` (within ``rtol``)."""
    dt = np.diff(t)
    return bool(np.all(np.abs(dt - dt[0]) <= rtol * dt[0]))
