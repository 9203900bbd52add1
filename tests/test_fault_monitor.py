"""The shared sensor-fault monitor (`bdob_gym.detectors.monitor`): it flags each fault kind that the sensor
model injects (share and delay measured against the schedule's ground truth), stays silent on clean
signals of several arms moving, is the same online and offline, and turns a monitored detector's alarms
inside fault windows into fault stops."""

import dataclasses
import math

import numpy as np
import pytest

from bdob_gym import detectors, robots
from bdob_gym.detectors import DetectorBank, FaultMonitor, FaultMonitorParams, Recording, StopRule, calibrate
from bdob_gym.detectors.monitor import chance_run
from bdob_gym.nominal import NominalModel
from bdob_gym.simulation import ArmSimulation, sensors
from tests.helpers import paper_cycle

DT = 1e-3
ARMS = ("planar2", "panda", "ur5e")
TAIL = 50
"""Samples after a fault's window in which a flag still counts for it (a drift's offset stays)."""


def _episode(robot_name: str, spec, seconds: float, seed: int, plant_seed: int | None = None):
    """(robot, recording, fault schedule) of the paper's cycle; ``plant_seed``: which physical robot."""
    robot = robots.make(robot_name)
    sim = ArmSimulation(
        robot,
        model_error="moderate",
        sensors=spec,
        trajectory=paper_cycle(robot),
        horizon_s=seconds,
        physics="fast",
    )
    samples = [sim.reset(seed=seed, plant_seed=plant_seed)]
    samples += [sim.step() for _ in range(round(seconds / DT))]
    rec = Recording(
        *(np.array([getattr(s.signals, f) for s in samples]) for f in ("t", "q", "dq", "tau", "tau_cmd"))
    )
    return robot, rec, sim.sensors.faults


def _window(fault, t: np.ndarray) -> np.ndarray:
    """The samples a scheduled fault acts on (`bdob_gym.simulation.sensors.Sensors.active_faults`' test)."""
    return np.flatnonzero((t >= fault.t_start - 1e-9) & (t < fault.t_start + max(fault.duration, DT) - 1e-9))


@pytest.fixture(scope="module")
def faulty():
    """The faulty preset's faults at 2 per second (for counts per kind), 30 s on each of three arms."""
    spec = dataclasses.replace(sensors.preset("faulty"), faults=sensors.FaultSpec(rate_per_s=2.0))
    return [_episode(name, spec, 30.0, seed, plant_seed=1000 + seed) for seed, name in enumerate(ARMS)]


@pytest.fixture(scope="module")
def clean():
    """Collision-free motion (the paper's cycle) of four arms with realistic sensors, 20 s each."""
    return [_episode(name, "realistic", 20.0, 10 + seed) for seed, name in enumerate((*ARMS, "iiwa"))]


# -- parameters ---------------------------------------------------------------------------------------
BAD_VALUES = ["abc", 1j, True, math.nan, math.inf, -1.0, None, [1.0, 2.0]]


@pytest.mark.parametrize("field", [f.name for f in dataclasses.fields(FaultMonitorParams)])
def test_every_bad_parameter_is_named_in_one_line(field):
    for bad in BAD_VALUES:
        with pytest.raises(ValueError) as info:
            FaultMonitorParams(**{field: bad})
        message = str(info.value)
        assert field in message and "\n" not in message, (field, bad, message)


def test_parameter_relations_are_checked():
    with pytest.raises(ValueError, match="stuck_samples"):
        FaultMonitorParams(stuck_samples=1)
    with pytest.raises(ValueError, match="dq_seen"):
        FaultMonitorParams(dq_seen=1.0)
    with pytest.raises(ValueError, match="drift_fast_s"):
        FaultMonitorParams(drift_fast_s=0.3, drift_slow_s=0.2)
    with pytest.raises(ValueError, match="params"):
        FaultMonitor("defaults")
    with pytest.raises(ValueError, match="monitor"):
        detectors.make("rob", "planar2", monitor="yes")


