"""The benchmark scores detector x reaction: closed loops branched with another stop reaction (fed the
detector's estimate where the reaction follows it) equal the detector stopping the arm online with that
reaction, and the reaction harm table gives the known answer on constructed rows."""

from __future__ import annotations

import numpy as np
import pytest

from bdob_gym import detectors, robots
from bdob_gym.benchmark import episodes, runner, scoring
from bdob_gym.benchmark.suites import Scenario
from bdob_gym.detectors import StopRule
from bdob_gym.nominal import NominalModel

SCENARIO = Scenario("keti7", "paper_cycle", "normal", "moderate", "realistic", "quasi_static", 3.0, 3, 0)
THRESHOLDS = np.full(7, 4.0)  # N m: low enough to alarm inside the first push or clamp


def _make(name: str = "rob"):
    robot = robots.make("keti7")
    return detectors.make(name, robot, nominal=NominalModel(robot), stop=StopRule(thresholds=THRESHOLDS))


@pytest.fixture(scope="module")
def first_alarm() -> int:
    recorded = episodes.run(SCENARIO)
    assert any(c.kind in runner.QUASI_STATIC for c in recorded.contacts)
    first = _make().evaluate(recorded.recording).first_alarm
    assert first is not None
    return first


@pytest.mark.parametrize("reaction", ["reflex", "cat0"])
def test_a_branch_with_a_reaction_equals_the_detector_stopping_the_arm_online(first_alarm, reaction):
    """``reflex`` follows the detector's estimate (the branch runs the detector online from t = 0), ``cat0``
    does not; both branches record what the online closed loop records."""
    branching = episodes.Branching(SCENARIO)
    branch = branching.closed_loops({"rob": first_alarm}, reaction, lambda name: _make(name))["rob"]
    default = branching.closed_loops({"rob": first_alarm})["rob"]
    branching.close()
    online = episodes.closed_loop(SCENARIO, _make(), reaction=reaction)
    assert branch.stop_time == online.stop_time == pytest.approx(first_alarm * 1e-3)
    assert len(branch.recording.t) == len(online.recording.t)
    np.testing.assert_allclose(branch.recording.q, online.recording.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(branch.recording.tau_cmd, online.recording.tau_cmd, rtol=0, atol=1e-6)
    assert [c.peak_force for c in branch.contacts] == pytest.approx([c.peak_force for c in online.contacts])
    k = round(first_alarm) + 100  # 0.1 s into the stop, the reactions command other torques
    assert not np.allclose(branch.recording.tau_cmd[k], default.recording.tau_cmd[k])


def test_score_scenario_keeps_each_reactions_closed_loop(first_alarm):
    calibration = {"thresholds": {"rob": THRESHOLDS.tolist()}, "errors": {}}
    (row,) = runner.score_scenario(SCENARIO, ["rob"], calibration, "all", reactions=("brake_hold", "reflex"))
    assert set(row["reactions"]) == {"brake_hold", "reflex"}
    assert row["reactions"]["brake_hold"] == row["closed"]
    assert row["reactions"]["reflex"]["stop_time"] == row["closed"]["stop_time"] == first_alarm * 1e-3
    quasi = [c for c in row["closed"]["collisions"] if c["kind"] in runner.QUASI_STATIC]
    assert quasi and all("force_0p5s_after_detection_n" in c for c in quasi)
    assert row["reactions"]["reflex"]["collisions"] != row["closed"]["collisions"]


def _row(key: str, reaction_excess: float | None) -> dict:
    collision = {"kind": "clamp", "region": "hand", "observable": True, "open_impulse_above_limit_ns": 20.0}
    closed = {
        "impulse_above_limit_ns": 10.0,
        "time_above_limit_s": 0.4,
        "force_0p5s_after_detection_n": 200.0,
    }
    row = {
        "detector": "d",
        "key": key,
        "split": "test",
        "status": "ok",
        "scenario": {"robot": "r", "plant_seed": int(key[1:]) % 4},
        "collisions": [collision],
        "closed": {"collisions": [closed]},
    }
    if reaction_excess is not None:
        other = {**closed, "impulse_above_limit_ns": reaction_excess, "force_0p5s_after_detection_n": 50.0}
        row["reactions"] = {"soft": {"collisions": [other]}}
    return row


def test_reaction_harm_on_constructed_rows():
    """The default stop leaves 10 of 20 N s above the limit (score 0.5); the reaction 'soft' leaves 5
    (0.75, +0.25 in every draw). A row without the reaction's entry counts with its default closed loop
    (no closed loop of its own: the same under every reaction)."""
    rows = [_row(f"t{e}", 5.0) for e in range(12)]
    default, entry = scoring.reaction_harm(scoring.SuiteData(rows))  # the default reaction's row first
    assert default["reaction"] == "brake_hold" and default["safety_score"] == pytest.approx(0.5)
    assert default["safety_score_vs_default_ci"] == [None, None]
    assert entry["reaction"] == "soft" and entry["safety_score"] == pytest.approx(0.75)
    assert entry["safety_score_vs_default_ci"] == pytest.approx([0.25, 0.25])
    assert entry["force_0p5s_after_detection_n_median"] == 50.0
    mixed = scoring.harm(
        scoring.SuiteData([*rows[:6], *(_row(f"t{e}", None) for e in range(6, 12))]), "d", "soft"
    )
    assert mixed["safety_score"]["value"] == pytest.approx(1 - (6 * 5 + 6 * 10) / (12 * 20))


def test_score_scenario_closes_its_branching_when_a_closed_loop_fails(first_alarm, monkeypatch):
    """The recording's environment is closed whatever happens while the closed loops run."""
    closed: list[bool] = []

    def broken(self, *args, **kwargs):
        raise RuntimeError("closed loop failed")

    monkeypatch.setattr(episodes.Branching, "closed_loops", broken)
    monkeypatch.setattr(episodes.Branching, "close", lambda self: closed.append(True))
    calibration = {"thresholds": {"rob": THRESHOLDS.tolist()}, "errors": {}}
    with pytest.raises(RuntimeError, match="closed loop failed"):
        runner.score_scenario(SCENARIO, ["rob"], calibration, "all")
    assert closed == [True]
