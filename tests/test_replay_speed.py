"""The band-pass family's compiled offline replay (`bdob_gym.detectors.kernels.momentum_band_rows`,
`dob_band_rows`, `highpass_rows`) gives the online numbers, within 1e-9, on long moving recordings.

Speed is measured by ``scripts/bench_detectors.py``, not here: a timing assertion on a shared machine
fails by chance. These tests make sure that the fast path is the one taken (a segment replayed online
would compare online with online) and that it stays equal to stepping online."""

from __future__ import annotations

import numpy as np
import pytest

from bdob_gym import detectors, robots
from bdob_gym.detectors import Recording
from bdob_gym.nominal import NominalModel
from bdob_gym.simulation import ArmSimulation
from tests.helpers import paper_cycle, record

DT = 1e-3
SECONDS = 12  # past t = 5 s, the steps of stamps k dt differ in their last bits by more than 1e-12


@pytest.fixture(scope="module")
def panda():
    robot = robots.make("panda")
    return robot, NominalModel(robot)


@pytest.fixture(scope="module")
def moving(panda):
    """The paper's cycle on the panda (paper model error, realistic sensors), with stamps k dt: a uniform
    time line that `evaluate` replays in one compiled segment."""
    robot, _ = panda
    sim = ArmSimulation(
        robot, model_error="paper", sensors="realistic", trajectory=paper_cycle(robot), horizon_s=SECONDS
    )
    rec = record(sim, round(SECONDS / DT), seed=4)[0]
    t = np.arange(len(rec)) * DT
    return Recording(t=t, q=rec.q, dq=rec.dq, tau=rec.tau, tau_cmd=rec.tau_cmd)


def online(det, rec: Recording, nominal: NominalModel) -> np.ndarray:
    """`reset` on row 0, then `update` on every row, with the nominal terms of one batch."""
    batch = nominal.terms_batch(rec.q, rec.dq) if det.needs_terms else None
    out = np.empty((len(rec), det.channels))
    for k in range(len(rec)):
        terms = None if batch is None else batch.at(k, rec.q[k], rec.dq[k])
        if k == 0:
            out[k] = det.reset(rec.t[k], rec.q[k], rec.dq[k], rec.tau[k], terms=terms).signal
            continue
        cmd = None if rec.tau_cmd is None else rec.tau_cmd[k]
        out[k] = det.update(rec.t[k], rec.q[k], rec.dq[k], rec.tau[k], cmd, terms=terms).signal
    return out


def offline(det, rec: Recording, monkeypatch) -> np.ndarray:
    """`evaluate`, refusing the online fallback for segments whose time step changes."""

    def refuse(*args, **kwargs):
        raise AssertionError("a segment was replayed online, not by the compiled offline path")

    monkeypatch.setattr(det, "_replay", refuse)
    return det.evaluate(rec).signal


VARIANTS = [
    ("bdob", {}),
    ("bdob", {"base": "dob"}),
    ("bdob", {"order": 2}),
    ("bdob", {"discretisation": "euler"}),
    ("bdob", {"base": "dob", "order": 2}),
    ("fixed_band_dob", {}),
    ("fixed_band_dob", {"base": "dob"}),
]


@pytest.mark.parametrize(("name", "params"), VARIANTS)
def test_offline_equals_online_on_a_long_moving_recording(name, params, panda, moving, monkeypatch):
    robot, nominal = panda
    det = detectors.make(name, robot, nominal=nominal, **params)
    off = offline(det, moving, monkeypatch)
    on = online(det, moving, nominal)
    assert np.all(np.isfinite(on)) and np.all(np.isfinite(off))
    assert np.max(np.abs(on)) > 0.1  # a signal, not zeros compared with zeros
    assert np.max(np.abs(off - on)) <= 1e-9