def test_stuck_samples_follow_the_sensor_noise():
    """The default run length is the realistic sensor's (chance runs below 1e-2 per hour over 7 joints at
    1 kHz); a coarser step against its noise (franka_measured) needs a longer one."""
    per_sample = 1e-2 / (3600 * 1000 * 7)
    assert chance_run(0.05, 0.01, 10) < per_sample < chance_run(0.05, 0.01, 9)
    assert FaultMonitorParams.for_sensors("realistic").stuck_samples == FaultMonitorParams().stuck_samples
    franka = FaultMonitorParams.for_sensors("franka_measured").stuck_samples
    assert franka >= 20 and chance_run(0.025, 0.0248, franka) < per_sample
    assert FaultMonitorParams.for_sensors("ideal").stuck_samples == 10_000  # no noise: 10 s at rest
    assert FaultMonitorParams.for_sensors("realistic", drift_nm=0.1).drift_nm == 0.1


# -- each injected fault kind is flagged ----------------------------------------------------------------
# Share of the faults flagged inside their window (drift: up to TAIL samples after it) and the median /
# largest delay from the window's first sample, in samples of 1 ms. Measured on this fixture (90 s, 3
# arms, 2 faults/s): dropout 41/41 (delay 0 / 5), spike tau 12/12, q 12/12, q' 8/8 (0 / 0), stuck tau 19/20
# (8 / 9), q 7/9 (1 / 7), q' 9/18 (20 / 24), drift tau 13/14 (32 / 59). On 1050 s of the faulty preset
# itself (7 arms, 0.5 faults/s, with contacts): dropout 100 %, spikes tau and q 100 %, q' 85 %, stuck tau
# 96 %, q 84 %, q' 33 %, drift tau 30 % inside the ramp and 76 % within 50 ms after it.
FLOORS = {
    ("dropout", "all"): 0.95,
    ("spike", "tau"): 1.0,
    ("spike", "q"): 1.0,
    ("spike", "dq"): 0.7,
    ("stuck", "tau"): 0.85,
    ("stuck", "q"): 0.6,
    ("stuck", "dq"): 0.15,
    ("drift", "tau"): 0.4,
}
"""Share each kind must reach. Not flagged by design: nan (the base class's fault, see
`test_nan_is_the_base_class_fault`), q and q' drifts (at most 2.5e-3 rad and rad/s: they pass as encoder
and velocity offsets)."""


def test_each_fault_kind_is_flagged_with_its_share_and_delay(faulty):
    monitor = FaultMonitor()
    found: dict[tuple[str, str], list] = {}
    for _, rec, faults in faulty:
        flagged = monitor.evaluate(rec) != ""
        for f in faults:
            k = _window(f, rec.t)
            if not len(k):
                continue
            tail = TAIL if f.kind == "drift" else 0
            hits = np.flatnonzero(flagged[k[0] : k[-1] + 1 + tail])
            found.setdefault((f.kind, f.channel), []).append(hits[0] if len(hits) else None)
    lines = []
    for key in sorted(found):
        delays = [d for d in found[key] if d is not None]
        share = len(delays) / len(found[key])
        lines.append(
            f"{key[0]:8s} {key[1]:4s} {len(delays):3d}/{len(found[key]):3d} flagged ({share:4.0%}), delay "
            f"median {np.median(delays) if delays else math.nan:3.0f} max {max(delays, default=-1):3d}"
        )
        if key in FLOORS:
            assert share >= FLOORS[key], lines[-1]
    print("\n".join(lines))
    assert all(len(found[key]) >= 5 for key in FLOORS), {k: len(v) for k, v in found.items()}
    # one-sample faults are flagged at the sample itself
    assert all(d == 0 for key in (("spike", "tau"), ("spike", "q")) for d in found[key])
    assert np.median([d for d in found[("dropout", "all")] if d is not None]) == 0
    assert max(d for d in found[("stuck", "tau")] if d is not None) <= FaultMonitorParams().stuck_samples


def test_nan_is_the_base_class_fault():
    det = detectors.make("bdob", "planar2", monitor=True)
    robot = det.robot
    q = robot.home.copy()
    det.reset(0.0, q, np.zeros(2), np.zeros(2))
    out = det.update(DT, q, np.zeros(2), np.array([np.nan, 0.0]))
    assert out.alarm and out.fault == "tau[0] is not finite (nan)"
    assert FaultMonitor().update(0.0, q, np.zeros(2), np.array([0.0, np.inf])).startswith("nan: tau[1]")


# -- clean signals ------------------------------------------------------------------------------------
def test_no_fault_on_clean_signals_of_several_arms_moving(clean):
    """Zero flags over 80 s of four arms on the paper's cycle (realistic sensors): the budget is zero."""
    monitor = FaultMonitor()
    seconds = 0.0
    for robot, rec, faults in clean:
        assert faults == ()
        reasons = monitor.evaluate(rec)
        assert not np.any(reasons != ""), (robot.name, reasons[reasons != ""][:3])
        seconds += rec.t[-1] - rec.t[0]
    assert seconds >= 79.9


