"""Absurd magnitudes: parameters that pass every positivity check but no physical one, a time step of a
picosecond, a joint position 100 rad outside the arm's range. Each is refused or flagged as a fault."""

import numpy as np
import pytest

from bdob_gym import detectors
from bdob_gym.detectors.base import DT_MIN_S, Q_SLACK_RAD
from bdob_gym.truth import Recording


@pytest.mark.parametrize(
    ("name", "param", "value"),
    [
        ("rob", "dt_max", 1e-300),
        ("rob", "gain", 1e-300),
        ("rob", "gain", 1e300),
        ("fixed_band_dob", "w_low", 1e300),
        ("bdob", "V", 1e300),
        ("bdob", "U", 1e300),
        ("bdob", "U", 1e-300),
        ("bdob", "k_noise", 1e-300),
        ("energy", "gain", 1e300),
        ("torque_threshold", "vendor_thresholds", 1e300),
    ],
)
def test_absurd_parameters_are_refused_naming_them(name, param, value):
    with pytest.raises(ValueError, match=rf"^{param} must lie in \["):
        detectors.make(name, "planar2", **{param: value})


def _rest(robot: str, steps: int = 200, dt: float = 1e-3) -> Recording:
    from bdob_gym import robots

    r = robots.resolve(robot)
    n = r.dof
    t = np.arange(steps) * dt
    q = np.tile(r.home, (steps, 1))
    from bdob_gym.nominal import NominalModel

    g = NominalModel(r).terms(r.home, np.zeros(n)).G
    return Recording(
        t=t, q=q, dq=np.zeros((steps, n)), tau=np.tile(g, (steps, 1)), tau_cmd=np.tile(g, (steps, 1))
    )


@pytest.mark.parametrize("name", ["rob", "bdob", "torque_threshold", "energy"])
def test_a_picosecond_step_is_a_fault_not_a_collision(name):
    rec = _rest("planar2")
    t = rec.t.copy()
    t[100:] -= t[100] - t[99] - 1e-12  # row 100 comes 1e-12 s after row 99
    glitch = Recording(t=t, q=rec.q, dq=rec.dq, tau=rec.tau, tau_cmd=rec.tau_cmd)
    det = detectors.make(name, "planar2")
    detectors.calibrate(det, [rec])
    result = det.evaluate(glitch)
    assert result.alarm[100] and "dt_min" in result.fault[100]
    # online: the same
    out = det.reset(t[0], rec.q[0], rec.dq[0], rec.tau[0])
    for k in range(1, 101):
        out = det.update(t[k], rec.q[k], rec.dq[k], rec.tau[k], rec.tau_cmd[k])
    assert out.alarm and out.fault is not None and "dt_min" in out.fault
    # a step just above dt_min is a sample, not a fault
    t_ok = rec.t.copy()
    t_ok[100:] -= t_ok[100] - t_ok[99] - 2 * DT_MIN_S
    ok = det.evaluate(Recording(t=t_ok, q=rec.q, dq=rec.dq, tau=rec.tau, tau_cmd=rec.tau_cmd))
    assert "dt_min" not in ok.fault[100]


@pytest.mark.parametrize("name", ["rob", "bdob", "torque_threshold"])
def test_a_joint_far_outside_its_range_is_a_fault(name):
    rec = _rest("planar2")
    q = rec.q.copy()
    q[50, 1] += 100.0
    bad = Recording(t=rec.t, q=q, dq=rec.dq, tau=rec.tau, tau_cmd=rec.tau_cmd)
    det = detectors.make(name, "planar2")
    detectors.calibrate(det, [rec])
    result = det.evaluate(bad)
    assert result.alarm[50] and "outside the joint range" in result.fault[50] and "q[1]" in result.fault[50]
    out = det.reset(rec.t[0], rec.q[0], rec.dq[0], rec.tau[0])
    for k in range(1, 51):
        out = det.update(rec.t[k], q[k], rec.dq[k], rec.tau[k], rec.tau_cmd[k])
    assert out.alarm and "outside the joint range" in out.fault
    # within the slack it is a measurement, not a fault
    q_near = rec.q.copy()
    q_near[:, 0] = 3.1 + 0.9 * Q_SLACK_RAD  # planar2's limit is 3.1 rad
    near = Recording(t=rec.t, q=q_near, dq=rec.dq, tau=rec.tau, tau_cmd=rec.tau_cmd)
    assert all("outside" not in f for f in det.evaluate(near).fault)


