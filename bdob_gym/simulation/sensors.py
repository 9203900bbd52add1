"""Sensor model: joint torque sensors and encoders as a real arm has them, with seeded faults.

Per joint i and sample k (docs/design.md):

    tau_meas = Q_tau((1 + g_i) tau_J + o_i + n_k)      g_i ~ U(-g, g), o_i ~ U(-o, o), n_k ~ N(0, s^2)
    q_meas   = Q_q(q)                                 Q_x(v) = delta round(v / delta), delta = resolution
    q'_meas  = q' + N(0, s_v^2)                        ("drive": the drive's velocity estimate)
             or (q_meas,k - q_meas,k-1) / dt            ("difference": encoder differencing)

Offsets and gains are drawn once per episode (the paper's sensors had random initial offsets of about
2 N m); noise every sample. Faults follow a seeded Poisson schedule (`FaultSpec`): a *dropout* holds
every channel at its last value (a lost bus frame), *stuck* freezes one channel of one joint, *spike*
adds a one-sample outlier, *drift* adds a ramp that then stays, *nan* makes one channel NaN. The
schedule is returned as data, so that scoring can tell a detector's fault report from a false alarm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numba import njit

NOISE_BLOCK = 256
"""Samples of sensor noise drawn at once (a generator call per sample costs more than the sample)."""
FAULT_KINDS = ("dropout", "stuck", "spike", "drift", "nan")
CHANNELS = ("q", "dq", "tau")


def _nonneg(name: str, value: float) -> None:
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a finite non-negative number, got {value!r}")


@dataclass(frozen=True)
class FaultSpec:
    """Seeded fault injection.

    Attributes:
        rate_per_s: expected number of faults per second of episode (Poisson), all kinds together.
        kinds: fault kinds to draw from, uniformly.
        duration_s: (min, max) duration of a dropout, stuck, drift or nan fault, s.
        spike_nm: spike magnitude on a torque channel, N m (q and q' spikes use spike_rad).
        spike_rad: spike magnitude on a position (rad) or velocity (rad/s) channel.
        drift_nm_per_s: drift rate on a torque channel, N m/s.
    """

    rate_per_s: float = 0.0
    kinds: tuple[str, ...] = FAULT_KINDS
    duration_s: tuple[float, float] = (0.005, 0.05)
    spike_nm: float = 20.0
    spike_rad: float = 0.05
    drift_nm_per_s: float = 5.0

    def __post_init__(self) -> None:
        _nonneg("faults.rate_per_s", self.rate_per_s)
        unknown = set(self.kinds) - set(FAULT_KINDS)
        if unknown or not self.kinds:
            raise ValueError(f"faults.kinds must be a non-empty subset of {FAULT_KINDS}, got {self.kinds!r}")
        lo, hi = self.duration_s
        _nonneg("faults.duration_s", lo)
        _nonneg("faults.duration_s", hi)
        if lo > hi:
            raise ValueError(f"faults.duration_s must be (min, max) with min <= max, got {self.duration_s}")
        for name in ("spike_nm", "spike_rad", "drift_nm_per_s"):
            _nonneg(f"faults.{name}", getattr(self, name))


@dataclass(frozen=True)
class Fault:
    """One scheduled fault: ``kind`` on ``channel`` of ``joint`` (all joints for a dropout)."""

    kind: str
    channel: str
    joint: int
    t_start: float
    duration: float
    magnitude: float


@dataclass(frozen=True)
class SensorSpec:
    """Joint sensor quality.

    Attributes:
        torque_offset_nm: half-width o of the per-joint torque offset U(-o, o), N m.
        torque_gain_error: half-width g of the per-joint gain error U(-g, g), dimensionless.
        torque_noise_nm: standard deviation of the white torque noise, N m.
        torque_resolution_nm: torque quantisation step, N m (0: none).
        encoder_counts: encoder counts per revolution (0: ideal encoder).
        velocity: ``"drive"`` (true speed plus noise) or ``"difference"`` (encoder differencing).
        velocity_noise_rad_s: standard deviation of the drive's velocity noise, rad/s.
        faults: fault injection.
    """

    torque_offset_nm: float = 0.0
    torque_gain_error: float = 0.0
    torque_noise_nm: float = 0.0
    torque_resolution_nm: float = 0.0
    encoder_counts: int = 0
    velocity: Literal["drive", "difference"] = "drive"
    velocity_noise_rad_s: float = 0.0
    faults: FaultSpec = field(default_factory=FaultSpec)

    def __post_init__(self) -> None:
        for name in ("torque_offset_nm", "torque_noise_nm", "torque_resolution_nm", "velocity_noise_rad_s"):
            _nonneg(name, getattr(self, name))
        _nonneg("torque_gain_error", self.torque_gain_error)
        if self.torque_gain_error >= 1:
            raise ValueError(f"torque_gain_error must be below 1, got {self.torque_gain_error!r}")
        if not isinstance(self.encoder_counts, int) or self.encoder_counts < 0:
            raise ValueError(f"encoder_counts must be a non-negative integer, got {self.encoder_counts!r}")
        if self.velocity not in ("drive", "difference"):
            raise ValueError(f"velocity must be 'drive' or 'difference', got {self.velocity!r}")
        if not isinstance(self.faults, FaultSpec):
            raise ValueError(f"faults must be a FaultSpec, got {type(self.faults).__name__}")

    @property
    def encoder_resolution_rad(self) -> float:
        return 2 * math.pi / self.encoder_counts if self.encoder_counts else 0.0


PRESETS: dict[str, SensorSpec] = {
    "ideal": SensorSpec(),
    # A torque-sensing cobot: ~2 N m offsets (the paper's sensors), 1% gain error, 0.05 N m noise,
    # 20-bit joint encoders, velocity from the drive (motor-side encoder through the gear) with
    # 0.002 rad/s noise.
    "realistic": SensorSpec(
        torque_offset_nm=2.0,
        torque_gain_error=0.01,
        torque_noise_nm=0.05,
        torque_resolution_nm=0.01,
        encoder_counts=2**20,
        velocity="drive",
        velocity_noise_rad_s=0.002,
    ),
}
# The same with the joint velocity by differencing the 20-bit joint encoder at the control rate: a
# 0.006 rad/s quantisation step in q', the harshest input for momentum-based detectors.
PRESETS["differenced"] = replace(PRESETS["realistic"], velocity="difference", velocity_noise_rad_s=0.0)
PRESETS["faulty"] = replace(PRESETS["realistic"], faults=FaultSpec(rate_per_s=0.5))
# The same faults at a rate a real arm could show: one per 10 minutes (the `faulty` preset, 0.5 per second,
# stays as the stress test). No field data on joint-torque-sensor faults (spikes, stuck values, drifts)
# was found, so the rate is an assumption, anchored on what is reported for communication faults: on a
# Franka setup that passed the vendor's communication test (43 of 10,000 robot states lost, i.e. missed
# cycles, which the detectors see as a longer time step), the maintainer answered that "in hour long runs,
# communication constraints violation errors can maybe not always be avoided" (frankarobotics/libfranka
# issue #123, 2022), i.e. about one reflex-level fault per hour of operation; that reflex needs about 20
# missed packets in a row (Polymetis troubleshooting). Shorter faults below the reflex (a repeated frame, a
# one-sample outlier) are assumed several times as frequent: 6 per hour. Kinds and durations as `faulty`.
FAULTY_RARE_RATE_PER_S = 1.0 / 600.0
PRESETS["faulty_rare"] = replace(PRESETS["realistic"], faults=FaultSpec(rate_per_s=FAULTY_RARE_RATE_PER_S))
# The same torque sensors with position and velocity from a motor-side encoder: 2^17 counts per motor turn
# behind a 100:1 gear (13,107,200 counts per joint turn, 4.8e-7 rad), differenced at the control rate
# (a 4.8e-4 rad/s step in q' at 1 kHz, against 6.0e-3 rad/s for the 20-bit joint encoder). Gear
# compliance is not modelled: the motor angle divided by the ratio is the joint angle.
MOTOR_ENCODER_COUNTS = 2**17 * 100
PRESETS["motor_encoder"] = replace(
    PRESETS["realistic"], encoder_counts=MOTOR_ENCODER_COUNTS, velocity="difference", velocity_noise_rad_s=0.0
)

# The torque sensors of a real Franka Panda as its 200 Hz logs show them at rest (the franka-touch logs
# shipped in bdob_gym/data, measured by scripts/real_vs_sim.py): 0.025 N m noise and a 0.025 N m
# quantisation step (the largest joints'), offsets lumped with the model error at twice the mean
# |tau - G| of franka_panda (0.64 N m), velocity from the drive with 0.0007 rad/s noise, no visible encoder
# grid. Its gain error cannot be measured at rest: realistic's 1 % is kept. With it the simulated arm's
# BdDOB noise floor and thresholds lie within 1.3-1.5x of the real ones on every joint.
PRESETS["franka_measured"] = SensorSpec(
    torque_offset_nm=0.635,
    torque_gain_error=0.01,
    torque_noise_nm=0.025,
    torque_resolution_nm=0.0248,
    encoder_counts=0,
    velocity="drive",
    velocity_noise_rad_s=0.00069,
)


def preset(name: str) -> SensorSpec:
    """The named sensor preset: ``ideal``, ``realistic``, ``differenced`` (joint-encoder differencing),
    ``motor_encoder`` (motor-side encoder differencing), ``faulty`` (realistic plus 0.5 faults per second:
    the stress test), ``faulty_rare`` (realistic plus one fault per 10 minutes: an assumed real arm's rate)
    or ``franka_measured`` (a real Franka Panda's torque sensors, measured on its logs)."""
    if name not in PRESETS:
        raise ValueError(f"unknown sensor preset {name!r}; known: {', '.join(PRESETS)}")
    return PRESETS[name]


def resolve(sensors: SensorSpec | str) -> SensorSpec:
    """A `SensorSpec` as given, or the preset of that name (the ``sensors`` argument of the simulations
    and environments)."""
    if isinstance(sensors, str):
        return preset(sensors)
    if not isinstance(sensors, SensorSpec):
        raise ValueError(f"sensors must be a SensorSpec or a preset name, got {sensors!r}")
    return sensors


def _quantise(value: np.ndarray, step: float) -> np.ndarray:
    return np.round(value / step) * step if step else value


@njit(cache=True)
def _measure(tau_J, q, dq, noise, row, scales, q_prev, mode, out):  # pragma: no cover - compiled
    """One sample of the sensor model (before faults), into ``out`` rows q, dq, tau: the numpy forms
    operation for operation (noise ``0 + s z`` as ``Generator.normal`` forms it from its standard normal,
    ``rint`` as ``np.round``), so the result is bit-identical.

    ``scales`` = (gain row, offset row) stacked with [s_tau, res_tau, res_q, s_v, dt] in row 2;
    ``noise[row]`` holds the sample's standard normals (torque noise first, then the drive's velocity
    noise); ``mode``:
    0 drive, 1 difference, 2 difference without a previous sample (q' = 0)."""
    n = q.shape[0]
    s_tau, res_tau, res_q, s_v, dt = scales[2, 0], scales[2, 1], scales[2, 2], scales[2, 3], scales[2, 4]
    z = noise[row]
    k = 0
    for i in range(n):
        tau = scales[0, i] * tau_J[i] + scales[1, i]
        if s_tau != 0.0:
            tau = tau + (0.0 + s_tau * z[k])
            k += 1
        if res_tau != 0.0:
            tau = np.rint(tau / res_tau) * res_tau
        out[2, i] = tau
        out[0, i] = np.rint(q[i] / res_q) * res_q if res_q != 0.0 else q[i]
    for i in range(n):
        if mode == 0:
            v = dq[i]
            if s_v != 0.0:
                v = v + (0.0 + s_v * z[k])
                k += 1
            out[1, i] = v
        elif mode == 1:
            out[1, i] = (out[0, i] - q_prev[i]) / dt
        else:
            out[1, i] = 0.0


@njit(cache=True)
def _add_settled_drift(out, where, value):  # pragma: no cover - compiled
    """``out[where[r, 0], where[r, 1]] += value[r]`` for each row r in order: the constant that each drift
    whose ramp is over adds, in the fault order of `Sensors._inject` (rows of ``out``: q, dq, tau)."""
    for r in range(value.shape[0]):
        out[where[r, 0], where[r, 1]] += value[r]


def _is_vector(value, n: int) -> bool:
    return type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (n,)


class Sensors:
    """The sensors of one arm: `reset` draws offsets, gains and the fault schedule; `read` samples."""

    def __init__(self, spec: SensorSpec, dof: int, dt: float) -> None:
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        self.spec, self.dof, self.dt = spec, dof, dt
        self.offset = np.zeros(dof)
        self.gain = np.ones(dof)
        self.faults: tuple[Fault, ...] = ()
        self._rng = np.random.default_rng(0)
        self._last: dict[str, np.ndarray] = {}
        self._stuck: dict[int, float] = {}
        self._q_prev: np.ndarray | None = None
        self._windows = np.zeros((0, 2), dtype=np.int64)
        self._pack()

    def _pack(self) -> None:
        """The compiled sample's inputs (`_measure`): gains, offsets and the scalars, packed once per
        episode; the standard normals of `NOISE_BLOCK` samples, one row per sample in the order of the
        numpy form's two draws (torque noise, then the drive's velocity noise), drawn in one call when
        the last block is used up (the same numbers as a draw per sample: the generator given to `reset`
        is the sensors' own and runs up to a block ahead)."""
        s, n = self.spec, self.dof
        self._drive = s.velocity == "drive"
        self._scales = np.zeros((3, max(n, 5)))
        self._scales[0, :n], self._scales[1, :n] = self.gain, self.offset
        self._scales[2, :5] = (
            s.torque_noise_nm,
            s.torque_resolution_nm,
            s.encoder_resolution_rad,
            s.velocity_noise_rad_s if self._drive else 0.0,
            self.dt,
        )
        self._draws = (n if s.torque_noise_nm else 0) + (n if self._drive and s.velocity_noise_rad_s else 0)
        self._noise = np.zeros((NOISE_BLOCK, self._draws))
        self._row = NOISE_BLOCK  # used up: the first sample draws a block

    def reset(
        self, rng: np.random.Generator, horizon_s: float, instance_rng: np.random.Generator | None = None
    ) -> tuple[Fault, ...]:
        """Draw this episode's offsets, gains and fault schedule over ``horizon_s`` seconds.

        Offsets and gains belong to the sensor itself: drawn from ``instance_rng`` when given (the same
        physical robot in several episodes), else from ``rng``; noise and faults always from ``rng``."""
        s, n = self.spec, self.dof
        self._rng = rng
        own = rng if instance_rng is None else instance_rng
        self.offset = own.uniform(-s.torque_offset_nm, s.torque_offset_nm, n)
        self.gain = 1.0 + own.uniform(-s.torque_gain_error, s.torque_gain_error, n)
        self.faults = self._schedule(rng, horizon_s)
        self._windows = self._fault_windows()
        self._last, self._stuck, self._q_prev = {}, {}, None
        self._pack()
        return self.faults

    def _schedule(self, rng: np.random.Generator, horizon_s: float) -> tuple[Fault, ...]:
        f = self.spec.faults
        count = rng.poisson(f.rate_per_s * horizon_s) if f.rate_per_s else 0
        faults = []
        for t in np.sort(rng.uniform(0.0, horizon_s, count)):
            kind = f.kinds[rng.integers(len(f.kinds))]
            channel = "all" if kind == "dropout" else CHANNELS[rng.integers(len(CHANNELS))]
            joint = -1 if kind == "dropout" else int(rng.integers(self.dof))
            duration = self.dt if kind == "spike" else float(rng.uniform(*f.duration_s))
            if kind == "spike":
                magnitude = (f.spike_nm if channel == "tau" else f.spike_rad) * rng.choice([-1.0, 1.0])
            elif kind == "drift":
                magnitude = (f.drift_nm_per_s if channel == "tau" else f.spike_rad) * rng.choice([-1.0, 1.0])
            else:
                magnitude = 0.0
            faults.append(Fault(kind, channel, joint, float(t), duration, float(magnitude)))
        return tuple(faults)

    def fault_spans(self) -> tuple[tuple[str, str, float, float], ...]:
        """Ground truth of this episode's injected faults: (kind, channel, first, end) per fault that acts
        on some sample, in s (sample k at t = k dt; ``end`` = the last such sample + dt), in schedule
        order."""
        return tuple(
            (f.kind, f.channel, float(a * self.dt), float(b * self.dt))
            for f, (a, b) in zip(self.faults, self._windows, strict=True)
            if b > a
        )

    def _fault_windows(self) -> np.ndarray:
        """Per fault, the samples [a, b) (sample k at t = k dt) on which `_inject` does more than add a
        settled drift's constant: the fault acts (`_acts`), or a drift ramps. The same float tests as
        `_inject`, sample by sample around the fault; (0, 0) where no sample meets them."""
        windows = np.zeros((len(self.faults), 2), dtype=np.int64)
        dt = self.dt
        for i, f in enumerate(self.faults):
            first = max(0, math.floor((f.t_start - 1e-9) / dt) - 1)
            end = math.ceil((f.t_start + max(f.duration, dt)) / dt) + 2
            special = [
                k
                for k in range(first, end)
                if self._acts(f, k * dt)
                or (f.kind == "drift" and k * dt >= f.t_start and k * dt - f.t_start < f.duration)
            ]
            if special:
                windows[i] = special[0], special[-1] + 1
        return windows

    def clean_samples(self, k: int, limit: int) -> int:
        """How many of the samples k + 1, ..., k + ``limit``, in a row from k + 1, no fault changes except
        by the constants of settled drifts (`settled_drift`): the samples that a compiled block may take."""
        m = limit
        for a, b in self._windows:
            if b <= k + 1 or a >= b:
                continue
            if a <= k + 1:
                return 0
            m = min(m, int(a) - k - 1)
        return m

    def settled_drift(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The drifts whose ramp is over by sample k, in fault order: (channel row, joint) pairs (rows
        q, dq, tau) and the constant each adds, ``magnitude * duration`` (`_add_settled_drift`)."""
        rows = [
            (CHANNELS.index(f.channel), f.joint, f.magnitude * f.duration)
            for f, (_, b) in zip(self.faults, self._windows, strict=True)
            if f.kind == "drift" and b <= k
        ]
        where = np.array([r[:2] for r in rows], dtype=np.int64).reshape(-1, 2)
        return where, np.array([r[2] for r in rows], dtype=float)

    def skipped_to(self, t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> None:
        """The state that `read` leaves, after a compiled block whose last sample (at ``t``) measured
        ``q``, ``dq``, ``tau`` (the block's samples are clean: `clean_samples`): the last values a dropout
        repeats, the previous encoder reading, no stuck value of a fault that no longer acts."""
        self._q_prev = q
        if self.faults:
            self._last = {"q": q.copy(), "dq": dq.copy(), "tau": tau.copy()}
            for i in [i for i in self._stuck if not self._acts(self.faults[i], t)]:
                del self._stuck[i]

    def read(self, t: float, q: np.ndarray, dq: np.ndarray, tau_J: np.ndarray) -> dict[str, np.ndarray]:
        """Measured ``q`` (rad), ``dq`` (rad/s) and ``tau`` (N m) at time ``t`` from the true values."""
        n = self.dof
        if _is_vector(q, n) and _is_vector(dq, n) and _is_vector(tau_J, n):
            out = self._sample(q, dq, tau_J)
        else:
            out = self._sample_numpy(q, dq, tau_J)
        if self.faults:
            self._inject(t, out)
            self._last = {k: v.copy() for k, v in out.items()}  # what a dropout repeats
        return out

    def _noise_row(self) -> int:
        """The row of the noise block for the next sample (a new block drawn when one is used up)."""
        row = self._row
        if row == NOISE_BLOCK:
            if self._draws:
                self._rng.standard_normal(out=self._noise)
            row = 0
        self._row = row + 1
        return row

    def _sample(self, q: np.ndarray, dq: np.ndarray, tau_J: np.ndarray) -> dict[str, np.ndarray]:
        """The sample before faults, compiled (`_measure`): new arrays, the inputs are not kept."""
        row = self._noise_row()
        q_prev = self._q_prev
        out = np.empty((3, self.dof))
        mode = 0 if self._drive else (2 if q_prev is None else 1)
        _measure(
            tau_J, q, dq, self._noise, row, self._scales, out[0] if q_prev is None else q_prev, mode, out
        )
        q_meas, dq_meas, tau = out
        self._q_prev = q_meas
        return {"q": q_meas, "dq": dq_meas, "tau": tau}

    def _sample_numpy(self, q, dq, tau_J) -> dict[str, np.ndarray]:
        """The sample before faults in numpy (any array-like input); `_sample` is its compiled form. The
        noise from the same block (a sample's torque noise, then its velocity noise, as
        ``rng.normal(0, s, n)`` forms them from its standard normals)."""
        s, n = self.spec, self.dof
        z = self._noise[self._noise_row()]
        tau = self.gain * tau_J + self.offset
        if s.torque_noise_nm:
            tau = tau + (0.0 + s.torque_noise_nm * z[:n])
            z = z[n:]
        tau = _quantise(tau, s.torque_resolution_nm)
        q_meas = _quantise(np.array(q, dtype=float), s.encoder_resolution_rad)
        if s.velocity == "difference":
            dq_meas = np.zeros(self.dof) if self._q_prev is None else (q_meas - self._q_prev) / self.dt
        else:
            dq_meas = np.array(dq, dtype=float)
            if s.velocity_noise_rad_s:
                dq_meas = dq_meas + (0.0 + s.velocity_noise_rad_s * z[:n])
        self._q_prev = q_meas
        return {"q": q_meas, "dq": dq_meas, "tau": tau}

    def active_faults(self, t: float) -> list[Fault]:
        """Faults acting at time ``t`` (a fault acts on [t_start, t_start + duration))."""
        return [f for f in self.faults if self._acts(f, t)]

    def _acts(self, f: Fault, t: float) -> bool:
        return f.t_start - 1e-9 <= t < f.t_start + max(f.duration, self.dt) - 1e-9

    def _inject(self, t: float, out: dict[str, np.ndarray]) -> None:
        for i, f in enumerate(self.faults):
            if f.kind == "drift" and t >= f.t_start:
                out[f.channel][f.joint] += f.magnitude * min(t - f.t_start, f.duration)
                continue
            if not self._acts(f, t):
                self._stuck.pop(i, None)
                continue
            if f.kind == "dropout" and self._last:
                for k in out:
                    out[k][:] = self._last[k]
            elif f.kind == "stuck":
                value = self._stuck.setdefault(i, out[f.channel][f.joint])
                out[f.channel][f.joint] = value
            elif f.kind == "spike":
                out[f.channel][f.joint] += f.magnitude
            elif f.kind == "nan":
                out[f.channel][f.joint] = np.nan