@pytest.mark.parametrize("preset", ["differenced", "motor_encoder", "franka_measured"])
def test_no_fault_on_other_clean_sensors(preset):
    """Encoder differencing (q' repeats at rest, q repeats while slow) and the measured Franka sensors
    (with `for_sensors`: their coarse torque step repeats for longer) raise nothing either."""
    params = FaultMonitorParams.for_sensors(preset)
    for name, seed in (("panda", 1), ("planar2", 2)):
        _, rec, _ = _episode(name, preset, 8.0, seed)
        reasons = FaultMonitor(params).evaluate(rec)
        assert not np.any(reasons != ""), (preset, name, reasons[reasons != ""][:3])


def test_real_franka_logs_flag_only_the_loggers_stale_rows():
    """The franka-touch logs (a real Panda at 200 Hz, touched, no tau_cmd): with its sensors' run length,
    the monitor flags only rows that repeat the previous one under a fresh stamp while q' says the arm
    moved (the logger polls faster than the state updates: 55 % of the rows repeat, runs up to 30 ms)."""
    from bdob_gym.data import FRANKA_TOUCH
    from bdob_gym.logs import read
    from bdob_gym.logs.columns import column_map

    robot = robots.make("franka_panda")
    monitor = FaultMonitor(FaultMonitorParams.for_sensors("franka_measured", rate_hz=200.0))
    rows = flagged = 0
    for path in sorted(FRANKA_TOUCH.glob("*.csv.gz"))[:4]:
        rec = read.load(path, robot, cmap=column_map("franka")).recording
        reasons = monitor.evaluate(rec)
        hits = reasons[reasons != ""]
        assert all(r.startswith("dropout:") or r.startswith("stuck: q[") for r in hits), set(hits)
        rows, flagged = rows + len(rec), flagged + len(hits)
    assert flagged < 0.01 * rows


# -- online equals offline ------------------------------------------------------------------------------
def _glitched(rec: Recording, with_cmd: bool = True) -> Recording:
    t, dq = rec.t.copy(), rec.dq.copy()
    t[3000] += 1.0  # forward glitch
    t[5000] = t[4999]  # repeated stamp
    t[12000:] += 0.5  # a gap: a new time line
    dq[8000, 1] = np.nan
    return Recording(t, rec.q, dq, rec.tau, rec.tau_cmd if with_cmd else None)


@pytest.mark.parametrize("with_cmd", [True, False])
def test_monitor_online_equals_offline(faulty, with_cmd):
    _, rec, _ = faulty[1]
    rec = _glitched(rec, with_cmd)
    monitor = FaultMonitor()
    offline = monitor.evaluate(rec)
    monitor.reset()
    for k in range(len(rec)):
        cmd = None if rec.tau_cmd is None else rec.tau_cmd[k]
        assert (monitor.update(rec.t[k], rec.q[k], rec.dq[k], rec.tau[k], cmd) or "") == offline[k], k
    assert np.sum(offline != "") > 20


@pytest.mark.parametrize("name", detectors.names())
def test_monitored_detector_online_equals_offline_on_a_faulty_recording(name, faulty):
    """tests/test_hardening.py's equality, for a monitored detector, on faulty signals with time glitches."""
    robot, rec, _ = faulty[1]
    rec = _glitched(Recording(*(getattr(rec, f)[:15000] for f in ("t", "q", "dq", "tau", "tau_cmd"))))
    nominal = NominalModel(robot)
    channels = detectors.detector_class(name)(robot, nominal=nominal).channels
    det = detectors.make(
        name, robot, nominal=nominal, monitor=True, stop=StopRule(thresholds=np.full(channels, 5.0))
    )
    off = det.evaluate(rec)
    out = det.reset(rec.t[0], rec.q[0], rec.dq[0], rec.tau[0])
    assert (out.fault or "") == off.fault[0]
    for k in range(1, len(rec)):
        out = det.update(rec.t[k], rec.q[k], rec.dq[k], rec.tau[k], rec.tau_cmd[k])
        assert (out.fault or "") == off.fault[k], k
        assert out.alarm == off.alarm[k], k
        if np.all(np.isfinite(out.signal)):
            assert np.max(np.abs(out.signal - off.signal[k])) <= 1e-9, k
    kinds = {f.split(":")[0] for f in off.fault if f and not f.startswith("warm-up")}
    assert {"dropout", "stuck", "spike"} <= kinds


