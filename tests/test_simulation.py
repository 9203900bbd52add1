"""Closed loop: tracking under model error, the stop reaction, seeded reproducibility, bad input."""

import hashlib
import subprocess
import sys

import numpy as np
import pytest

from bdob_gym.control import PointToPoint
from bdob_gym.simulation import ArmSimulation

PAPER_CYCLE = PointToPoint(
    np.deg2rad([[0, 0, 0, 0, 0, 0, 0], [0, -30, -30, 30, -30, -30, 30]]), (2.0, 2.0), cycle=True
)
TRACKING_TOLERANCE_DEG = 1.0
STANDSTILL_RAD_S = 0.02  # 1.1 deg/s; encoder-differencing noise alone moves the arm by ~0.005 rad/s


def test_keti7_tracks_the_paper_cycle_under_the_paper_model_error():
    sim = ArmSimulation("keti7", model_error="paper", sensors="realistic", trajectory=PAPER_CYCLE)
    worst = 0.0
    sim.reset(seed=0)
    for _ in range(8000):  # two 4 s cycles
        sample = sim.step()
        q_ref, _, _ = PAPER_CYCLE.sample(sample.signals.t)
        worst = max(worst, float(np.max(np.abs(q_ref - sample.truth.q))))
    assert np.rad2deg(worst) < TRACKING_TOLERANCE_DEG
    assert sample.signals.t == pytest.approx(8.0)


@pytest.mark.parametrize("stop_time_s", [0.1, 0.3])
def test_stop_reaction_reaches_standstill_within_its_time(stop_time_s):
    sim = ArmSimulation(
        "keti7", model_error="paper", sensors="realistic", trajectory=PAPER_CYCLE, stop_time_s=stop_time_s
    )
    sim.reset(seed=1)
    for _ in range(1000):  # 1 s: mid-move, at peak speed
        sample = sim.step()
    assert np.max(np.abs(sample.truth.dq)) > 0.3
    sample = sim.step(stop=True)
    t_stop = sample.signals.t
    speeds = []
    while sample.signals.t < t_stop + stop_time_s + 0.2:
        sample = sim.step(stop=False)  # the stop latches
        speeds.append((sample.signals.t - t_stop, float(np.max(np.abs(sample.truth.dq)))))
    assert sim.controller.stopped
    times = np.array([t for t, _ in speeds])
    fast = np.array([v for _, v in speeds]) > STANDSTILL_RAD_S
    reached = times[np.flatnonzero(fast)[-1] + 1]  # from here on the arm stays below the threshold
    assert reached <= stop_time_s + 0.002
    assert max(v for t, v in speeds if t > stop_time_s + 0.1) < STANDSTILL_RAD_S / 2


def _fingerprint(seed: int) -> str:
    sim = ArmSimulation("panda", model_error="paper", sensors="faulty", horizon_s=1.0)
    sample = sim.reset(seed=seed)
    digest = hashlib.sha256()
    digest.update(np.concatenate([sim.model_error.mass_factor, sim.sensors.offset]).tobytes())
    digest.update(repr(sim.sensors.faults).encode())
    for _ in range(300):
        sample = sim.step()
        digest.update(np.concatenate([sample.signals.q, sample.signals.dq, sample.signals.tau]).tobytes())
    return digest.hexdigest()


def test_same_seed_same_plant_sensors_and_faults_in_two_processes():
    here = _fingerprint(3)
    code = "from tests.test_simulation import _fingerprint; print(_fingerprint(3))"
    there = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert there.stdout.strip() == here
    assert _fingerprint(4) != here


def test_bad_construction_names_the_parameter():
    with pytest.raises(ValueError, match="unknown robot name"):
        ArmSimulation("r2d2")
    with pytest.raises(ValueError, match="unknown model error preset"):
        ArmSimulation("planar2", model_error="huge")
    with pytest.raises(ValueError, match="control_dt .* whole multiple of physics_dt"):
        ArmSimulation("planar2", control_dt=1e-3, physics_dt=3e-4)
    with pytest.raises(ValueError, match="stop_time_s must be a positive"):
        ArmSimulation("planar2", stop_time_s=0.0)
    with pytest.raises(ValueError, match="physics_dt must be a positive"):
        ArmSimulation("planar2", physics_dt=float("nan"))