# -- offline against online at row 0; the recording's tau_cmd width ----------------------------------------
@pytest.mark.parametrize("name", ["rob", "bdob", "torque_threshold", "energy", "dob", "fixed_band_dob"])
def test_row_0_tau_cmd_is_read_neither_online_nor_offline(name):
    rec = _rest("planar2")
    cmd = rec.tau_cmd.copy()
    cmd[0] = np.nan  # reset() takes no tau_cmd: the value at row 0 never reaches the detector online
    odd = Recording(t=rec.t, q=rec.q, dq=rec.dq, tau=rec.tau, tau_cmd=cmd)
    det = detectors.make(name, "planar2")
    detectors.calibrate(det, [rec])
    offline = det.evaluate(odd)
    online = [det.reset(rec.t[0], rec.q[0], rec.dq[0], rec.tau[0])]
    online += [det.update(rec.t[k], rec.q[k], rec.dq[k], rec.tau[k], cmd[k]) for k in range(1, len(rec))]
    assert [o.fault or "" for o in online] == list(offline.fault)
    np.testing.assert_allclose(np.array([o.signal for o in online]), offline.signal, rtol=0, atol=1e-9)


def test_a_recording_refuses_a_tau_cmd_of_another_width():
    rec = _rest("planar2")
    with pytest.raises(ValueError, match=r"tau_cmd has shape \(200, 3\), q \(200, 2\)"):
        Recording(t=rec.t, q=rec.q, dq=rec.dq, tau=rec.tau, tau_cmd=np.zeros((200, 3)))


# -- warm-up after a fault on a moving arm -----------------------------------------------------------------
def _moving(robot: str, seconds: float, seed: int) -> Recording:
    from bdob_gym.control import PointToPoint
    from bdob_gym.robots import resolve
    from bdob_gym.simulation import ArmSimulation

    r = resolve(robot)
    rng = np.random.default_rng(seed)
    waypoints = r.home + rng.uniform(-0.6, 0.6, (4, r.dof))
    sim = ArmSimulation(
        r,
        model_error="paper",
        sensors="realistic",
        trajectory=PointToPoint(waypoints, (0.6,) * 4, cycle=True),
    )
    samples = [sim.reset(seed=seed, plant_seed=0)] + [
        sim.step() for _ in range(round(seconds / sim.control_dt))
    ]
    get = lambda k: np.array([getattr(s.signals, k) for s in samples])  # noqa: E731
    return Recording(t=get("t"), q=get("q"), dq=get("dq"), tau=get("tau"), tau_cmd=get("tau_cmd"))


@pytest.mark.parametrize(("name", "k"), [("fixed_band_dob", 1200), ("fixed_band_dob", 2000), ("rob", 800)])
def test_no_unflagged_alarm_follows_a_nan_on_a_moving_arm(name, k):
    """One NaN sample in the middle of a motion: the restarted estimator's transient stays flagged as
    warm-up until its output is back within the thresholds (on moving data it can outlast warmup_s)."""
    # a moving panda: before the fix, 25-214 unflagged alarms followed the stated warm-up
    calibration, rec = _moving("panda", 3.0, seed=1), _moving("panda", 3.0, seed=2)
    det = detectors.make(name, "panda")
    detectors.calibrate(det, [calibration])
    tau = rec.tau.copy()
    tau[k, 0] = np.nan
    bad = Recording(t=rec.t, q=rec.q, dq=rec.dq, tau=tau, tau_cmd=rec.tau_cmd)
    clean, result = det.evaluate(rec), det.evaluate(bad)
    after = slice(k, None)
    unflagged = result.alarm[after] & (result.fault[after] == "")
    # alarms the clean recording also raises (a calibration of 3 s may leave a few) are not the fault's
    assert not np.any(unflagged & ~clean.alarm[after]), np.flatnonzero(unflagged)[:5]
    online = [det.reset(bad.t[0], bad.q[0], bad.dq[0], bad.tau[0])]
    online += [
        det.update(bad.t[j], bad.q[j], bad.dq[j], bad.tau[j], bad.tau_cmd[j]) for j in range(1, len(bad))
    ]
    assert [o.fault or "" for o in online] == list(result.fault)
