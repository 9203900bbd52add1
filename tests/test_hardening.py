"""Bad input from outside: time stamps at reset, time glitches, NaN actions, bad parameters. Each either
stops safely with a reason or fails at construction with one line naming what is wrong."""

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

from bdob_gym import detectors, robots
from bdob_gym.detectors import Recording, StopRule
from bdob_gym.nominal import NominalModel

ROBOT = robots.make("planar2")
NOMINAL = NominalModel(ROBOT)
DT = 1e-3


def _clean(k: int, rng: np.random.Generator | None = None):
    """Sample k of a slow clean motion of planar2 (t, q, dq, tau)."""
    t = k * DT
    q = ROBOT.home + 0.1 * np.sin([t, 2 * t])
    dq = 0.1 * np.array([np.cos(t), 2 * np.cos(2 * t)])
    tau = NOMINAL.terms(q, dq).G + (0.0 if rng is None else rng.normal(0, 0.01, 2))
    return t, q, dq, tau


def _make(name: str, **kwargs):
    return detectors.make(name, ROBOT, nominal=NOMINAL, **kwargs)


def _run(det, ks, rng=None):
    return [det.update(*_clean(k, rng)) for k in ks]


@pytest.mark.parametrize("name", detectors.names())
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_bad_time_stamp_at_reset_is_a_fault_and_does_not_poison(name, bad):
    det = _make(name)
    first = det.reset(bad, *_clean(0)[1:])
    assert first.alarm and first.fault and "time stamp" in first.fault
    outs = _run(det, range(1, 1500))
    # later valid samples are accepted: only the documented warm-up after the fault is flagged
    assert all(o.fault is None or o.fault.startswith("warm-up after") for o in outs)
    assert outs[-1].fault is None and not outs[-1].alarm
    assert all(np.all(np.isfinite(o.signal)) for o in outs)
    # a clean reset gives a clean detector: bit-equal to a fresh one on the same data
    fresh = _make(name)
    a = [det.reset(*_clean(0)), *_run(det, range(1, 300))]
    b = [fresh.reset(*_clean(0)), *_run(fresh, range(1, 300))]
    for x, y in zip(a, b, strict=True):
        assert x.fault is None and not x.alarm
        np.testing.assert_array_equal(x.signal, y.signal)


@pytest.mark.parametrize("name", detectors.names())
def test_clean_reset_after_faults_equals_a_fresh_detector(name):
    det = _make(name)
    det.reset(*_clean(0))
    _run(det, range(1, 50))
    det.update(0.0495, *_clean(49)[1:])  # a time glitch back
    det.update(1e300, *_clean(50)[1:])  # and forward
    det.update(math.nan, *_clean(51)[1:])
    T = 400
    rows = [_clean(k) for k in range(T)]
    rec = Recording(*(np.array(c) for c in zip(*rows, strict=True)))
    np.testing.assert_array_equal(det.evaluate(rec).signal, _make(name).evaluate(rec).signal)


def test_reach_env_refuses_a_nan_action():
    env = gym.make("bdob_gym/PandaReach-v0", contacts="off", model_error="exact", sensors="ideal")
    env.reset(seed=0)
    for bad in (np.r_[np.nan, np.zeros(6)], np.r_[np.zeros(6), np.inf]):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    env.step(np.zeros(7))  # the episode goes on
    env.close()


@pytest.mark.parametrize("name", detectors.names())
@pytest.mark.parametrize("jump", [1.0, 1e300])
def test_forward_time_glitch_is_a_fault_and_later_samples_are_accepted(name, jump):
    det = _make(name)
    det.reset(*_clean(0))
    _run(det, range(1, 100))
    glitch = det.update(99 * DT + jump, *_clean(100)[1:])
    assert glitch.alarm and glitch.fault and "dt_max" in glitch.fault
    outs = _run(det, range(101, 1600))
    assert outs[0].alarm and outs[0].fault.startswith("warm-up after")
    assert "dt_max" in outs[0].fault
    assert all(o.fault is None or o.fault.startswith("warm-up after") for o in outs)
    assert outs[-1].fault is None and not outs[-1].alarm


def test_a_clock_that_restarts_behind_is_accepted_after_one_fault():
    det = _make("rob")
    det.reset(1e6, *_clean(0)[1:])  # a glitched first stamp
    outs = _run(det, range(1, 200))
    assert outs[0].alarm and "does not increase" in outs[0].fault
    assert outs[-1].fault is None


def test_dt_max_is_enforced_while_running():
    det = _make("rob", dt_max=1e-3, discretisation="euler")
    det.reset(0.0, *_clean(0)[1:])
    outs = [det.update(5e-3 * k, *_clean(5 * k)[1:]) for k in range(1, 20)]
    assert all(o.alarm and o.fault for o in outs)
    assert "dt_max" in outs[1].fault


@pytest.mark.parametrize("name", detectors.names())
def test_warm_up_after_a_fault_is_flagged_for_the_documented_time(name):
    det = _make(name)
    assert det.warmup_s >= 0
    det.reset(*_clean(0))
    _run(det, range(1, 100))
    det.update(100 * DT, *_clean(100)[1:2], np.array([np.nan, 0.0]), _clean(100)[3])
    outs = _run(det, range(101, 101 + round(2 * det.warmup_s / DT) + 5))
    flagged = [o.fault is not None for o in outs]
    n = sum(flagged)
    assert flagged[:n] == [True] * n and not any(flagged[n:])
    assert all(o.alarm and o.fault == "warm-up after dq[0] is not finite (nan)" for o in outs[:n])
    assert n == pytest.approx(max(1.0, det.warmup_s / DT), abs=1)  # the restart sample at least


