"""``bdob-gym reproduce --quick``: the report is complete and states every target, met or not; the targets
met on the quick variant's fewer seeds stay met; the ablation machinery scores variants as it claims."""

import json
from functools import lru_cache

import pytest

from bdob_gym.cli import main
from bdob_gym.paper import ablation, ablation_report, diagnosis, reproduce
from bdob_gym.truth import Contact

N_TARGETS = 14


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    assert main(["reproduce", "--quick", "--out", str(out)]) == 0
    return out, json.loads((out / "paper.json").read_text())


def _ours(result: dict) -> dict:
    return result["setups"]["ours"]


def test_reproduce_quick_writes_the_table_and_figures(quick, capsys):
    out, result = quick
    assert list(result["setups"]) == [s.name for s in reproduce.SETUPS] == ["ours", "paper_likely"]
    for setup in result["setups"].values():
        assert len(setup["targets"]) == N_TARGETS and all(
            isinstance(t["met"], bool) for t in setup["targets"]
        )
    likely = result["setups"]["paper_likely"]
    assert likely["simulation"]["controller_model"] == "true" and likely["sensors"] == "motor_encoder"
    assert (
        _ours(result)["simulation"]["controller_model"] == "nominal"
        and _ours(result)["sensors"] == "realistic"
    )
    assert [row["n"] for row in result["table1"]] == [2, 3, 4, 5, 6, 7]
    assert all(row["fraction_below"]["tau_err"] >= 0.99 for row in result["table1"])
    assert (
        _ours(result)["experiment"]["collisions"] >= 10 and _ours(result)["simulation"]["bdob_detected"] >= 1
    )
    text = (out / "REPRODUCTION.md").read_text()
    # the scorecard leads: one row per target, our figure and met under each setup
    card = result["scorecard"]
    assert len(card) == N_TARGETS and all({"ours", "paper_likely"} <= set(row) for row in card)
    header = text.index("| quantity | paper | ours (realistic) | ours (paper's likely setup) | target | met")
    assert header < text.index("## ")
    met_cells = [line.rsplit("|", 2)[-2].strip() for line in text.splitlines() if line.startswith("| ")]
    assert (
        sum(c in ("yes / yes", "yes / **no**", "**no** / yes", "**no** / **no**") for c in met_cells)
        == N_TARGETS
    )
    for name in (
        "fig2_simulation.png",
        "fig5_experiment.png",
        "table1_spectrum.png",
        "ablation_sweeps.png",
        "ablation_tradeoff.png",
        "model_error_over_cycle.png",
    ):
        assert (out / name).stat().st_size > 10_000
        assert f"![{name}]({name})" in text
    assert "## Ablation" in text and "### keti7" in text and "### panda" in text


def test_reproduce_quick_targets(quick):
    """The targets the quick variant meets, asserted (the others are explained in the notes)."""
    out, result = quick
    met = {t["quantity"]: t["met"] for t in _ours(result)["targets"]}
    for prefix in (
        "Sim: BdDOB at 0.02 / 0.01 N m: collisions detected",
        "Exp: ROB at 1 N m",
        "Exp: BdDOB median delay",
        "Exp: torque-sensor offset",
        "Exp: stop on detection",
    ):
        assert next(v for k, v in met.items() if k.startswith(prefix)), prefix
    exp = _ours(result)["experiment"]
    assert exp["bdob_false_alarms_calibrated"] == 0
    assert exp["bdob_detected"] >= 0.8 * exp["collisions"]
    text = (out / "REPRODUCTION.md").read_text()
    # closed loop: every run whose collision is detected stops, soon after the first collision's onset
    # (detection within ms, then the alarm's sample), and the note states what the stop does to the force
    assert exp["first_collision_detected_runs"] > 0 and exp["detected_not_stopped_runs"] == 0
    assert exp["stop_delay_ms_median"] < 50
    assert "**Stop on detection.**" in text
    # the stop-on-detection row with each reaction (the quick variant: brake_hold and reflex)
    by = exp["first_collision_peak_n_by_reaction"]
    assert set(by) == {"brake_hold", "reflex"} and all(v["runs"] > 0 for v in by.values())
    assert by["brake_hold"]["median"] == pytest.approx(exp["first_collision_peak_n_median_open_closed"][1])
    assert any(
        t["quantity"].startswith("Exp: stop on detection with each reaction")
        for t in _ours(result)["targets"]
    )
    text = (out / "REPRODUCTION.md").read_text()
    # every target missed has its measured explanation
    missed = [t["quantity"] for t in _ours(result)["targets"] if not t["met"]]
    if any(q.startswith("Sim:") for q in missed):
        assert "the arm rings at" in text
    if any(q.startswith("Exp: BdDOB at 1 N m") for q in missed):
        assert "false-alarms on sensor noise" in text
    if any(q.startswith("Exp: model-error effect") for q in missed):
        assert "## Model-error reduction by cause" in text and "**Conclusion.**" in text


