"""Simulation against reality: the franka-touch logs beside a simulation of the same situation.

    python scripts/real_vs_sim.py --out runs/real_vs_sim.md [--sensors ideal,realistic,...]
        [--model-errors exact,moderate] [--omega-n 30] [--workers 2] [--seed 0]

Real side (the ``real-v0`` files, `bdob_gym.benchmark.real`): a real Franka Panda at 200 Hz holding one
pose while a person touches it, 8 files of 15 glove-labelled touches. Measured per joint, by the same
functions for both sides (`measure`):

- the raw noise at rest: std of the measured torque and velocity on the label-free stretches
  (`bdob_gym.logs.scoring.stretches`, rows more than 1 s from any label), each about its stretch's mean;
- the detectors' floor there: mean, std and 99.9th percentile of |y| of ``rob``, ``bdob`` and ``bdob``
  with U = 20 rad/s, evaluated on each stretch as the calibration evaluates it (valid samples only);
- the thresholds calibrated on the free stretches of all 8 files (`scoring.calibrate_logs`);
- the detection rate under the real-v0 protocol (leave one file out: `real._calibrated`, `real._score`,
  `bdob_gym.logs.scoring.pool`), and per joint the share of touches during whose detection window (onset
  to end + 0.1 s, at most 1 s) that joint's signal exceeded its threshold;
- the touches: per touch the joint torque at the row of largest |tau - tau_rest| in the label (tau_rest:
  the file's median over unlabelled rows), Franka's own estimate there, and the arm's deflection.

Simulated side: ``franka_panda`` (Gaz et al.'s identified dynamics) holding the logs' rest pose (mean q of
the unlabelled rows) at 1 kHz, decimated to the logs' 200 Hz (every 5th sample; no ``tau_cmd``, as the logs
have none). Simulated log i replays real file i: the same duration and labels, and for each touch a
point force at one link's centre of mass whose joint torques J^T F fit the real touch's peak (least
squares over the links, the best-fitting link taken), scaled over time by the real touch's own profile
(its torque projected on the peak, linear between the log's fresh rows) from ``EXTEND_S`` before its label
to ``EXTEND_S`` after it, with 20 ms raised-cosine tapers at the ends. All 8 simulated logs of a
configuration share one physical robot (``plant_seed``: sensor offsets, gains and model error), as the 8
real files do. Sensors: every entry of `bdob_gym.simulation.sensors.PRESETS` and ``measured`` (a `SensorSpec`
measured from the logs here, `propose_preset`), optionally with ``+stale`` (the 200 Hz rows that real file
i repeats, about half of them, held at the previous row in simulated log i too), ``+drift`` (a torque
offset drawn anew per log, as the real files' rest offsets differ) and ``+stick`` (a torque step at the
end of the first touch, as on the real joint 5), see `parse_sensor`.

The report (``--out``, markdown) starts with the command line that produced it, then puts real and every
simulated configuration side by side per joint, says for each quantity which configuration comes
closest, and gives the proposed preset's dataclass arguments.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import shlex
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bdob_gym import robots
from bdob_gym.benchmark import matching, real
from bdob_gym.detectors import StopRule
from bdob_gym.logs import clean, scoring
from bdob_gym.logs.read import Log
from bdob_gym.nominal import NominalModel
from bdob_gym.robots.robot import Robot
from bdob_gym.simulation import sensors
from bdob_gym.truth import Recording

ROBOT = "franka_panda"
DETECTORS: tuple[tuple[str, str, dict], ...] = (
    ("rob", "rob", {}),
    ("bdob", "bdob", {}),
    ("bdob U=20", "bdob", {"U": 20.0}),
)
"""(label, detector spec, parameters) of the detectors compared."""
CONTROL_DT_S = 1e-3
DECIMATE = 5
"""Simulated 1 kHz samples per log row: the detectors see 5 ms steps, as on the real logs."""
EXTEND_S = 0.2
"""A simulated touch's force runs this long beyond each end of its label (at most to the midpoint to the
neighbouring touch), on the real touch's own profile: the glove's label starts after and ends before the
hand's torque (just outside the labels 7 % and 15 % of the peak remain, median over the touches), and in
the 0.35 s between touches the hand does not quite let go. Without it the simulated touches would not
mask one another as the real ones do (every real touch that the real-v0 protocol misses is masked: the
alarm is still on at its onset)."""
FORCE_BLOCK = 10
"""Control steps over which a simulated touch's force is held: 10 ms, the real profile's own resolution (the
logger refreshes about every other 5 ms row)."""
TAPER_S = 0.02
"""Raised-cosine ramp at each end of a simulated touch's force, so that no step enters the plant."""
FORCE_BODIES = ("link1", "link2", "link3", "link4", "link5", "link6", "link7", "hand")
MARGIN, THRESHOLD_FLOOR = 0.25, 1e-3
"""`scoring.calibrate_logs`'s defaults: thresholds 25 % above the peak, at least 1e-3."""
CLOSE_FACTOR = 1.5
"""A simulated magnitude within this factor of the real one on every joint counts as matching."""
CLOSE_SHARE = 0.1
"""A simulated share or rate within this of the real one (on every joint) counts as matching."""


# -- measurement (the same for real and simulated logs) ----------------------------------------------------
def fresh_rows(rec: Recording) -> np.ndarray:
    """Rows that are not an exact repeat of the previous row's q, q' and tau (the franka logger repeats
    about half of its 200 Hz rows: the state was not refreshed between two reads)."""
    same = np.all(
        (rec.q[1:] == rec.q[:-1]) & (rec.dq[1:] == rec.dq[:-1]) & (rec.tau[1:] == rec.tau[:-1]), axis=1
    )
    return np.concatenate([[True], ~same])


