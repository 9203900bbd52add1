"""Detectors against their equations: exactness, step responses, transfer functions, offline = online."""

import dataclasses

import numpy as np
import pytest

from bdob_gym import detectors, robots
from bdob_gym.detectors import Recording, StopRule, calibrate
from bdob_gym.detectors.filters import LowPass1
from bdob_gym.simulation import ArmSimulation
from bdob_gym.simulation.sensors import FaultSpec, preset
from tests.helpers import paper_cycle, record


@pytest.fixture(scope="module")
def keti7_exact():
    robot = robots.make("keti7")
    sim = ArmSimulation(robot, trajectory=paper_cycle(robot))
    return record(sim, 10000)


@pytest.mark.parametrize("name", ["keti7", "panda"])
def test_rob_is_exact_with_the_exact_model(name, keti7_exact):
    if name == "keti7":
        rec = keti7_exact[0]
    else:
        robot = robots.make(name)
        rec = record(ArmSimulation(robot, trajectory=paper_cycle(robot)), 10000)[0]
    residual = detectors.make("rob", name).evaluate(rec).signal
    assert rec.t[-1] == pytest.approx(10.0)
    assert np.max(np.abs(residual)) <= 1e-6


def test_rob_step_response_follows_first_order():
    """A constant push (applied from a control-step boundary) gives r = (1 - exp(-K_R t)) tau_ext."""
    robot = robots.make("planar2")
    sim = ArmSimulation(robot, gains=None)
    link = sim.plant.model.body("link1").id
    onset = 200

    def push(sim, k):
        if k == onset:
            x_axis = sim.plant.data.xmat[link].reshape(3, 3)[:, 0]
            point = sim.plant.data.xpos[link] + 0.3 * x_axis
            sim.plant.apply_force(link, point, 20.0 * np.cross([0.0, 1.0, 0.0], x_axis))

    rec, tau_ext, _ = record(sim, 400, force=push)
    gain = 50.0
    r = detectors.make("rob", robot, gain=gain).evaluate(rec).signal[:, 0]
    after = np.arange(onset + 1, 400)
    t = rec.t[after] - rec.t[onset]
    expected = (1 - np.exp(-gain * t)) * tau_ext[after, 0]
    assert abs(tau_ext[onset + 1, 0]) > 5.0
    assert np.max(np.abs(r[after] - expected)) <= 0.01 * np.max(np.abs(tau_ext[:, 0]))


def sine_recording(robot, omega, amplitude=1.0, seconds=None):
    """A still arm at home whose measured torque is G(q_home) - A sin(w t): tau_ext = A sin(w t)."""
    from bdob_gym.nominal import NominalModel

    dt = 1e-3
    seconds = seconds or max(5.0, 40 * np.pi / omega)
    t = np.arange(0.0, seconds, dt)
    q = np.tile(robot.home, (len(t), 1))
    dq = np.zeros_like(q)
    gravity = NominalModel(robot).terms(robot.home, np.zeros(robot.dof)).G
    # tau_k acts over (t_{k-1}, t_k]: its mean over the interval, so that u_k / dt is the sine's mean.
    mean_sine = (np.cos(omega * (t - dt)) - np.cos(omega * t)) / (omega * dt)
    tau = gravity - amplitude * mean_sine[:, None] * np.ones(robot.dof)
    return Recording(t=t, q=q, dq=dq, tau=tau), t


def amplitude_of(y, t, omega, skip):
    basis = np.column_stack([np.sin(omega * t[skip:]), np.cos(omega * t[skip:])])
    coef, *_ = np.linalg.lstsq(basis, y[skip:], rcond=None)
    return float(np.hypot(*coef))


@pytest.mark.parametrize("omega", [0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0])
def test_band_pass_matches_eq20_magnitude(omega):
    robot = robots.make("planar2")
    k_noise, w_low = 100.0, 5.0
    det = detectors.make("fixed_band_dob", robot, k_noise=k_noise, w_low=w_low)
    rec, t = sine_recording(robot, omega)
    y = det.evaluate(rec).signal[:, 0]
    s = 1j * omega
    expected = abs(s * k_noise / ((s + k_noise) * (s + w_low)))
    skip = len(t) // 2
    assert amplitude_of(y, t, omega, skip) == pytest.approx(expected, rel=0.02)


