"""Sensor statistics against their spec, fault injection, validation."""

import dataclasses
import math

import numpy as np
import pytest

from bdob_gym.simulation.sensors import FaultSpec, Sensors, SensorSpec, preset

N = 7


def test_offsets_gains_and_noise_match_the_spec():
    spec = SensorSpec(torque_offset_nm=2.0, torque_gain_error=0.05, torque_noise_nm=0.1)
    sensors = Sensors(spec, N, 1e-3)
    offsets, gains = [], []
    for seed in range(400):
        sensors.reset(np.random.default_rng(seed), 1.0)
        offsets.append(sensors.offset)
        gains.append(sensors.gain)
    offsets, gains = np.concatenate(offsets), np.concatenate(gains)
    # U(-2, 2): mean 0, std 2/sqrt(3), bounded; 2800 draws, 5 standard errors.
    assert abs(offsets.mean()) < 5 * (2 / math.sqrt(3)) / math.sqrt(offsets.size)
    assert offsets.std() == pytest.approx(2 / math.sqrt(3), rel=0.05)
    assert np.max(np.abs(offsets)) <= 2.0 and np.max(np.abs(offsets)) > 1.95
    assert gains.std() == pytest.approx(0.05 / math.sqrt(3), rel=0.05)
    # White noise: std as stated and uncorrelated between samples.
    sensors.reset(np.random.default_rng(1), 1.0)
    tau_J = np.full(N, 3.0)
    samples = np.array([sensors.read(0.0, np.zeros(N), np.zeros(N), tau_J)["tau"] for _ in range(20000)])
    expected_mean = sensors.gain * tau_J + sensors.offset
    np.testing.assert_allclose(samples.mean(axis=0), expected_mean, atol=5 * 0.1 / math.sqrt(20000))
    np.testing.assert_allclose(samples.std(axis=0), 0.1, rtol=0.03)
    noise = samples[:, 0] - expected_mean[0]
    assert abs(np.corrcoef(noise[:-1], noise[1:])[0, 1]) < 0.03


def test_quantisation_and_encoder_differencing():
    spec = SensorSpec(torque_resolution_nm=0.01, encoder_counts=2**12, velocity="difference")
    sensors = Sensors(spec, 1, 1e-3)
    sensors.reset(np.random.default_rng(0), 1.0)
    delta = 2 * np.pi / 2**12
    rng = np.random.default_rng(5)
    q_prev = None
    for _ in range(500):
        q = rng.uniform(-3, 3, 1)
        out = sensors.read(0.0, q, np.zeros(1), rng.uniform(-5, 5, 1))
        assert abs(out["q"][0] - q[0]) <= delta / 2 + 1e-15
        assert out["q"][0] / delta == pytest.approx(round(out["q"][0] / delta), abs=1e-9)
        assert out["tau"][0] / 0.01 == pytest.approx(round(out["tau"][0] / 0.01), abs=1e-9)
        if q_prev is not None:
            assert out["dq"][0] == pytest.approx((out["q"][0] - q_prev) / 1e-3)
        q_prev = out["q"][0]


def test_motor_encoder_velocity_resolves_a_hundredth_of_the_joint_encoder():
    """The motor-side encoder (2^17 counts behind 100:1, differenced at 1 kHz): a velocity step of
    2 pi / (2^17 100) / 1 ms = 4.8e-4 rad/s, 100 / 8 = 12.5 times finer than the 20-bit joint encoder."""
    motor, joint = preset("motor_encoder"), preset("differenced")
    step = motor.encoder_resolution_rad / 1e-3
    assert step == pytest.approx(4.79e-4, rel=1e-3)
    assert joint.encoder_resolution_rad / motor.encoder_resolution_rad == pytest.approx(12.5)
    sensors = Sensors(dataclasses.replace(motor, torque_noise_nm=0.0), 1, 1e-3)
    sensors.reset(np.random.default_rng(0), 1.0)
    speeds = []
    for k in range(200):  # a constant 0.3 rad/s: every differenced sample is a whole number of steps
        speeds.append(
            sensors.read(k * 1e-3, np.array([0.3 * k * 1e-3]), np.array([0.3]), np.zeros(1))["dq"][0]
        )
    speeds = np.array(speeds[1:])
    assert np.allclose(speeds / step, np.round(speeds / step), atol=1e-6)
    assert np.abs(speeds - 0.3).max() <= step + 1e-12
    assert abs(speeds.mean() - 0.3) < 1e-2 * step * 10


def test_fault_schedule_rate_and_effects():
    spec = SensorSpec(faults=FaultSpec(rate_per_s=20.0))
    sensors = Sensors(spec, N, 1e-3)
    counts = [len(sensors.reset(np.random.default_rng(s), 10.0)) for s in range(50)]
    assert np.mean(counts) == pytest.approx(200, rel=0.05)  # Poisson(rate * horizon)
    faults = sensors.reset(np.random.default_rng(11), 10.0)
    assert {f.kind for f in faults} == {"dropout", "stuck", "spike", "drift", "nan"}
    seen = {kind: False for kind in ("nan", "spike", "stuck")}
    for k in range(10000):
        t = k * 1e-3
        value = float(k)
        out = sensors.read(t, np.full(N, value * 1e-3), np.full(N, 1.0), np.full(N, value))
        for f in sensors.active_faults(t):
            if f.kind == "nan":
                assert np.isnan(out[f.channel][f.joint])
                seen["nan"] = True
            elif f.kind == "spike" and not sensors.active_faults(t)[1:]:
                assert out["tau"][f.joint] != value or f.channel != "tau"
                seen["spike"] = True
            elif (
                f.kind == "stuck"
                and f.channel == "tau"
                and t > f.t_start + 2e-3
                and len(sensors.active_faults(t)) == 1
            ):
                assert out["tau"][f.joint] < value
                seen["stuck"] = True
    assert all(seen.values())