def part(rec: Recording, s: slice) -> Recording:
    return Recording(t=rec.t[s], q=rec.q[s], dq=rec.dq[s], tau=rec.tau[s], tau_cmd=None)


def touches(log: Log) -> list[tuple[int, int]]:
    """Labelled touches as row ranges [start, stop)."""
    edges = np.diff(np.concatenate([[0], log.contact.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def rest(log: Log) -> tuple[np.ndarray, np.ndarray]:
    """The file's rest torque and pose: medians over the unlabelled rows (NaN samples of a sensor fault
    left out)."""
    free = ~log.contact
    return np.nanmedian(log.recording.tau[free], axis=0), np.nanmedian(log.recording.q[free], axis=0)


def touch_peaks(log: Log) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per touch (k, n): tau - tau_rest at the label's row of largest norm, Franka's estimate there (NaN
    without one), max |q - q_rest| over the label (rad), and the peak row's index."""
    rec = log.recording
    tau_rest, q_rest = rest(log)
    ext = rec.tau - tau_rest
    vendor_rest = None if log.tau_vendor is None else np.median(log.tau_vendor[~log.contact], axis=0)
    peak, vendor, deflection, rows = [], [], [], []
    for a, b in touches(log):
        k = a + int(np.nanargmax(np.linalg.norm(ext[a:b], axis=1)))
        peak.append(ext[k])
        vendor.append(
            np.full(rec.q.shape[1], np.nan) if vendor_rest is None else log.tau_vendor[k] - vendor_rest
        )
        deflection.append(np.nanmax(np.abs(rec.q[a:b] - q_rest), axis=0))
        rows.append(k)
    return np.array(peak), np.array(vendor), np.array(deflection), np.array(rows)


@dataclass
class Measured:
    """What `measure` finds on one set of logs (arrays per joint unless said)."""

    name: str
    tau_std: np.ndarray
    dq_std: np.ndarray
    floor: dict[str, np.ndarray] = field(default_factory=dict)
    """label -> (3, n): mean, std and 99.9th percentile of |y| on the free stretches."""
    thresholds: dict[str, np.ndarray] = field(default_factory=dict)
    pooled: dict[str, dict] = field(default_factory=dict)
    per_joint: dict[str, np.ndarray] = field(default_factory=dict)
    """label -> (n,): share of touches whose window holds a valid sample above the joint's threshold."""
    masked: dict[str, int] = field(default_factory=dict)
    """label -> touches whose alarm was already on at the onset (`bdob_gym.benchmark.matching`)."""
    touch_dtau: np.ndarray | None = None
    touch_vendor: np.ndarray | None = None
    touch_true: np.ndarray | None = None
    deflection: np.ndarray | None = None
    note: str = ""
    wall_s: float = 0.0


def floor_stats(robot: Robot, logs_: list[Log], spec: str, params: dict) -> np.ndarray:
    """Mean, std and 99.9th percentile of |y| of detector ``spec`` over the free stretches' valid samples,
    each stretch evaluated alone, as `scoring.calibrate_logs` evaluates it."""
    ys = []
    for log in logs_:
        det = scoring.make_for_log(spec, robot, log.period_s, params)
        for s in scoring.stretches(log):
            result = det.evaluate(part(log.recording, s))
            ys.append(result.signal[result.fault == ""])
    y = np.concatenate(ys)
    return np.array([y.mean(axis=0), y.std(axis=0), np.percentile(np.abs(y), 99.9, axis=0)])


def per_joint_hits(det, log: Log) -> tuple[np.ndarray, int, int]:
    """Touches of ``log`` during whose detection window each joint's |y| exceeded its threshold at a
    valid sample (`bdob_gym.benchmark.matching`: onset to end + AFTER_S, at most MAX_WINDOW_S), the
    number of touches, and how many of them the matching counts as masked."""
    result = det.evaluate(log.recording)
    fault = result.fault != ""
    above = (np.abs(result.signal) > det.thresholds) & ~fault[:, None]
    t = log.recording.t
    hits = np.zeros(above.shape[1], dtype=int)
    contacts = scoring.contacts_from_labels(t, log.contact, log.interaction)
    for c in contacts:
        end = min(c.end + matching.AFTER_S, c.onset + matching.MAX_WINDOW_S)
        window = (t >= c.onset) & (t <= end)
        hits += np.any(above[window], axis=0)
    masked = sum(matching.match(t, result.alarm, fault, contacts).masked)
    return hits, len(contacts), masked


def fold_rules(robot: Robot, logs_: list[Log], spec: str, params: dict) -> list[StopRule]:
    """The stop rule of each leave-one-out fold: what `real._calibrated` gives on the other files, from
    each file's own calibration peak (`scoring.calibrate_logs` takes the max over files of the peaks and
    then the margin, so the peaks of single files combine exactly), each file evaluated once instead of
    seven times."""
    peaks = []
    for log in logs_:
        try:
            cal, _ = scoring.calibrate_logs([spec], robot, [log], params={spec: params}, guard_s=real.GUARD_S)
            peaks.append(cal[0].peak)
        except scoring.ScoreError:  # no free stretch in this file: it adds nothing to a calibration
            peaks.append(None)
    rules = []
    for fold in range(len(logs_)):
        others = [p for i, p in enumerate(peaks) if i != fold and p is not None]
        rules.append(StopRule(thresholds=np.maximum((1 + MARGIN) * np.max(others, axis=0), THRESHOLD_FLOOR)))
    return rules


def measure(robot: Robot, logs_: list[Log], name: str) -> Measured:
    """Every quantity of the module docstring on ``logs_`` (real or simulated alike)."""
    start = time.perf_counter()
    tau_dev, dq_dev = [], []
    for log in logs_:
        rec = log.recording
        for s in scoring.stretches(log):
            tau_dev.append(rec.tau[s] - rec.tau[s].mean(axis=0))
            dq_dev.append(rec.dq[s] - rec.dq[s].mean(axis=0))
    out = Measured(
        name, np.nanstd(np.concatenate(tau_dev), axis=0), np.nanstd(np.concatenate(dq_dev), axis=0)
    )
    for label, spec, params in DETECTORS:
        out.floor[label] = floor_stats(robot, logs_, spec, params)
        rule, _ = real._calibrated(spec, robot, logs_, params)
        out.thresholds[label] = rule.thresholds
        rows, hits, n, masked = [], np.zeros(robot.dof, dtype=int), 0, 0
        for fold, rule in enumerate(fold_rules(robot, logs_, spec, params)):
            test = logs_[fold]
            rows += real._score(spec, robot, rule, [test], params)
            det = scoring.make_for_log(spec, robot, test.period_s, params)
            det.stop = rule
            h, k, mk = per_joint_hits(det, test)
            hits, n, masked = hits + h, n + k, masked + mk
        out.pooled[label] = scoring.pool(rows, label)
        out.per_joint[label] = hits / n
        out.masked[label] = masked
    peaks = [touch_peaks(log) for log in logs_]
    out.touch_dtau = np.concatenate([p[0] for p in peaks])
    out.touch_vendor = np.concatenate([p[1] for p in peaks])
    out.deflection = np.concatenate([p[2] for p in peaks])
    out.wall_s = time.perf_counter() - start
    return out


# -- the preset the logs imply -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Proposal:
    """A `SensorSpec` measured from the logs, with the per-joint values its scalar fields summarise."""

    spec: sensors.SensorSpec
    noise_nm: np.ndarray
    resolution_nm: np.ndarray
    offset_nm: np.ndarray
    velocity_noise: np.ndarray
    offset_spread: np.ndarray
    """Std over the files of each joint's offset on the free stretch before the first touch, N m (the
    per-recording part of the offset; files that begin with a touch left out)."""
    stick_step: np.ndarray
    """Std over the same files of the torque's step from that stretch to the middle of the gap after the
    first touch, N m: the joint torque does not come back after a touch (joint 5: +0.42, +0.63, -0.23 N m
    in three files, then steady), which link-side friction holding the link would give; the gap's
    residual touch torque on joints 1-4 is in it too."""
    stale_share: float


def grid_step(values: np.ndarray) -> float:
    """The quantisation step of one channel: the mean of the smallest class of spacings between its
    distinct values (the franka torques sit on a slightly uneven grid: 0.0238 and 0.0278 N m alternate)."""
    d = np.diff(np.unique(values))
    d = d[d > 1e-9]
    small = d[d < 1.5 * d.min()]
    return float(small.mean())


def propose_preset(robot: Robot, logs_: list[Log]) -> Proposal:
    """Torque noise (fresh rows of the free stretches, the quantisation's own step^2/12 taken out),
    resolution, rest offset (median tau - G(q_rest) per joint and file, averaged over the files: the
    sensor offset and the identified model's gravity error together, which one pose cannot tell apart)
    and the drive's velocity noise. `SensorSpec`'s fields are scalars: the median over joints for noise
    and resolution; for the offset the half-width whose U(-o, o) has the measured mean |offset|. Beside
    it, what no `SensorSpec` field holds: the offset's spread over the files and its step at the first
    touch (`Proposal`), and the share of repeated rows."""
    n = robot.dof
    nominal = NominalModel(robot)
    tau_dev, dq_dev, offsets, fresh_share, before, steps = [], [], [], [], [], []
    for log in logs_:
        rec = log.recording
        fresh = fresh_rows(rec)
        fresh_share.append(fresh.mean())
        for s in scoring.stretches(log):
            keep = fresh[s]
            tau_dev.append(rec.tau[s][keep] - rec.tau[s][keep].mean(axis=0))
            dq_dev.append(rec.dq[s][keep] - rec.dq[s][keep].mean(axis=0))
        tau_rest, q_rest = rest(log)
        G = nominal.terms(q_rest, np.zeros(n)).G
        offsets.append(tau_rest - G)
        ranges, free = touches(log), scoring.stretches(log)
        if free and len(ranges) > 1 and free[0].stop <= ranges[0][0]:
            lead = np.median(rec.tau[free[0]], axis=0)
            middle = (ranges[0][1] + ranges[1][0]) // 2
            before.append(lead - G)
            steps.append(np.median(rec.tau[middle - 5 : middle + 5], axis=0) - lead)
    tau_all = np.concatenate([log.recording.tau for log in logs_])
    resolution = np.array([grid_step(tau_all[:, j]) for j in range(n)])
    total = np.concatenate(tau_dev).std(axis=0)
    noise = np.sqrt(np.maximum(total**2 - resolution**2 / 12, 0.0))
    offset = np.mean(offsets, axis=0)
    velocity_noise = np.concatenate(dq_dev).std(axis=0)
    spec = sensors.SensorSpec(
        torque_offset_nm=round(2 * float(np.mean(np.abs(offset))), 3),
        torque_gain_error=sensors.PRESETS["realistic"].torque_gain_error,  # not measurable at rest
        torque_noise_nm=round(float(np.median(noise)), 4),
        torque_resolution_nm=round(float(np.median(resolution)), 4),
        encoder_counts=0,  # the logged q has no visible grid: steps of 1e-11 rad occur
        velocity="drive",
        velocity_noise_rad_s=round(float(np.median(velocity_noise)), 5),
    )
    return Proposal(
        spec,
        noise,
        resolution,
        offset,
        velocity_noise,
        np.std(before, axis=0, ddof=1),
        np.std(steps, axis=0, ddof=1),
        1.0 - float(np.mean(fresh_share)),
    )


# -- simulated touches -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Touch:
    """One simulated touch: a force ``force`` (N, world) at ``body``'s centre of mass, scaled by ``scale``
    sampled at ``times`` (s, linear between), on [onset, end); labelled on [label_onset, label_end)."""

    onset: float
    end: float
    label_onset: float
    label_end: float
    body: str
    force: np.ndarray
    tau_applied: np.ndarray
    """J^T F at the rest pose, N m per joint: the external torque at scale 1."""
    times: np.ndarray
    scale: np.ndarray
    fit_residual: float

    def scale_at(self, t: float) -> float:
        if not self.onset <= t < self.end:
            return 0.0
        ramp = min(1.0, (t - self.onset) / TAPER_S, (self.end - t) / TAPER_S)
        return float(np.interp(t, self.times, self.scale)) * 0.5 * (1 - math.cos(math.pi * ramp))


@dataclass(frozen=True)
class Schedule:
    """What simulated log i replays of real file i."""

    duration_s: float
    touches: tuple[Touch, ...]
    stale_t: np.ndarray
    """Times (s) of the real rows that repeat their predecessor."""


def link_jacobians(robot: Robot, q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per candidate body: its centre of mass's translational Jacobian (3, n) at ``q``, and the point."""
    import mujoco

    from bdob_gym.robots.scene import build_scene

    scene = build_scene(robot)
    model = scene.model
    data = mujoco.MjData(model)
    data.qpos[scene.qpos_adr] = q
    mujoco.mj_forward(model, data)
    out = {}
    for name in FORCE_BODIES:
        b = model.body(name).id
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jac(model, data, jacp, jacr, data.xipos[b], b)
        out[name] = (jacp[:, scene.dof_adr], data.xipos[b].copy())
    return out


def fit_force(jacobians: dict, tau_ext: np.ndarray) -> tuple[str, np.ndarray, float]:
    """The link and world force F whose J^T F is nearest ``tau_ext`` (least squares per link), with the
    relative residual |J^T F - tau_ext| / |tau_ext|."""
    best = None
    for name, (jac, _) in jacobians.items():
        F = np.linalg.lstsq(jac.T, tau_ext, rcond=None)[0]
        residual = float(np.linalg.norm(jac.T @ F - tau_ext) / np.linalg.norm(tau_ext))
        if best is None or residual < best[2]:
            best = (name, F, residual)
    return best


def row_time(rec: Recording, k: int, period_s: float) -> float:
    """The time of row ``k``, one period past the last row for ``k = len``."""
    return float(rec.t[k]) if k < len(rec.t) else float(rec.t[-1]) + period_s


def schedules(logs_: list[Log], jacobians: dict) -> list[Schedule]:
    """One `Schedule` per real file. A touch's external torque is -(tau - tau_rest): the arm holds still,
    so the link-side sensors carry gravity minus what the hand adds (the sign rob's residual gives)."""
    out = []
    for log in logs_:
        rec = log.recording
        fresh = fresh_rows(rec)
        tau_rest, _ = rest(log)
        peaks = touch_peaks(log)[0]
        ranges = touches(log)
        extend = round(EXTEND_S / log.period_s)
        items = []
        for i, ((a, b), peak) in enumerate(zip(ranges, peaks, strict=True)):
            target = -peak
            body, F, residual = fit_force(jacobians, target)
            lo = max(a - extend, (ranges[i - 1][1] + a) // 2 if i else 0)
            hi = min(b + extend, (b + ranges[i + 1][0]) // 2 if i + 1 < len(ranges) else len(rec.t))
            keep = np.flatnonzero(fresh[lo:hi]) + lo
            profile = np.clip((-(rec.tau[keep] - tau_rest)) @ target / (target @ target), 0.0, None)
            items.append(
                Touch(
                    float(rec.t[lo]),
                    row_time(rec, hi, log.period_s),
                    float(rec.t[a]),
                    row_time(rec, b, log.period_s),
                    body,
                    F,
                    jacobians[body][0].T @ F,
                    rec.t[keep],
                    profile,
                    residual,
                )
            )
        out.append(Schedule(float(rec.t[-1]), tuple(items), rec.t[~fresh]))
    return out


# -- simulation --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Config:
    """One simulated configuration: ``sensor`` is ``BASE[+stale][+drift][+stick]`` (see `parse_sensor`)."""

    sensor: str
    model_error: str
    spec: sensors.SensorSpec
    stale: bool
    drift_nm: np.ndarray | None
    """Per joint, std of a torque offset drawn anew for each log (N m), or None."""
    stick_nm: np.ndarray | None
    """Per joint, std of a torque step drawn for each log at the end of its first touch (N m), or None."""
    omega_n: float
    seed: int

    @property
    def name(self) -> str:
        """The report's row name."""
        return f"{self.sensor} / {self.model_error}"


VARIANTS = ("stale", "drift", "stick")


def parse_sensor(name: str) -> tuple[str, set[str]]:
    """``BASE[+stale][+drift][+stick]``: a preset of `bdob_gym.simulation.sensors.PRESETS` or ``measured``;
    ``+stale`` holds the rows that the real file repeats; ``+drift`` adds to each log's torques a constant
    offset drawn from N(0, s_j^2), s_j `Proposal.offset_spread` (the real files' offsets differ, on top of
    the robot's own); ``+stick`` adds from the end of each log's first touch on a step drawn from
    N(0, `Proposal.stick_step`^2). Both are added to the log after the simulation: the hold controller
    does not read the measured torque, so they change nothing but the log."""
    base, *flags = name.split("+")
    if (
        base not in {*sensors.PRESETS, "measured"}
        or not set(flags) <= set(VARIANTS)
        or len(set(flags)) < len(flags)
    ):
        raise ValueError(
            f"unknown sensor {name!r}: expected BASE[+stale][+drift][+stick] with BASE among "
            f"{', '.join([*sensors.PRESETS, 'measured'])}"
        )
    return base, set(flags)


def near(sorted_times: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Distance from each of ``t`` to the nearest of ``sorted_times`` (inf when there is none)."""
    if not len(sorted_times):
        return np.full(len(t), np.inf)
    k = np.searchsorted(sorted_times, t)
    before = np.abs(t - sorted_times[np.maximum(k - 1, 0)])
    after = np.abs(sorted_times[np.minimum(k, len(sorted_times) - 1)] - t)
    return np.minimum(before, after)


def simulate_log(sim, schedule: Schedule, index: int, config: Config):
    """Simulated log ``index`` (a `Log`) replaying ``schedule`` under ``config``, and each touch's peak
    applied |J^T F| (k, n)."""
    seed, plant_seed = 1000 * config.seed + index, config.seed
    n_steps = round(schedule.duration_s / CONTROL_DT_S)
    n = sim.robot.dof
    out = {k: np.zeros((n_steps + 1, n)) for k in ("q", "dq", "tau", "tau_cmd", "true_q", "true_dq")}
    first = sim.reset(seed=seed, plant_seed=plant_seed)
    for k in ("q", "dq", "tau"):
        out[k][0] = getattr(first.signals, k)
    body_id = {name: sim.plant.model.body(name).id for name in FORCE_BODIES}
    true_peak = np.zeros((len(schedule.touches), n))
    k, touch = 0, 0
    while k < n_steps:
        # The force is held over blocks of FORCE_BLOCK steps (its value at the block's middle), each run
        # compiled (`advance_free`, the same arithmetic as `step`, a quarter of the cost of Python steps).
        m = min(FORCE_BLOCK - k % FORCE_BLOCK, n_steps - k)
        t_mid = (k + 0.5 * m) * CONTROL_DT_S
        while touch < len(schedule.touches) and t_mid >= schedule.touches[touch].end:
            touch += 1
        tc = schedule.touches[touch] if touch < len(schedule.touches) else None
        if tc is not None and t_mid >= tc.onset:
            b = body_id[tc.body]
            sim.plant.apply_force(b, sim.plant.data.xipos[b], tc.scale_at(t_mid) * tc.force)
        else:
            sim.plant.clear_forces()
            # free until the block in which the next touch's force begins
            begin = n_steps if tc is None else FORCE_BLOCK * math.floor(tc.onset / CONTROL_DT_S / FORCE_BLOCK)
            m = max(m, min(begin, n_steps) - k)
            tc = None
        free = sim.free_steps(m)
        if free:
            sim.advance_free(free, out, k + 1)
            k += free
        else:  # right after the reset, or a sensor fault ahead: one step in Python
            sample = sim.step()
            k += 1
            for name in ("q", "dq", "tau"):
                out[name][k] = getattr(sample.signals, name)
        if tc is not None:
            true_peak[touch] = np.maximum(true_peak[touch], tc.scale_at(t_mid) * np.abs(tc.tau_applied))
    sim.plant.clear_forces()
    rows = np.arange(0, n_steps + 1, DECIMATE)
    t = rows * CONTROL_DT_S
    q, dq, tau = (out[name][rows].copy() for name in ("q", "dq", "tau"))
    rng = np.random.default_rng((plant_seed, index))
    if config.drift_nm is not None:
        tau += rng.normal(0.0, config.drift_nm)
    if config.stick_nm is not None and schedule.touches:
        tau[t >= schedule.touches[0].label_end] += rng.normal(0.0, config.stick_nm)
    if config.stale:
        # hold the rows that the real file repeats (nearest real row in time)
        held = near(schedule.stale_t, t) < 0.5 * DECIMATE * CONTROL_DT_S
        held[0] = False
        source = np.maximum.accumulate(np.where(held, 0, np.arange(len(t))))
        q, dq, tau = q[source], dq[source], tau[source]
    contact = np.zeros(len(t), dtype=bool)
    for tc in schedule.touches:
        contact |= (t >= tc.label_onset) & (t < tc.label_end)
    period = DECIMATE * CONTROL_DT_S
    time_line = clean.TimeLine(len(t), 0, 0, period, period, period, period, float(t[-1]))
    log = Log(
        path=Path(f"sim/{index}"),
        recording=Recording(t=t, q=q, dq=dq, tau=tau, tau_cmd=None),
        contact=contact,
        interaction=None,
        tau_vendor=None,
        time_line=time_line,
        format="sim",
    )
    return log, true_peak


def run_job(job: tuple[Config, np.ndarray, list[Schedule]] | None) -> Measured:
    """A worker's job: the real logs measured (``None``), or the 8 simulated logs of one configuration."""
    from bdob_gym.control import ControllerGains, Hold
    from bdob_gym.simulation import ArmSimulation

    robot = robots.resolve(ROBOT)
    if job is None:
        measured = measure(robot, real._load(real.REAL_V0, robot), "real")
        print(f"real measured in {measured.wall_s:.1f} s", flush=True)
        return measured
    config, q_pose, plan = job
    start = time.perf_counter()
    horizon = max(s.duration_s for s in plan) + 1.0
    sim = ArmSimulation(
        robot,
        model_error=config.model_error,
        sensors=config.spec,
        trajectory=Hold(q_pose),
        physics="fast",
        gains=ControllerGains(omega_n=config.omega_n),
        horizon_s=horizon,
    )
    logs_, true = [], []
    for i, schedule in enumerate(plan):
        log, peak = simulate_log(sim, schedule, i, config)
        logs_.append(log)
        true.append(peak)
    sim_s = time.perf_counter() - start
    out = measure(robot, logs_, config.name)
    out.touch_true = np.concatenate(true)
    out.wall_s = time.perf_counter() - start
    out.note = f"simulated in {sim_s:.1f} s"
    print(f"{out.name} measured in {out.wall_s:.1f} s", flush=True)
    return out


# -- report ------------------------------------------------------------------------------------------------
def fmt(x: float, digits: int = 3) -> str:
    if not np.isfinite(x):
        return "n/a"
    if x == 0:
        return "0"
    return f"{x:.{digits}g}"


def joint_table(title: str, rows: list[tuple[str, list[str]]], n: int, note: str = "") -> list[str]:
    lines = [f"### {title}", ""]
    if note:
        lines += [note, ""]
    lines += ["| source | " + " | ".join(f"J{j + 1}" for j in range(n)) + " |", "|---" * (n + 1) + "|"]
    lines += [f"| {name} | " + " | ".join(cells) + " |" for name, cells in rows]
    return [*lines, ""]


def closeness(sim_values: np.ndarray, real_values: np.ndarray) -> float:
    """The worst joint's factor between simulated and real (1 = equal), joints where both are below 1e-6
    left out."""
    a, b = np.abs(sim_values), np.abs(real_values)
    keep = (a > 1e-6) | (b > 1e-6)
    if not np.any(keep):
        return 1.0
    ratio = np.maximum(a[keep], 1e-9) / np.maximum(b[keep], 1e-9)
    return float(np.exp(np.max(np.abs(np.log(ratio)))))


def verdicts(measured_real: Measured, sims: list[Measured]) -> list[str]:
    """Per quantity: the closest configuration, how far it is, and every configuration that matches
    (magnitudes: within `CLOSE_FACTOR` on every joint; shares and rates: within `CLOSE_SHARE`)."""
    factors = [
        ("torque noise at rest (std)", lambda m: m.tau_std),
        ("velocity noise at rest", lambda m: m.dq_std),
    ]
    shares = []
    for label, _, _ in DETECTORS:
        factors += [
            (f"{label} floor std", lambda m, lb=label: m.floor[lb][1]),
            (f"{label} floor p99.9", lambda m, lb=label: m.floor[lb][2]),
            (f"{label} thresholds", lambda m, lb=label: m.thresholds[lb]),
        ]
        shares += [
            (
                f"{label} per-joint share above threshold",
                lambda m, lb=label: m.per_joint[lb],
                " on every joint",
            ),
            (f"{label} detection rate", lambda m, lb=label: np.array([m.pooled[lb]["detection_rate"]]), ""),
        ]
    factors.append(("deflection under touch (median)", lambda m: np.nanmedian(m.deflection, axis=0)))
    lines = [
        "| quantity | closest configuration | its distance | matched by |",
        "|---|---|---|---|",
    ]
    rows = [
        (name, get, closeness, f"within {CLOSE_FACTOR:g}x on every joint", "{:.2f}x") for name, get in factors
    ]
    rows += [
        (
            name,
            get,
            lambda a, b: float(np.max(np.abs(a - b))),
            f"within {CLOSE_SHARE:g}{where}",
            "{:.2f}",
        )
        for name, get, where in shares
    ]
    for name, get, distance, rule, form in rows:
        scored = sorted((distance(get(m), get(measured_real)), m.name) for m in sims)
        limit = CLOSE_FACTOR if form.endswith("x") else CLOSE_SHARE
        matched = [nm for d, nm in scored if d <= limit]
        lines.append(
            f"| {name} | {scored[0][1]} | {form.format(scored[0][0])} | "
            f"{', '.join(matched) if matched else 'none'} ({rule}) |"
        )
    return lines


def closed_loop_note(
    measured_real: Measured, sims: list[Measured], specs: dict[str, sensors.SensorSpec]
) -> list[str]:
    """How much of each configuration's torque noise at rest the sensor itself makes: the simulated arm is
    held by a computed-torque controller fed the measured q and q', so the velocity noise comes back as
    torque through the damping gain 3 omega_n M(q); the torque sensor adds its own noise and step."""
    parts = []
    for m in sims:
        spec = specs[m.name]
        own = math.sqrt(spec.torque_noise_nm**2 + spec.torque_resolution_nm**2 / 12)
        if own > 0:
            ratio = m.tau_std[:4] / own
            parts.append(f"{m.name} {ratio.min():.1f}-{ratio.max():.1f}x")
    if not parts:
        return []
    return [
        "Measured torque noise at rest on joints 1-4 over the sensor's own (noise and quantisation): "
        + ", ".join(parts)
        + ". Above 1 the rest is the hold controller's answer to the velocity noise (computed torque fed "
        "the measured q and q', damping 3 omega_n M(q)); no sensor preset removes it without removing the "
        "velocity noise the detectors see, and a lower omega_n (--omega-n) trades it for deflection under "
        "touch. On the real arm the torque noise is "
        + ", ".join(fmt(v, 2) for v in measured_real.tau_std[:4])
        + " N m on joints 1-4.",
    ]


def spec_args(spec: sensors.SensorSpec) -> str:
    return (
        "SensorSpec(\n"
        f"    torque_offset_nm={spec.torque_offset_nm!r},\n"
        f"    torque_gain_error={spec.torque_gain_error!r},\n"
        f"    torque_noise_nm={spec.torque_noise_nm!r},\n"
        f"    torque_resolution_nm={spec.torque_resolution_nm!r},\n"
        f"    encoder_counts={spec.encoder_counts!r},\n"
        f"    velocity={spec.velocity!r},\n"
        f"    velocity_noise_rad_s={spec.velocity_noise_rad_s!r},\n"
        ")"
    )


def report(
    command: str,
    measured_real: Measured,
    sims: list[Measured],
    proposal: Proposal,
    plan: list[Schedule],
    q_pose: np.ndarray,
    omega_n: float,
    wall_s: float,
    workers: int,
    specs: dict[str, sensors.SensorSpec],
) -> str:
    """The markdown report; ``specs``: each simulated row's `SensorSpec` by row name."""
    n = len(q_pose)
    everyone = [measured_real, *sims]
    fits = np.array([tc.fit_residual for s in plan for tc in s.touches])
    forces = np.array([np.linalg.norm(tc.force) for s in plan for tc in s.touches])
    bodies, counts = np.unique([tc.body for s in plan for tc in s.touches], return_counts=True)
    lines = [
        "# Simulation against reality: franka-touch logs and their simulation",
        "",
        "```",
        command,
        "```",
        "",
        f"Wall time {wall_s:.0f} s with {workers} worker(s). Written by `scripts/real_vs_sim.py` (its "
        "docstring states every measurement). Real: the 8 `real-v0` files (120 touches), nominal model "
        f"`{ROBOT}`. Simulated: `{ROBOT}` holding q = [{', '.join(f'{v:.4f}' for v in q_pose)}] rad (the "
        f"logs' rest pose), computed-torque hold at omega_n = {omega_n:g} rad/s, 1 kHz decimated to 200 Hz, "
        "each simulated log replaying one real file's touches (timing, profile, fitted force); the 8 "
        "simulated logs of a configuration are one physical robot. Rows `sensor / model error`.",
        "",
        f"Touch forces fitted: point forces of {fmt(forces.min())}-{fmt(forces.max())} N (median "
        f"{fmt(np.median(forces))} N) at the centre of mass of "
        + ", ".join(f"{b} ({c})" for b, c in zip(bodies, counts, strict=True))
        + f"; relative residual of J^T F against the real peak torque: median {np.median(fits):.3f}, max "
        f"{fits.max():.3f}. Real rows that repeat the previous row exactly (logger did not refresh): "
        f"{proposal.stale_share:.1%}.",
        "",
        "## Detection (real-v0 protocol: leave one file out, thresholds 25 % above the peak of 7 files' free "
        "stretches)",
        "",
        "Cells: detected / touches (rate), masked (alarm already on at the onset), false alarms.",
        "",
        "| source | " + " | ".join(f"{lb}" for lb, _, _ in DETECTORS) + " |",
        "|---" * (len(DETECTORS) + 1) + "|",
    ]
    for m in everyone:
        cells = []
        for lb, _, _ in DETECTORS:
            r = m.pooled[lb]
            cells.append(
                f"{r['detected']}/{r['collisions']} ({r['detection_rate']:.3f}), masked {m.masked[lb]}, "
                f"FA {r['false_alarms']}"
            )
        lines.append(f"| {m.name} | " + " | ".join(cells) + " |")
    lines += ["", "## Per joint", ""]
    lines += joint_table(
        "Measured torque at rest: std (N m)",
        [(m.name, [fmt(v) for v in m.tau_std]) for m in everyone],
        n,
        "Free stretches, about each stretch's mean, all rows (the real files' repeated rows included).",
    )
    lines += joint_table(
        "Measured velocity at rest: std (rad/s)", [(m.name, [fmt(v) for v in m.dq_std]) for m in everyone], n
    )
    for label, _, _ in DETECTORS:
        lines += joint_table(
            f"{label} on the free stretches: mean / std / p99.9 of |y| (N m)",
            [
                (m.name, [f"{v[0]:+.2f} / {fmt(v[1], 2)} / {fmt(v[2], 2)}" for v in m.floor[label].T])
                for m in everyone
            ],
            n,
        )
    for label, _, _ in DETECTORS:
        lines += joint_table(
            f"{label} thresholds calibrated on all 8 files (N m)",
            [(m.name, [fmt(v) for v in m.thresholds[label]]) for m in everyone],
            n,
        )
    for label, _, _ in DETECTORS:
        lines += joint_table(
            f"{label}: share of touches above the joint's threshold in the detection window (leave one out)",
            [(m.name, [f"{v:.2f}" for v in m.per_joint[label]]) for m in everyone],
            n,
        )
    touch_rows = [
        ("real: tau - tau_rest", measured_real.touch_dtau),
        ("real: Franka's estimate", measured_real.touch_vendor),
    ]
    if sims:
        touch_rows += [
            (f"sim applied J^T F ({sims[0].name})", sims[0].touch_true),
            (f"sim: tau - tau_rest ({sims[0].name})", sims[0].touch_dtau),
        ]
    lines += joint_table(
        "Touch torque per joint: 5th percentile / median / max over touches of |peak| (N m)",
        [
            (
                name,
                [
                    f"{fmt(a, 2)} / {fmt(b, 2)} / {fmt(c, 2)}"
                    for a, b, c in np.nanpercentile(np.abs(v), [5, 50, 100], axis=0).T
                ],
            )
            for name, v in touch_rows
        ],
        n,
        "Peak: the label's row of largest |tau - tau_rest|; the simulated applied torque is its max over "
        "the touch.",
    )
    lines += joint_table(
        "Deflection under touch: median / max over touches of max |q - q_rest| (mrad)",
        [
            (
                m.name,
                [
                    f"{fmt(1e3 * a, 2)} / {fmt(1e3 * b, 2)}"
                    for a, b in zip(
                        np.nanmedian(m.deflection, axis=0), np.nanmax(m.deflection, axis=0), strict=True
                    )
                ],
            )
            for m in everyone
        ],
        n,
    )
    lines += ["## Where simulation and reality differ", ""]
    lines += verdicts(measured_real, sims) if sims else ["(no simulated configuration)"]
    lines += ["", *closed_loop_note(measured_real, sims, specs)]
    p = proposal
    lines += [
        "",
        "## Preset measured from the logs (`measured`)",
        "",
        "```python",
        spec_args(p.spec),
        "```",
        "",
        "Per joint (the scalar fields above summarise them; `SensorSpec` has no per-joint fields):",
        "",
        "| quantity | " + " | ".join(f"J{j + 1}" for j in range(n)) + " |",
        "|---" * (n + 1) + "|",
        "| torque noise std, quantisation removed (N m) | " + " | ".join(fmt(v) for v in p.noise_nm) + " |",
        "| torque quantisation step (N m) | " + " | ".join(fmt(v) for v in p.resolution_nm) + " |",
        "| rest offset tau - G(q) (N m) | " + " | ".join(f"{v:+.3f}" for v in p.offset_nm) + " |",
        "| velocity noise std (rad/s) | " + " | ".join(fmt(v) for v in p.velocity_noise) + " |",
        "| offset spread over the files before the first touch, std (N m) | "
        + " | ".join(fmt(v) for v in p.offset_spread)
        + " |",
        "| offset step at the first touch, std over the files (N m) | "
        + " | ".join(fmt(v) for v in p.stick_step)
        + " |",
        "",
        f"Rows repeated by the logger: {p.stale_share:.1%} (`measured+stale` replays each file's pattern; "
        "`SensorSpec` has no field for it). Gain error is not measurable at rest (kept at `realistic`'s); "
        "the logged q shows no quantisation grid (`encoder_counts=0`).",
        "",
        "Run times: "
        + ", ".join(
            f"{m.name} {m.wall_s:.0f} s ({m.note})" if m.note else f"{m.name} {m.wall_s:.0f} s"
            for m in everyone
        )
        + ".",
        "",
    ]
    return "\n".join(lines)


def parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="markdown report to write")
    ap.add_argument(
        "--sensors",
        default=",".join([*sensors.PRESETS, "measured", "measured+stale", "measured+stale+drift+stick"]),
        help="sensors, comma-separated: BASE[+stale][+drift][+stick] (BASE: a "
        "bdob_gym.simulation.sensors preset or 'measured'; see parse_sensor)",
    )
    ap.add_argument("--model-errors", default="exact,moderate", help="model error presets, comma-separated")
    ap.add_argument("--omega-n", type=float, default=30.0, help="hold controller bandwidth, rad/s")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0, help="plant seed; log i uses 1000 seed + i")
    args = ap.parse_args(argv)
    for name in args.sensors.split(","):
        try:
            parse_sensor(name)
        except ValueError as exc:
            ap.error(str(exc))
    from bdob_gym.simulation import model_error

    for name in args.model_errors.split(","):
        if name not in model_error.PRESETS:
            ap.error(f"unknown model error preset {name!r}; known: {', '.join(model_error.PRESETS)}")
    if args.workers < 1:
        ap.error("--workers must be at least 1")
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse(argv)
    command = "python scripts/real_vs_sim.py " + " ".join(
        shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv)
    )
    start = time.perf_counter()
    robot = robots.resolve(ROBOT)
    logs_ = real._load(real.REAL_V0, robot)
    q_pose = np.mean(np.concatenate([log.recording.q[~log.contact] for log in logs_]), axis=0)
    proposal = propose_preset(robot, logs_)
    plan = schedules(logs_, link_jacobians(robot, q_pose))
    configs = []
    for sensor in args.sensors.split(","):
        base, flags = parse_sensor(sensor)
        spec = proposal.spec if base == "measured" else sensors.PRESETS[base]
        drift = proposal.offset_spread if "drift" in flags else None
        stick = proposal.stick_step if "stick" in flags else None
        for error in args.model_errors.split(","):
            configs.append(
                Config(sensor, error, spec, "stale" in flags, drift, stick, args.omega_n, args.seed)
            )
    jobs = [None] + [(c, q_pose, plan) for c in configs]  # None: the real logs, measured beside the rest
    with multiprocessing.Pool(args.workers) as pool:
        measured_real, *sims = pool.map(run_job, jobs, chunksize=1)
    wall = time.perf_counter() - start
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        report(
            command,
            measured_real,
            sims,
            proposal,
            plan,
            q_pose,
            args.omega_n,
            wall,
            args.workers,
            {c.name: c.spec for c in configs},
        )
    )
    print(f"wrote {out} in {wall:.0f} s")


if __name__ == "__main__":
    main()
