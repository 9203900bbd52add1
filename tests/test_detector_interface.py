"""The detector interface: registry, parameters, fail-safe on bad input (fuzzed), the shared bank."""

import sys
import types

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bdob_gym import detectors, robots
from bdob_gym.detectors import Detector, DetectorBank
from bdob_gym.detectors.rob import ROB, RobParams
from bdob_gym.nominal import NominalModel

ROBOT = robots.make("planar2")
NOMINAL = NominalModel(ROBOT)


def test_names_and_make():
    assert detectors.names()[:6] == ["rob", "dob", "fixed_band_dob", "bdob", "energy", "torque_threshold"]
    for name in detectors.names():
        det = detectors.make(name, "planar2")
        assert det.name == name and isinstance(det, Detector)
    assert isinstance(detectors.make("bdob_gym.detectors.rob:ROB", ROBOT), ROB)


def test_unknown_names_and_parameters_raise_clearly():
    with pytest.raises(ValueError, match="unknown detector name 'magic'.*rob"):
        detectors.make("magic", ROBOT)
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) gian for detector 'rob'"):
        detectors.make("rob", ROBOT, gian=3.0)
    with pytest.raises(ValueError, match="cannot be imported"):
        detectors.make("no.such.module:Thing", ROBOT)
    with pytest.raises(ValueError, match="not a bdob_gym.detectors.Detector subclass"):
        detectors.make("numpy:ndarray", ROBOT)


@pytest.mark.parametrize(
    ("name", "params", "message"),
    [
        ("rob", {"gain": -1.0}, "gain must be positive"),
        ("rob", {"gain": 2000.0, "discretisation": "euler"}, r"gain \* dt must be below 1"),
        ("rob", {"discretisation": "rk45"}, "discretisation must be one of"),
        ("dob", {"inertia": (1.0,)}, r"inertia has shape \(1,\), expected \(2,\)"),
        ("bdob", {"U": 0.0}, "U must be > 0"),
        ("bdob", {"V": -1.0}, "V must be >= 0"),
        ("bdob", {"base": "neural"}, "base must be one of"),
        ("bdob", {"order": 3}, r"order must be one of \(1, 2\)"),
        ("bdob", {"k_noise": 5000.0, "order": 2}, "Nyquist"),
        ("fixed_band_dob", {"w_low": float("nan")}, "w_low must be positive"),
        ("energy", {"gain": float("inf")}, "gain must be positive"),
    ],
)
def test_bad_parameters_name_the_parameter(name, params, message):
    with pytest.raises(ValueError, match=message):
        detectors.make(name, ROBOT, **params)


def test_third_party_detector_by_entry_point(monkeypatch):
    module = types.ModuleType("my_detectors")

    class Doubled(ROB):
        name = "doubled"

        def _step(self, *args):
            return 2 * super()._step(*args)

    module.Doubled = Doubled
    monkeypatch.setitem(sys.modules, "my_detectors", module)

    class EntryPoint:
        name = "doubled"

        def load(self):
            return Doubled

    import bdob_gym.detectors.registry as registry

    monkeypatch.setattr(
        registry, "entry_points", lambda group: [EntryPoint()] if group == "bdob_gym.detectors" else []
    )
    assert "doubled" in detectors.names()
    assert isinstance(detectors.make("doubled", ROBOT), Doubled)
    assert isinstance(detectors.make("my_detectors:Doubled", ROBOT), Doubled)


def _valid(det):
    q, dq = ROBOT.home, np.zeros(2)
    out = det.reset(0.0, q, dq, NOMINAL.terms(q, dq).G)
    assert out.fault is None and not out.alarm
    return det


@pytest.mark.parametrize("name", ["rob", "dob", "fixed_band_dob", "bdob", "energy", "torque_threshold"])
def test_faults_raise_the_stop_signal_with_a_reason(name):
    det = _valid(detectors.make(name, ROBOT))
    q, dq = ROBOT.home, np.zeros(2)
    tau = NOMINAL.terms(q, dq).G
    cases = {
        "q[1] is not finite": (0.001, np.array([q[0], np.nan]), dq, tau),
        "dq has shape": (0.002, q, np.zeros(3), tau),
        "tau[0] is not finite": (0.003, q, dq, np.array([np.inf, 0.0])),
        "does not increase": (0.0, q, dq, tau),
        "implausible": (0.004, q, dq, np.array([1e12, 0.0])),
        "time stamp t is not a finite": (np.nan, q, dq, tau),
        "not numeric": (0.005, q, "abc", tau),
        "q is missing": (0.006, None, dq, tau),
    }
    for reason, (t, qq, dqq, tt) in cases.items():
        out = det.update(t, qq, dqq, tt)
        assert out.alarm and out.fault is not None and reason in out.fault, (reason, out.fault)
    out = det.update(0.010, q, dq, tau)  # valid again: the estimator restarts, its warm-up flagged
    assert out.alarm and out.fault == "warm-up after q is missing"
    for k in range(1, round(det.warmup_s / 1e-3) + 2):
        out = det.update(0.010 + k * 1e-3, q, dq, tau)
    assert out.fault is None and not out.alarm


finite = st.floats(allow_nan=True, allow_infinity=True, width=64)
vector = st.one_of(
    st.lists(finite, min_size=0, max_size=4).map(np.array),
    st.just(None),
    st.text(max_size=3),
    st.floats(allow_nan=True),
)


@settings(max_examples=150, deadline=None)
@given(
    steps=st.lists(
        st.tuples(st.floats(allow_nan=True, allow_infinity=True), vector, vector, vector, vector),
        min_size=1,
        max_size=8,
    )
)
def test_update_never_raises_and_fails_safe(steps):
    dets = [detectors.make(n, ROBOT, nominal=NOMINAL) for n in ("rob", "bdob", "energy", "dob")]
    for det in dets:
        _valid(det)
        for t, q, dq, tau, tau_cmd in steps:
            out = det.update(t, q, dq, tau, tau_cmd)
            if out.fault is not None:
                assert out.alarm
            else:
                assert np.all(np.isfinite(out.signal))


def test_bank_shares_terms_and_matches_single_detectors():
    names = ["rob", "bdob", "energy", "torque_threshold"]
    bank = DetectorBank([detectors.make(n, ROBOT, nominal=NOMINAL) for n in names])
    singles = [detectors.make(n, ROBOT) for n in names]
    rng = np.random.default_rng(0)
    q, dq = ROBOT.home.copy(), np.zeros(2)
    tau = NOMINAL.terms(q, dq).G + rng.normal(0, 0.1, 2)
    outs = bank.reset(0.0, q, dq, tau)
    for d in singles:
        d.reset(0.0, q, dq, tau)
    for k in range(1, 200):
        dq = rng.normal(0, 0.1, 2)
        q = q + dq * 1e-3
        tau = NOMINAL.terms(q, dq).G + rng.normal(0, 0.1, 2)
        outs = bank.update(k * 1e-3, q, dq, tau)
        for d in singles:
            np.testing.assert_allclose(outs[d.name].signal, d.update(k * 1e-3, q, dq, tau).signal, atol=1e-12)
    assert outs["rob"].fault is None
    bad = bank.update(0.5, q, np.array([np.nan, 0.0]), tau)
    assert all(o.alarm and o.fault for o in bad.values())


def test_rob_params_are_typed():
    assert RobParams().gain == 50.0
    with pytest.raises(ValueError, match="params must be a RobParams"):
        ROB(ROBOT, params={"gain": 3})