def test_bdob_corner_varies_and_replay_follows_it(panda, moving, monkeypatch):
    """bdob on a moving arm: the high-pass corner V max|q'| + U changes every sample, over a wide range,
    and the compiled replay follows it as online does (a constant corner would not: checked against it)."""
    robot, nominal = panda
    det = detectors.make("bdob", robot, nominal=nominal)
    corner = det.corner(moving.dq)
    assert corner.min() == pytest.approx(det.params.U, abs=0.5)  # at the stops
    assert corner.max() > 3 * corner.min()  # V max|q'| reaches 6 rad/s on the cycle
    assert np.count_nonzero(np.diff(corner)) > 0.9 * (len(corner) - 1)
    off = offline(det, moving, monkeypatch)
    on = online(det, moving, nominal)
    assert np.max(np.abs(off - on)) <= 1e-9
    fixed = detectors.make("fixed_band_dob", robot, nominal=nominal, w_low=float(det.params.U))
    assert np.max(np.abs(fixed.evaluate(moving).signal - on)) > 1e-3


def test_offline_equals_online_across_a_fault_restart(panda, moving, monkeypatch):
    """A NaN in the middle splits the recording into two compiled segments; the second restarts from its
    first row (`_init`), as online after the fault."""
    robot, nominal = panda
    dq = moving.dq.copy()
    dq[len(dq) // 2, 3] = np.nan
    rec = Recording(t=moving.t, q=moving.q, dq=dq, tau=moving.tau, tau_cmd=moving.tau_cmd)
    for name in ("bdob", "fixed_band_dob"):
        det = detectors.make(name, robot, nominal=nominal)
        off = offline(det, rec, monkeypatch)
        on = online(det, rec, nominal)
        both = np.isfinite(on)
        np.testing.assert_array_equal(both, np.isfinite(off))
        assert not np.all(both)
        assert np.max(np.abs(off[both] - on[both])) <= 1e-9


def test_offline_equals_online_with_non_contiguous_inputs(panda, moving, monkeypatch):
    """Columns of a wider log (strided arrays) go through the same compiled path."""
    robot, nominal = panda
    wide = np.hstack([moving.q, moving.dq, moving.tau])
    n = robot.dof
    rec = Recording(t=moving.t, q=wide[:, :n], dq=wide[:, n : 2 * n], tau=wide[:, 2 * n :])
    assert not rec.dq.flags.c_contiguous
    det = detectors.make("bdob", robot, nominal=nominal)
    off = offline(det, rec, monkeypatch)
    on = online(det, rec, nominal)
    assert np.max(np.abs(off - on)) <= 1e-9


@pytest.mark.parametrize(("name", "params"), [v for v in VARIANTS if v[1].get("order", 1) == 1])
def test_order_one_replay_follows_online_at_late_stamps(name, params, panda, moving, monkeypatch):
    """Stamps that start at 3000 s (a long log's): their steps differ from one row to the next by 1e-10
    relative, so online recomputes the low-pass pole now and then; the compiled loop does the same."""
    robot, nominal = panda
    rec = Recording(t=3000.0 + moving.t, q=moving.q, dq=moving.dq, tau=moving.tau, tau_cmd=moving.tau_cmd)
    det = detectors.make(name, robot, nominal=nominal, **params)
    assert np.max(np.abs(offline(det, rec, monkeypatch) - online(det, rec, nominal))) <= 1e-9


def test_order_one_segment_loop_follows_online_with_jittered_steps(panda, moving):
    """The order-1 loop steps each row with its own time step and the online rules (Adams-Moulton only
    after two equal steps, the pole's recomputation), so it gives online's numbers even on rows that are
    not uniformly sampled (which `evaluate` replays online today)."""
    robot, nominal = panda
    rng = np.random.default_rng(5)
    t = np.concatenate([[0.0], np.cumsum(DT + rng.uniform(0.0, 2e-4, len(moving) - 1))])
    t[3000:3100] = t[2999] + DT * np.arange(1, 101)  # a run of equal steps inside the jitter
    t[3100:] += t[3099] + DT - t[3100]
    rec = Recording(t=t, q=moving.q, dq=moving.dq, tau=moving.tau, tau_cmd=moving.tau_cmd)
    batch = nominal.terms_batch(rec.q, rec.dq)
    for base in ("momentum", "dob"):
        det = detectors.make("bdob", robot, nominal=nominal, base=base)
        det._fresh()
        off = det._run(rec, batch, 0, len(rec))
        assert np.max(np.abs(off - online(det, rec, nominal))) <= 1e-9