def test_diagnosis_separates_noise_and_the_reduction_separates_the_causes(quick):
    """The experiment diagnosis: less velocity noise never raises BdDOB's collision-free peak. The
    reduction: with the sensors' offsets in it the figure is higher than with model error alone (the
    offset the band removes is not model error), and the model error left is led by Coulomb friction."""
    _, result = quick
    gap = result["diagnosis"]["experiment"]
    peaks = [row["bdob_peak_nm"] for row in gap["sensors"]]
    assert peaks[0] > peaks[1] >= peaks[2] - 1e-9
    for setup in result["setups"].values():
        alone, _, both, _ = setup["reduction"]["rows"]
        assert both["rms_removed"] > alone["rms_removed"] + 0.1
    assert result["setups"]["paper_likely"]["reduction"]["sensors"] == "motor_encoder"
    where = result["where_model_error_stays"]
    assert where["causes"][0]["cause"] == "Coulomb friction"
    sim = result["diagnosis"]["simulation"]["by_omega"][0]
    assert sim["ringing_hz_median"] * 2 * 3.14159 > 3 * sim["corner_rad_s_median"]
    assert diagnosis.velocity_step_rad_s(2**20, 1) == pytest.approx(2 * 3.141592653589793 / 2**20 / 1e-3)


@lru_cache(maxsize=1)
def _tiny() -> ablation.Dataset:
    return ablation.record("keti7", plants=1, calibration_episodes=1, test_episodes=1, duration_s=4.0)


def test_ablation_rows_align_with_the_grid():
    grid = ablation.Grid(V_factors=(0.0, 1.0), U=(2.0,), K_noise=(100.0,), w_low=(10.0,))
    expected = ablation.variants(7, grid)
    assert [v.group for v in expected] == ["V", "V", "U", "K_noise", "band", "band"] + ["base"] * 5
    assert [v.params.get("V") for v in expected[:2]] == [0.0, 12.0]
    assert sum(v.paper for v in expected) == 5  # the paper's choice once per group
    rows = ablation.run([_tiny()], grid)
    assert [(r["group"], r["label"]) for r in rows] == [(v.group, v.label) for v in expected]
    assert all(r["robot"] == "keti7" and len(r["tradeoff"]) == len(ablation.TRADEOFF_SCALES) for r in rows)
    # the paper's choice gives identical scores wherever it appears
    papers = [r for r in rows if r["paper"]]
    assert len({(r["detected"], r["false_alarms"], r["threshold_nm_mean"]) for r in papers}) == 1