@pytest.mark.parametrize("name", detectors.names())
def test_offline_equals_online_with_time_glitches(name):
    rng = np.random.default_rng(3)
    rows = [_clean(k, rng) for k in range(1500)]
    t, q, dq, tau = (np.array(c) for c in zip(*rows, strict=True))
    t[200] += 1.0  # forward glitch
    t[500] = t[499]  # repeated stamp
    t[800:] += 0.5  # a gap: a new time line
    dq[1000, 1] = np.nan
    rec = Recording(t=t, q=q, dq=dq, tau=tau)
    det = _make(name, stop=StopRule(thresholds=np.full(det_channels(name), 0.5)))
    off = det.evaluate(rec)
    det.reset(t[0], q[0], dq[0], tau[0])
    for k in range(1, len(t)):
        out = det.update(t[k], q[k], dq[k], tau[k])
        assert (out.fault or "") == off.fault[k], k
        assert out.alarm == off.alarm[k], k
        if np.all(np.isfinite(out.signal)):
            assert np.max(np.abs(out.signal - off.signal[k])) <= 1e-9


def det_channels(name):
    return detectors.detector_class(name)(ROBOT, nominal=NOMINAL).channels


BAD_VALUES = ["abc", 1j, True, np.ones(ROBOT.dof + 1), math.nan]


@pytest.mark.parametrize("name", detectors.names())
def test_every_bad_parameter_is_named_in_one_line(name):
    fields = dataclasses.fields(detectors.detector_class(name).Params)
    for field in fields:
        for bad in BAD_VALUES:
            with pytest.raises(ValueError) as info:
                detectors.make(name, ROBOT, nominal=NOMINAL, **{field.name: bad})
            message = str(info.value)
            assert field.name in message and "\n" not in message, (field.name, bad, message)


def test_wrong_length_band_corner_and_another_robots_model_are_refused():
    with pytest.raises(ValueError, match="w_low"):
        detectors.make("fixed_band_dob", "keti7", w_low=[1, 2, 3])
    keti7 = NominalModel(robots.make("keti7"))
    with pytest.raises(ValueError, match="nominal model"):
        detectors.make("bdob", "panda", nominal=keti7)  # same joint names joint1..7
    with pytest.raises(ValueError, match="nominal model"):
        detectors.make("rob", ROBOT, nominal=keti7)
    with pytest.raises(ValueError, match="nominal"):
        detectors.make("rob", ROBOT, nominal="keti7")


@pytest.mark.parametrize("name", detectors.names())
def test_complex_arrays_and_bool_time_are_faults(name):
    det = _make(name)
    t, q, dq, tau = _clean(0)
    det.reset(t, q, dq, tau)
    out = det.update(True, q, dq, tau)
    assert out.alarm and "time stamp" in out.fault
    out = det.update(2 * DT, q.astype(complex), dq, tau)
    assert out.alarm and "q" in out.fault and "complex" in out.fault
    out = det.update(3 * DT, q, dq, tau, tau.astype(complex) + 1j)
    assert out.alarm and "tau_cmd" in out.fault
    with pytest.raises(ValueError, match="complex"):
        Recording(t=np.arange(3.0), q=np.ones((3, 2)) + 0j, dq=np.ones((3, 2)), tau=np.ones((3, 2)))


@pytest.mark.parametrize("name", ["rob", "fixed_band_dob", "bdob"])
def test_restart_transient_ends_within_the_warm_up(name):
    """A NaN at 10 points of the panda's paper cycle: every threshold crossing the restart causes (beyond
    the clean run's alarms) lies inside the flagged warm-up."""
    from bdob_gym.detectors import calibrate
    from bdob_gym.simulation import ArmSimulation
    from tests.helpers import paper_cycle, record

    robot = robots.make("panda")
    sim = ArmSimulation(
        robot, model_error="moderate", sensors="realistic", trajectory=paper_cycle(robot), horizon_s=6
    )
    rec = record(sim, 6000, seed=0)[0]
    det = detectors.make(name, robot)
    calibrate(det, [rec])
    clean = det.evaluate(rec)
    latest = 0.0
    for k0 in range(500, 5500, 500):
        dq = rec.dq.copy()
        dq[k0, 0] = np.nan
        out = det.evaluate(Recording(rec.t, rec.q, dq, rec.tau))
        crossing = np.any(np.abs(out.signal) > det.thresholds, axis=1) & ~clean.alarm
        crossing[: k0 + 1] = False
        hits = np.flatnonzero(crossing)
        latest = max(latest, (hits[-1] - k0) * 1e-3 if len(hits) else 0.0)
        assert not np.any(out.alarm & (out.fault == "") & ~clean.alarm)
    print(
        f"{name}: latest restart crossing {latest * 1e3:.0f} ms after the fault, "
        f"warm-up {det.warmup_s * 1e3:.0f} ms"
    )
    assert latest < det.warmup_s