def test_adaptive_corner_follows_the_speed(keti7_exact):
    rec = keti7_exact[0]
    det = detectors.make("bdob", "keti7", U=1.5)
    det.reset(rec.t[0], rec.q[0], rec.dq[0], rec.tau[0])
    assert det.V == 2 * (7 - 1)
    for k in range(1, 3000, 37):
        corner = det.corner(rec.dq[k])
        assert corner == pytest.approx(12.0 * np.max(np.abs(rec.dq[k])) + 1.5, rel=1e-12)
    corners = det.corner(rec.dq)
    assert corners.shape == (len(rec),) and corners.max() > 5.0


def test_dob_contains_gravity_and_coupling(keti7_exact):
    """With the exact model and no contact, DOB = Q(-(M - M_d) q'' - C q' - G - tau_f), computed apart."""
    from bdob_gym.nominal import NominalModel

    rec = keti7_exact[0]
    robot = robots.make("keti7")
    nominal = NominalModel(robot)
    terms = nominal.terms_batch(rec.q, rec.dq)
    det = detectors.make("dob", robot)
    d = det.evaluate(rec, terms).signal
    m_d = np.diag(nominal.mass_matrix(robot.home))
    dt = 1e-3
    ddq = np.gradient(rec.dq, dt, axis=0)
    coupling = np.einsum("tij,tj->ti", terms.M, ddq) - m_d * ddq
    disturbance = -(coupling + terms.Cdq + terms.G + terms.friction)
    expected = np.zeros_like(d)
    expected[1:] = LowPass1(np.full(7, 50.0)).run(disturbance[1:], dt, np.zeros(7))
    late = slice(500, None)  # after the filter's start-up from zero
    scale = np.max(np.abs(expected[late]), axis=0)
    assert scale[1] > 5.0  # gravity on the first pitch joint is of the order of 10 N m
    np.testing.assert_array_less(np.max(np.abs(d[late] - expected[late]), axis=0), 0.01 * scale + 1e-3)


def test_energy_observer_tracks_external_power():
    robot = robots.make("keti7")
    sim = ArmSimulation(robot, trajectory=paper_cycle(robot))
    link = sim.plant.model.body("link4").id

    def push(sim, k):
        if k == 500:
            sim.plant.apply_force(link, sim.plant.data.xipos[link], np.array([8.0, 5.0, 0.0]))

    rec, tau_ext, dq_true = record(sim, 1500, force=push)
    r = detectors.make("energy", robot).evaluate(rec).signal[:, 0]
    power = np.einsum("ti,ti->t", dq_true, tau_ext)
    expected = np.zeros_like(power)
    expected[1:] = LowPass1(np.array([50.0])).run(power[1:, None], 1e-3, np.zeros(1))[:, 0]
    assert np.max(np.abs(expected)) > 0.5
    assert np.max(np.abs(r - expected)) < 0.02 * np.max(np.abs(expected))


@pytest.fixture(scope="module")
def faulty_panda():
    robot = robots.make("panda")
    sensors = dataclasses.replace(preset("realistic"), faults=FaultSpec(rate_per_s=5.0))
    sim = ArmSimulation(
        robot, model_error="paper", sensors=sensors, trajectory=paper_cycle(robot), horizon_s=6
    )
    rec = record(sim, 6000, seed=2)[0]
    channels = np.hstack([rec.q, rec.dq, rec.tau])
    assert not np.all(np.isfinite(channels))  # the fault schedule put NaNs in
    return rec


@pytest.mark.parametrize("name", detectors.names())
def test_offline_equals_online(name, faulty_panda):
    rec = faulty_panda
    det = detectors.make(name, "panda", stop=None)
    off = det.evaluate(rec)
    out = det.reset(rec.t[0], rec.q[0], rec.dq[0], rec.tau[0])
    online = [out.signal]
    alarms = [out.alarm]
    for k in range(1, len(rec)):
        out = det.update(rec.t[k], rec.q[k], rec.dq[k], rec.tau[k], rec.tau_cmd[k])
        online.append(out.signal)
        alarms.append(out.alarm)
        assert (out.fault is not None) == (off.fault[k] != "")
    online = np.array(online)
    both = np.isfinite(online)
    np.testing.assert_array_equal(both, np.isfinite(off.signal))
    assert np.max(np.abs(online[both] - off.signal[both])) <= 1e-9
    np.testing.assert_array_equal(np.array(alarms), off.alarm)