def test_ablation_v_zero_lowers_the_corner_and_false_alarms_more():
    """V = 0 (corner U at any speed) against V = 2(n - 1) on the same data: a lower corner during motion
    passes more model error, so the collision-free peak, and with it the calibrated threshold, is higher.
    (False alarms on these few test episodes are too few to order the two: 0 and 0 once the contacts land
    on their links.)"""
    data = _tiny()
    grid = ablation.Grid(V_factors=(0.0, 1.0), U=(2.0,), K_noise=(100.0,), w_low=(10.0,))
    v0, v12 = (v for v in ablation.variants(7, grid) if v.group == "V")
    from bdob_gym.nominal import NominalModel
    from bdob_gym.robots import catalogue

    robot = catalogue.make("keti7")
    nominal = NominalModel(robot)
    dq = data.plants[0].tests[0][0].recording.dq
    moving = abs(dq).max(axis=1) > 0.05
    assert (v0.make(robot, nominal).corner(dq[moving]) < v12.make(robot, nominal).corner(dq[moving])).all()
    r0, r12 = ablation.score(data, v0), ablation.score(data, v12)
    assert r0["threshold_nm_mean"] > r12["threshold_nm_mean"]
    # one trade-off point per scale; detection need not fall with the scale: a detection needs the alarm
    # to rise inside the window, and a lower threshold can raise it before the touch (a masked collision)
    rate = [p["detection_rate"] for p in r12["tradeoff"]]
    assert len(rate) == len(ablation.TRADEOFF_SCALES) and all(0.0 <= r <= 1.0 for r in rate)


def test_ablation_plots_and_markdown(tmp_path):
    rows = ablation.run([_tiny()], ablation.QUICK_GRID)
    paths = ablation_report.plots(tmp_path, rows)
    assert [p.name for p in paths] == ["ablation_sweeps.png", "ablation_tradeoff.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)
    text = "\n".join(ablation_report.markdown(rows, [_tiny()]))
    assert "### keti7" in text and "Where an alternative beats the paper's choice" in text


def test_ablation_validates_its_parameters():
    with pytest.raises(ValueError, match="group"):
        ablation.Variant("W", "x", "bdob")
    with pytest.raises(ValueError, match="unknown detector"):
        ablation.Variant("V", "x", "no_such_detector")
    with pytest.raises(ValueError, match="U must be positive"):
        ablation.Grid(U=(0.0,))
    with pytest.raises(ValueError, match="plants"):
        ablation.record("keti7", plants=0)
    with pytest.raises(ValueError, match="contacts"):
        ablation.record("keti7", contacts=("off",))


def test_detection_on_all_links_counts_each_miss_by_its_physics_reason(quick):
    """Every collision is labelled from the physics; the distal count is a subset of the all-link count,
    and every miss has one of the three reasons."""
    _, result = quick
    for setup in result["setups"].values():
        exp = setup["experiment"]
        every, distal = exp["all_links"], exp["distal_links"]
        assert distal["collisions"] == exp["collisions"] <= every["collisions"]
        assert every["collisions"] > distal["collisions"]  # contacts land on the shoulder links too
        for counts in (every, distal):
            assert sum(counts["missed_by_reason"].values()) == counts["collisions"] - counts["detected"]
        assert all(m["miss"] in reproduce.MISS_REASONS and not m["detected"] for m in every["missed"])


def _contact(**kwargs) -> Contact:
    base = dict(kind="transient", region="hand", link="link4", onset=1.0, end=1.02, peak_force=50.0)
    return Contact(**{**base, "limit": 140.0, "collision": True, **kwargs})


def test_miss_reason_on_constructed_contacts():
    assert reproduce.miss_reason(_contact(base_only=True, link="base", tau_ext_peak=(5.0,))) == "base"
    assert reproduce.miss_reason(_contact(tau_ext_peak=(0.01, -0.02))) == "unobservable"
    assert reproduce.miss_reason(_contact(tau_ext_peak=(0.01, -3.0))) == "below threshold"


def test_scorecard_pairs_the_setups_target_by_target():
    row = ("Exp: x", "0", "1 of 2", "0", False)
    setups = {"ours": {"targets": [row]}, "paper_likely": {"targets": [(*row[:2], "0 of 2", row[3], True)]}}
    card = reproduce.scorecard(setups)
    assert card == [
        {
            "quantity": "Exp: x",
            "paper": "0",
            "target": "0",
            "ours": {"ours": "1 of 2", "met": False},
            "paper_likely": {"ours": "0 of 2", "met": True},
        }
    ]
    assert reproduce.scorecard_markdown(card)[-1] == "| Exp: x | 0 | 1 of 2 | 0 of 2 | 0 | **no** / yes |"
    with pytest.raises(ValueError, match="same targets"):
        reproduce.scorecard({"ours": {"targets": [row]}, "paper_likely": {"targets": []}})