def test_a_bank_of_monitored_detectors_equals_each_alone(faulty):
    robot, rec, _ = faulty[0]
    names = ("rob", "bdob")
    alone = [detectors.make(n, robot, monitor=True) for n in names]
    bank = DetectorBank([detectors.make(n, robot, monitor=True) for n in names])
    outs = bank.reset(rec.t[0], rec.q[0], rec.dq[0], rec.tau[0])
    solo = [d.reset(rec.t[0], rec.q[0], rec.dq[0], rec.tau[0]) for d in alone]
    for k in range(1, 4000):
        outs = bank.update(rec.t[k], rec.q[k], rec.dq[k], rec.tau[k], rec.tau_cmd[k])
        solo = [d.update(rec.t[k], rec.q[k], rec.dq[k], rec.tau[k], rec.tau_cmd[k]) for d in alone]
        for n, s in zip(names, solo, strict=True):
            assert outs[n].fault == s.fault
            np.testing.assert_array_equal(outs[n].signal, s.signal)


# -- integration --------------------------------------------------------------------------------------
def test_no_monitor_by_default_and_each_detector_keeps_its_own(faulty):
    robot, rec, _ = faulty[0]
    plain = detectors.make("rob", robot)
    assert plain.monitor is None and detectors.make("rob", robot, monitor=False).monitor is None
    off = plain.evaluate(rec).fault
    assert not any(f.split(":")[0] in ("dropout", "stuck", "spike", "drift") for f in off)
    shared = FaultMonitor(FaultMonitorParams(tau_jump_nm=4.0))
    a, b = (detectors.make(n, robot, monitor=shared) for n in ("rob", "bdob"))
    assert a.monitor is not shared and a.monitor is not b.monitor and a.monitor.params == shared.params
    monitored = detectors.make("rob", robot, monitor=True).evaluate(rec).fault
    assert np.all(monitored[off != ""] != "")  # the monitor adds faults, never removes the base class's


def test_monitored_detectors_alarms_inside_fault_windows_are_fault_stops(faulty):
    """At twice its calibrated thresholds, the share of a detector's alarm onsets inside injected fault
    windows that are fault stops (the reason reported), with and without the monitor. Measured: rob 79 % ->
    100 %, fixed_band_dob 70 % -> 100 %, bdob 72 % -> 100 % (without, the base class reports only the
    NaNs)."""
    lines = []
    for name in ("rob", "fixed_band_dob", "bdob"):
        counts = {False: [0, 0], True: [0, 0]}
        for seed, (robot, rec, faults) in enumerate(faulty):
            calibration = _episode(robot.name, "realistic", 10.0, 100 + seed, plant_seed=1000 + seed)[1]
            inside = np.zeros(len(rec), dtype=bool)
            for f in faults:
                inside[_window(f, rec.t)] = True
            for monitor in (False, True):
                det = detectors.make(name, robot, monitor=monitor)
                calibrate(det, [calibration])
                det.stop = StopRule(thresholds=2 * det.thresholds)
                out = det.evaluate(rec)
                onset = out.alarm & ~np.r_[False, out.alarm[:-1]] & inside
                counts[monitor][0] += int(np.sum(onset & (out.fault != "")))
                counts[monitor][1] += int(np.sum(onset))
        share = {m: c[0] / max(c[1], 1) for m, c in counts.items()}
        lines.append(
            f"{name}: fault stops {share[False]:.0%} of {counts[False][1]} onsets without, "
            f"{share[True]:.0%} of {counts[True][1]} with the monitor"
        )
        assert share[True] >= 0.9 and share[True] > share[False], lines[-1]
    print("\n".join(lines))


def test_faulty_rare_is_realistic_with_faults_at_one_per_ten_minutes():
    rare, realistic, stress = (sensors.preset(n) for n in ("faulty_rare", "realistic", "faulty"))
    assert dataclasses.replace(rare, faults=sensors.FaultSpec()) == realistic
    assert rare.faults.rate_per_s == pytest.approx(1 / 600)
    assert dataclasses.replace(rare.faults, rate_per_s=0.5) == stress.faults  # same kinds and durations
    assert stress.faults.rate_per_s == 0.5  # the stress preset stays