def test_offline_equals_online_with_thresholds_debounce_and_jittered_time():
    robot = robots.make("planar2")
    rng = np.random.default_rng(0)
    T = 3000
    t = np.cumsum(np.where(np.arange(T) < 1500, 1e-3, 1e-3 + rng.uniform(0, 2e-4, T)))
    rec = Recording(
        t=t,
        q=np.tile(robot.home, (T, 1)) + rng.normal(0, 1e-3, (T, 2)),
        dq=rng.normal(0, 0.05, (T, 2)),
        tau=rng.normal(20, 2.0, (T, 2)),
    )
    stop = StopRule(thresholds=np.array([1.0, 0.5]), contact_thresholds=np.array([0.5, 0.2]), debounce=3)
    for name in ("rob", "bdob"):
        det = detectors.make(name, robot, stop=stop)
        off = det.evaluate(rec)
        det.reset(rec.t[0], rec.q[0], rec.dq[0], rec.tau[0])
        for k in range(1, T):
            out = det.update(rec.t[k], rec.q[k], rec.dq[k], rec.tau[k])
            assert abs(out.signal - off.signal[k]).max() <= 1e-9
            assert out.level == off.level[k]
        assert 0 < off.alarm.sum() < T


def test_stop_rule_debounce_and_levels():
    rule = StopRule(thresholds=np.array([1.0]), contact_thresholds=np.array([0.5]), debounce=3)
    y = np.array([0.0, 0.7, 1.2, 1.3, 1.4, 0.2, 1.5, 1.6, 0.0])[:, None]
    np.testing.assert_array_equal(rule.levels(y), [0, 1, 1, 1, 2, 0, 1, 1, 0])
    with pytest.raises(ValueError, match="contact_thresholds must not exceed thresholds"):
        StopRule(thresholds=np.array([1.0]), contact_thresholds=np.array([2.0]))
    with pytest.raises(ValueError, match="debounce"):
        StopRule(debounce=0)
    with pytest.raises(ValueError, match="thresholds must be positive"):
        StopRule(thresholds=np.array([-1.0]))


def test_calibration_sets_thresholds_above_the_collision_free_peak(keti7_exact):
    rec = keti7_exact[0]
    det = detectors.make("torque_threshold", "keti7")
    rule = calibrate(det, [rec], margin=0.5, floor=1e-4, contact_ratio=0.5)
    peak = np.max(np.abs(det.evaluate(rec).signal), axis=0)
    np.testing.assert_allclose(rule.thresholds, np.maximum(1.5 * peak, 1e-4))
    assert not det.evaluate(rec).alarm.any()  # no false alarm on its own calibration data
    np.testing.assert_allclose(rule.contact_thresholds, 0.5 * rule.thresholds)
    with pytest.raises(ValueError, match="recordings is empty"):
        calibrate(det, [])
    with pytest.raises(ValueError, match="margin"):
        calibrate(det, [rec], margin=-1)


def test_torque_threshold_is_distinct_from_rob_and_ships_vendor_thresholds():
    """The unfiltered direct estimate is not ROB; low-passed at ROB's gain it is (docs/detectors.md)."""
    from bdob_gym.detectors.torque_threshold import VENDOR_RATIO

    robot = robots.make("panda")
    sim = ArmSimulation(
        robot, model_error="moderate", sensors="realistic", trajectory=paper_cycle(robot), horizon_s=6
    )
    rec = record(sim, 6000, seed=0)[0]
    rob = detectors.make("rob", robot).evaluate(rec).signal

    def rel_rms(y):
        return float(np.sqrt(np.mean((y - rob) ** 2) / np.mean(rob**2)))

    det = detectors.make("torque_threshold", robot)
    direct = det.evaluate(rec).signal
    lowpassed = detectors.make("torque_threshold", robot, gain=50.0).evaluate(rec).signal
    print(
        f"relative RMS to rob: unfiltered {rel_rms(direct):.4f}, low-passed at K_R {rel_rms(lowpassed):.4f}; "
        f"peak |y| joint 1: {np.abs(direct[:, 0]).max():.1f} N m, rob {np.abs(rob[:, 0]).max():.1f} N m"
    )
    assert rel_rms(direct) > 1.0
    assert rel_rms(lowpassed) < 0.005
    assert VENDOR_RATIO == pytest.approx(118 / 384)
    assert not type(det).calibrated and detectors.detector_class("rob").calibrated
    np.testing.assert_allclose(det.thresholds, VENDOR_RATIO * robot.tau_max)
    explicit = detectors.make("torque_threshold", robot, vendor_thresholds=(20, 20, 18, 18, 16, 14, 12))
    np.testing.assert_allclose(explicit.thresholds, [20, 20, 18, 18, 16, 14, 12])
    given = detectors.make("torque_threshold", robot, stop=StopRule(thresholds=np.full(7, 1.0)))
    np.testing.assert_allclose(given.thresholds, 1.0)
