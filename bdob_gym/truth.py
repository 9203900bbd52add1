"""The ground-truth types, in one home: at one control step, what a detector sees (`Signals`) and what
the physics did (`Truth`); over an episode, what a detector sees (`Recording`) and what the physics did
(`Contact`, `Episode`). Plain data on numpy only, so that detectors, matching and log scoring
(`bdob_gym.logs`) need no simulation stack; the simulation fills them (`bdob_gym.simulation.loop`,
`bdob_gym.benchmark.episodes`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from bdob_gym.simulation.sensors import Fault


class Signals(NamedTuple):
    """What a detector sees at one control step (SI units: s, rad, rad/s, N m)."""

    t: float
    dt: float
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    tau_cmd: np.ndarray


class Truth(NamedTuple):
    """Ground truth at the same instant, for scoring only."""

    q: np.ndarray
    dq: np.ndarray
    tau_J: np.ndarray
    tau_ext: np.ndarray
    faults: tuple[Fault, ...]
    stopped: bool


@dataclass(frozen=True)
class Recording:
    """A recorded episode as a real robot's log has it: rows are control steps (SI units).

    ``t`` (T,), ``q``, ``dq``, ``tau`` (T, n), ``tau_cmd`` (T, n) or None.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    tau_cmd: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("t", "q", "dq", "tau", "tau_cmd"):
            kind = np.asarray(getattr(self, name)).dtype.kind
            if kind in "cb" and getattr(self, name) is not None:
                what = "complex" if kind == "c" else "bool"
                raise ValueError(f"recording {name} must be real numbers, got a {what} array")
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or len(t) < 1:
            raise ValueError(f"recording t must be a non-empty 1-D array, got shape {t.shape}")
        object.__setattr__(self, "t", t)
        for name in ("q", "dq", "tau", "tau_cmd"):
            value = getattr(self, name)
            if value is None:
                continue
            array = np.asarray(value, dtype=float)
            if array.ndim != 2 or len(array) != len(t):
                raise ValueError(f"recording {name} must have shape (T={len(t)}, n), got {array.shape}")
            object.__setattr__(self, name, array)
        if self.q.shape != self.dq.shape or self.q.shape != self.tau.shape:
            raise ValueError(
                f"recording q, dq, tau shapes differ: {self.q.shape}, {self.dq.shape}, {self.tau.shape}"
            )
        if self.tau_cmd is not None and self.tau_cmd.shape != self.q.shape:
            raise ValueError(f"recording tau_cmd has shape {self.tau_cmd.shape}, q {self.q.shape}")

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class Contact:
    """One contact as the physics made it (ground truth, for scoring only).

    ``onset``/``end``: s, first and last control step with force; ``peak_force``: N; ``limit``: the ISO/TS
    15066 limit of ``region`` (transient or quasi-static), N; ``intended_link``: the link the generator aimed
    at; ``link``: the robot body that took the largest share of the normal impulse (``"base"`` for a body
    that no joint moves); ``bodies``: every robot body that took force; ``base_only``: all force went into
    bodies that no joint moves; ``tau_ext_peak``: per joint max |tau_ext| over the contact, N m; ``speed``:
    relative approach speed along the normal at the first touch, m/s; ``force_t``/``force_n``: per control
    step from onset to end, the time (s) and the peak force over its physics steps (N); ``impulse_ns``: N s;
    ``point``/``force``: the contact point (m) and the force on the arm (N, world frame) at each step's
    peak, (k, 3)."""

    kind: str
    region: str
    link: str
    onset: float
    end: float
    peak_force: float
    limit: float
    collision: bool
    intended_link: str = ""
    bodies: tuple[str, ...] = ()
    base_only: bool = False
    tau_ext_peak: tuple[float, ...] = ()
    speed: float = float("nan")
    force_t: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0), repr=False, compare=False)
    force_n: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0), repr=False, compare=False)
    impulse_ns: float = 0.0
    point: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)), repr=False, compare=False)
    force: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)), repr=False, compare=False)


@dataclass(frozen=True)
class Episode:
    """An episode's signals (what detectors see) and its ground truth (for scoring only): ``tau_ext``
    (T, n), the true external joint torque at every sample, N m."""

    recording: Recording
    contacts: tuple[Contact, ...]
    sensor_fault: np.ndarray  # (T,) bool: a sensor fault acts at the sample
    stop_time: float | None
    tau_ext: np.ndarray | None = None
    faults: tuple[tuple[str, str, float, float], ...] = ()
    """The injected sensor faults: (kind, channel, first, end) in s (`bdob_gym.simulation.
    sensors.Sensors.fault_spans`)."""


__all__ = ["Contact", "Episode", "Recording", "Signals", "Truth"]
