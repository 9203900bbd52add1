"""The model-error reduction metric by cause (`bdob_gym.paper.reduction`)."""

import json
import math

import numpy as np
import pytest

from bdob_gym.paper import reduction, reduction_report
from bdob_gym.simulation import sensors

DT = 1e-3


def _t(seconds: float = 4.0) -> np.ndarray:
    return np.arange(round(seconds / DT)) * DT


def _tau_err() -> np.ndarray:
    """Two joints of smooth model error over one 4 s cycle, N m."""
    t = _t()
    w = 2 * math.pi / 4.0
    return np.column_stack([0.8 * np.sin(w * t) + 0.2 * np.cos(3 * w * t), 0.3 * np.sin(2 * w * t + 0.4)])


def test_offset_removed_by_the_band_is_not_model_error_removed():
    tau_err = _tau_err()
    offset = np.array([2.0, -2.0])  # the torque sensors' offsets, N m
    rob_model, rob_both = tau_err, tau_err + offset
    bdob = 0.5 * tau_err  # the band removed the offset and halved the model error
    assert reduction.rms_removed(rob_model, bdob) == pytest.approx(0.5, abs=1e-12)
    pooled = reduction.rms_removed(rob_both, bdob)
    assert pooled > 0.8  # what pooling with the offset reports
    # an offset changes no band: the band metric reads the same with or without it
    assert reduction.band_removed(rob_both, bdob) == pytest.approx(reduction.band_removed(rob_model, bdob))
    assert reduction.band_removed(rob_model, bdob + 3.0) == pytest.approx(0.5)
    assert reduction.band(rob_both) == pytest.approx(reduction.band(rob_model))


def test_known_values_on_sinusoids():
    t = _t()
    s = np.sin(2 * math.pi * t / 4.0)
    assert reduction.rms(3 * s) == pytest.approx(3 / math.sqrt(2), rel=1e-9)
    assert reduction.band(3 * s)[0] == pytest.approx(6.0, rel=1e-6)
    # joints pooled: RMS over every sample of every joint, bands summed over joints
    rob = np.column_stack([3 * s, 4 * s])
    bdob = np.column_stack([1 * s, 0 * s])
    assert reduction.rms_removed(rob, bdob) == pytest.approx(1 - math.sqrt(1 / 25), rel=1e-9)
    assert reduction.band_removed(rob, bdob) == pytest.approx(1 - 2 / 14, rel=1e-6)
    # 1-D signals are one joint; the shapes must agree
    assert reduction.rms_removed(2 * s, s) == pytest.approx(0.5)
    with pytest.raises(ValueError):
        reduction.rms_removed(rob, bdob[:, :1])
    with pytest.raises(ValueError):
        reduction.rms_removed(np.zeros((10, 2)), np.zeros((10, 2)))


def test_share_above_corner_on_constructed_spectra():
    t = _t(8.0)
    low, high = np.sin(1.0 * t)[:, None], np.sin(40.0 * t)[:, None]
    # lines at pi/2 and 5 pi/2 rad/s (period 4 s) over two periods: half the energy above 5 rad/s
    w = 2 * math.pi / 4.0
    x = (np.sin(w * t) + np.cos(5 * w * t))[:, None]
    assert reduction.periodic_share_above(x, DT, 4.0, 5.0) == pytest.approx(0.5, abs=1e-9)
    # a mean of 1 (energy 1 against 0.5 per line) counts below any corner: 0.5 / 2
    assert reduction.periodic_share_above(x + 1.0, DT, 4.0, 5.0) == pytest.approx(0.25, abs=1e-9)
    corner = np.full(len(t), 5.0)
    assert np.all(reduction.share_above_corner(high, corner, DT)["share"] > 0.95)
    assert np.all(reduction.share_above_corner(np.full((len(t), 1), 2.0), corner, DT)["share"] == 0.0)
    assert np.mean(reduction.share_above_corner(low, corner, DT, window_s=4.0)["share"]) < 0.05


def test_tau_err_vanishes_with_the_exact_model():
    bench = reduction._Bench(1)
    ideal = sensors.resolve("ideal")
    exact = bench.run("exact", ideal, plant=0, with_tau_err=True)
    wrong = bench.run("paper", ideal, plant=0, with_tau_err=True)
    assert reduction.rms(exact.tau_err) < 1e-5  # N m
    assert reduction.rms(wrong.tau_err) > 1e-2
    # ROB sees -tau_err through its low-pass: they agree in shape and sign
    corr = np.corrcoef(wrong.rob[:, 1], -wrong.tau_err[:, 1])[0, 1]
    assert corr > 0.99


def _finite_rows(rows):
    for row in rows:
        for key in ("rob_rms_nm", "bdob_rms_nm", "rms_removed", "band_removed"):
            lo, hi = row[key + "_ci"]
            assert all(np.isfinite([row[key], lo, hi]))
            assert lo - 1e-12 <= row[key] <= hi + 1e-12


def test_by_cause_structure_and_intervals():
    out = reduction.by_cause([0, 1], cycles=1, n_boot=200)
    json.dumps(out)
    assert [r["condition"] for r in out["rows"]] == [
        "model error alone",
        "sensor errors alone",
        "both (the old report's figure)",
        "mass and inertia alone",
    ]
    _finite_rows(out["rows"])
    alone, _, both, _ = out["rows"]
    # the offset inflates the pooled figure; the model error alone is what the band removed of model error
    assert both["rms_removed"] > alone["rms_removed"]
    assert both["rob_mean_energy_share"] > alone["rob_mean_energy_share"]
    lo, hi = out["inflation_ci"]
    assert lo <= out["inflation"] <= hi


def test_where_it_stays_notes_and_plot(tmp_path):
    bc = reduction.by_cause([0], cycles=2, n_boot=50)
    wr = reduction.where_it_stays([0], cycles=2, n_boot=50)
    json.dumps(wr)
    assert wr["check"]["tau_err_exact_model_rms_nm"] < 1e-5
    assert wr["check"]["rob_vs_lowpassed_tau_err"] < 1e-3
    shares = [p["time_share"] for p in wr["phases"]]
    assert sum(shares) == pytest.approx(1.0)
    assert sum(p["bdob_energy_share"] for p in wr["phases"]) == pytest.approx(1.0)
    assert 0 <= wr["premise"]["share_above_corner"] <= 1
    assert {c["cause"] for c in wr["causes"]} == set(reduction.CAUSES)
    rms_alone = [c["alone"]["bdob_rms_nm"] for c in wr["causes"]]
    assert rms_alone == sorted(rms_alone, reverse=True)
    _finite_rows([c["alone"] for c in wr["causes"]])
    lines = reduction_report.notes(bc, wr)
    assert any(line.startswith("| model error alone |") for line in lines)
    assert any(line.startswith("**Conclusion.**") for line in lines)
    path = reduction_report.plot(tmp_path, wr)
    assert path.exists() and path.stat().st_size > 10_000
    with pytest.raises(ValueError):
        reduction.where_it_stays([0], cycles=1)