def test_ideal_sensors_are_exact():
    sensors = Sensors(preset("ideal"), N, 1e-3)
    sensors.reset(np.random.default_rng(0), 1.0)
    q, dq, tau = np.arange(N) * 0.1, np.arange(N) * 0.2, np.arange(N) * 1.5
    out = sensors.read(0.0, q, dq, tau)
    np.testing.assert_array_equal(out["q"], q)
    np.testing.assert_array_equal(out["dq"], dq)
    np.testing.assert_array_equal(out["tau"], tau)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"torque_offset_nm": -1.0}, "torque_offset_nm must be a finite non-negative"),
        ({"torque_noise_nm": float("nan")}, "torque_noise_nm must be a finite non-negative"),
        ({"torque_gain_error": 1.5}, "torque_gain_error must be below 1"),
        ({"encoder_counts": -3}, "encoder_counts must be a non-negative integer"),
        ({"velocity": "magic"}, "velocity must be 'drive' or 'difference'"),
    ],
)
def test_bad_sensor_spec_names_the_parameter(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SensorSpec(**kwargs)


def test_bad_fault_spec_names_the_parameter():
    with pytest.raises(ValueError, match="faults.kinds"):
        FaultSpec(kinds=("gremlin",))
    with pytest.raises(ValueError, match="faults.rate_per_s"):
        FaultSpec(rate_per_s=-1)
    with pytest.raises(ValueError, match="unknown sensor preset"):
        preset("perfect")


def _numpy_sensors(spec, gain, offset, rng, dt):
    """The sensor model (no faults) as plain numpy with a generator draw per sample: the reference."""
    q_prev = None

    def quantise(value, step):
        return np.round(value / step) * step if step else value

    def read(q, dq, tau_J):
        nonlocal q_prev
        tau = gain * tau_J + offset
        if spec.torque_noise_nm:
            tau = tau + rng.normal(0.0, spec.torque_noise_nm, len(q))
        tau = quantise(tau, spec.torque_resolution_nm)
        q_meas = quantise(np.array(q, dtype=float), spec.encoder_resolution_rad)
        if spec.velocity == "difference":
            dq_meas = np.zeros(len(q)) if q_prev is None else (q_meas - q_prev) / dt
        else:
            dq_meas = np.array(dq, dtype=float)
            if spec.velocity_noise_rad_s:
                dq_meas = dq_meas + rng.normal(0.0, spec.velocity_noise_rad_s, len(q))
        q_prev = q_meas
        return {"q": q_meas, "dq": dq_meas, "tau": tau}

    return read


def _inputs(rng, k, spec):
    q, dq, tau_J = rng.uniform(-3, 3, N), rng.uniform(-2, 2, N), rng.uniform(-80, 80, N)
    if k % 50 == 0:  # values on the rounding boundaries of the quantisers
        tau_J[:] = (np.arange(N) + 0.5) * 0.01
        q[:] = (np.arange(N) + 0.5) * spec.encoder_resolution_rad
    return q, dq, tau_J


@pytest.mark.parametrize(
    "spec",
    [
        preset("ideal"),
        preset("realistic"),
        preset("differenced"),
        preset("motor_encoder"),
        SensorSpec(torque_noise_nm=0.1),
        SensorSpec(torque_resolution_nm=0.01, encoder_counts=2**12),
    ],
    ids=["ideal", "realistic", "differenced", "motor_encoder", "noise-only", "quantised"],
)
def test_compiled_sample_is_bit_identical_to_the_numpy_model(spec):
    """`Sensors.read` (compiled sample, noise drawn in blocks) against the model in plain numpy with a
    generator call per sample, same seeds: the same numbers, bit for bit."""
    sensors = Sensors(spec, N, 2e-3)
    for seed in range(3):
        sensors.reset(np.random.default_rng(seed), 2.0, np.random.default_rng(seed + 10))
        reference = _numpy_sensors(spec, sensors.gain, sensors.offset, np.random.default_rng(seed), 2e-3)
        rng = np.random.default_rng(seed + 20)
        for k in range(1000):  # several noise blocks
            q, dq, tau_J = _inputs(rng, k, spec)
            a, b = sensors.read(k * 2e-3, q, dq, tau_J), reference(q.copy(), dq.copy(), tau_J.copy())
            for channel in ("q", "dq", "tau"):
                np.testing.assert_array_equal(a[channel], b[channel])
                assert a[channel] is not q and a[channel] is not dq  # the inputs are not kept


def test_compiled_and_numpy_paths_agree_with_faults_and_mixed_inputs():
    """With faults, and when some samples come as lists (the numpy path), the numbers stay the same."""
    spec = dataclasses.replace(preset("realistic"), faults=FaultSpec(rate_per_s=20.0))
    fast, mixed = Sensors(spec, N, 2e-3), Sensors(spec, N, 2e-3)
    for seed in range(3):
        fast.reset(np.random.default_rng(seed), 2.0)
        mixed.reset(np.random.default_rng(seed), 2.0)
        assert fast.faults
        rng = np.random.default_rng(seed + 20)
        for k in range(1000):
            q, dq, tau_J = _inputs(rng, k, spec)
            t = k * 2e-3
            a = fast.read(t, q, dq, tau_J)
            b = mixed.read(t, list(q), list(dq), list(tau_J)) if k % 3 else mixed.read(t, q, dq, tau_J)
            for channel in ("q", "dq", "tau"):
                np.testing.assert_array_equal(a[channel], b[channel])
