"""Benchmark version 1.1: solved operating points, false alarms on collision-free motion only, the
validation choice in the bootstrap, harm at the operating point without credit for false stops, the
sensor-fault ground truth and its section, and the run that closes the loop after validation."""

import copy

import numpy as np
import pytest

from bdob_gym.benchmark import matching, report, runner, scoring
from bdob_gym.benchmark.suites import Scenario, Suite, _grid
from tests.test_benchmark import _row


def _rows(val_alarms, test_alarms=lambda s: 0, detected=lambda s: True, robots=10, contacts=None):
    rows = []
    for e in range(robots):
        row = _row("a", f"t{e}", "test", "r", e, detected, test_alarms)
        if contacts:
            row["scenario"]["contacts"] = contacts(e)
        rows.append(row)
    for e in range(robots):
        rows.append(_row("a", f"v{e}", "val", "r", 100 + e, lambda s: True, lambda s, e=e: val_alarms(s, e)))
    return rows


# -- operating points -------------------------------------------------------------------------------------
def test_the_solved_scale_meets_the_validation_budget_beyond_the_old_grid():
    """Validation false alarms: 30 per robot-hour below 20x, none from 20x on (a grid that stops at 8x
    would call the budget not met). The point must be the smallest sweep scale at or above 20x, and its
    validation rate within the budget."""
    rows = _rows(lambda s, e: 30 if s < 20.0 else 0)
    data = scoring.SuiteData(rows)
    scale, met = scoring.validation_scale(data, "a", 10.0)
    assert met and scale >= 20.0
    assert scale == min(s for s in runner.SCALES if s >= 20.0)
    scales, fa, hours = scoring._validation(data, "a")
    assert fa[scales.index(scale)] / hours <= 10.0 < fa[scales.index(scale) - 1] / hours


def test_not_met_only_where_no_scale_of_the_sweep_meets_it_and_then_the_silencing_scale_is_given():
    rows = _rows(lambda s, e: 30)
    for r in rows:
        r["free_ratio_max"] = 100.0 + int(r["key"][1:])
    point = scoring.operating_points(scoring.SuiteData(rows), "a")
    assert point["budget_met_10fah"] is False and point["scale_10fah"] == max(runner.SCALES)
    assert point["val_silencing_scale"] == 109.0
    text = report.markdown(report.leaderboard(rows), "t")
    assert "(not met)" in text and "would need 109x" in text


def test_the_validation_choice_is_part_of_the_interval():
    """Half the validation robots raise 40 alarms per hour below 4x: the pooled point is 4x, but draws that
    pick fewer of them choose lower scales. With identical validation robots every draw agrees."""
    varied = scoring.operating_points(
        scoring.SuiteData(_rows(lambda s, e: 40 if s < 4.0 and e < 5 else 0)), "a"
    )
    low, high = varied["scale_10fah_ci"]
    assert low < varied["scale_10fah"] <= high
    same = scoring.operating_points(scoring.SuiteData(_rows(lambda s, e: 40 if s < 4.0 else 0)), "a")
    assert same["scale_10fah_ci"] == [same["scale_10fah"], same["scale_10fah"]]


def test_false_alarms_count_only_on_collision_free_episodes_where_a_split_has_them():
    """Test episodes 0-4 carry contacts and 50 false alarms each between them; 5-9 are collision-free with
    none: the rate is 0 per hour over the collision-free episodes' hours only."""
    rows = _rows(
        lambda s, e: 0,
        test_alarms=lambda s: 50,
        contacts=lambda e: "mixed" if e < 5 else "off",
    )
    for r in rows:
        if r["scenario"].get("contacts") == "off":
            r["sweep"]["false_alarms"] = [0] * len(runner.SCALES)
    point = scoring.operating_points(scoring.SuiteData(rows), "a")
    assert point["false_alarms_per_hour_at_10fah"]["value"] == 0.0
    assert point["free_hours_test"] == pytest.approx(5.0)
    assert point["held_10fah"] is True


def test_held_on_test_flags_a_point_that_exceeded_its_budget():
    point = scoring.operating_points(scoring.SuiteData(_rows(lambda s, e: 0, test_alarms=lambda s: 30)), "a")
    assert point["held_10fah"] is False and point["exceeded_10fah"] is True


# -- harm --------------------------------------------------------------------------------------------------
def _harm_rows(stop_kind: str | None, closed_excess: float, open_excess: float = 10.0) -> list[dict]:
    rows = []
    for split, n in (("test", 12), ("val", 2)):
        for e in range(n):
            row = _row("a", f"{split}{e}", split, "r", e, lambda s: True, lambda s: 0)
            c = row["collisions"][0]
            c.update(kind="clamp", open_impulse_above_limit_ns=open_excess)
            row["closed"] = {
                "stop_time": 1.0,
                "stop_kind": stop_kind,
                "collisions": [
                    {"kind": "clamp", "impulse_above_limit_ns": closed_excess, "time_above_limit_s": 0.1}
                ],
            }
            rows.append(row)
    return rows


def test_a_false_stop_is_charged_and_never_credited():
    credited = scoring.harm(scoring.SuiteData(_harm_rows("collision", 0.0)), "a")
    assert credited["safety_score"]["value"] == 1.0 and credited["false_stops_before_contact"] == 0
    false = scoring.harm(scoring.SuiteData(_harm_rows("false", 0.0)), "a")
    assert false["safety_score"]["value"] == 0.0
    assert false["false_stops_before_contact"] == 12 and false["uncredited"] == 12
    fault = scoring.harm(scoring.SuiteData(_harm_rows("fault", 0.0)), "a")
    assert fault["safety_score"]["value"] == 0.0 and fault["fault_stops_before_contact"] == 12


def test_made_worse_counts_collisions_a_stop_left_with_more_excess():
    worse = scoring.harm(scoring.SuiteData(_harm_rows("collision", 15.0)), "a")
    assert worse["made_worse"] == 12 and worse["safety_score"]["value"] == pytest.approx(-0.5)
    assert scoring.harm(scoring.SuiteData(_harm_rows("collision", 10.0)), "a")["made_worse"] == 0


def test_the_default_reaction_is_the_runners():
    assert scoring.DEFAULT_REACTION == runner.DEFAULT_REACTION


# -- matching and fault ground truth -----------------------------------------------------------------------
class _Contact:
    def __init__(self, onset, end, collision=True):
        self.onset, self.end, self.collision = onset, end, collision


def test_event_kind_classifies_as_match_does():
    contacts = [_Contact(1.0, 1.5), _Contact(5.0, 6.0, collision=False)]
    assert matching.event_kind(1.2, False, contacts) == "collision"
    assert matching.event_kind(1.2, True, contacts) == "fault"
    assert matching.event_kind(5.5, False, contacts) == "interaction"
    assert matching.event_kind(8.0, False, contacts, [(7.5, 9.0)]) == "consequence"
    assert matching.event_kind(3.0, False, contacts) == "false"
    t = np.arange(0, 10, 1e-3)
    alarm = np.zeros(len(t), dtype=bool)
    alarm[3000:3010] = True  # one false alarm at 3 s
    m = matching.match(t, alarm, np.zeros(len(t), dtype=bool), contacts)
    assert m.false_alarms == 1 and m.false_alarm_times == (3.0,)


def test_fault_flags_and_fault_windows():
    t = np.arange(0, 10, 1e-3)
    fault = np.zeros(len(t), dtype=bool)
    fault[2050:2060] = True  # reported 50 ms into the first fault
    injected = (("spike", "tau", 2.0, 2.1), ("stuck", "q", 6.0, 6.5))
    flags = runner._fault_flags(injected, t, fault)
    assert flags[0]["flagged"] and flags[0]["flag_delay_ms"] == pytest.approx(50.0)
    assert not flags[1]["flagged"] and flags[1]["flag_delay_ms"] is None
    assert runner._in_fault(2.0 + 0.1 + runner.FAULT_TAIL_S - 1e-6, injected) == "spike"
    assert runner._in_fault(5.9, injected) is None
    assert runner._by_fault_kind([2.05, 6.2, 9.9], injected) == {"spike": 1, "stuck": 1}


def test_fault_spans_are_the_samples_the_injected_faults_act_on():
    """The ground truth of the fault section: every sample the simulation marks as faulty lies in a span,
    and every span holds a faulty sample (the stress preset, 20 s)."""
    from bdob_gym.benchmark import episodes

    scenario = Scenario("keti7", "paper_cycle", "normal", "moderate", "faulty", "off", 20.0, 5, 5)
    episode = episodes.run(scenario)
    t, marked = episode.recording.t, np.asarray(episode.sensor_fault, dtype=bool)
    assert len(episode.faults) > 3 and {f[0] for f in episode.faults} <= {
        "dropout",
        "stuck",
        "spike",
        "drift",
        "nan",
    }
    inside = np.zeros(len(t), dtype=bool)
    for _, _, first, end in episode.faults:
        span = (t >= first - 1e-9) & (t < end - 1e-9)
        inside |= span
        if first < t[-1] - 1e-3:
            assert marked[span].any() or not span.any()
    assert not (marked & ~inside).any()


def test_the_monitored_name_adds_the_monitor():
    from bdob_gym import detectors
    from bdob_gym.detectors.registry import split_monitored

    assert split_monitored("bdob+monitor") == ("bdob", True) and split_monitored("bdob") == ("bdob", False)
    assert detectors.make("bdob+monitor", "keti7").monitor is not None
    assert detectors.make("bdob", "keti7").monitor is None


# -- the report --------------------------------------------------------------------------------------------
def test_the_verdict_names_the_leader_or_says_there_is_none():
    rows = _rows(lambda s, e: 0)
    rows += [dict(copy.deepcopy(r), detector="b") for r in rows]
    for r in rows:
        if r["detector"] == "b" and r["split"] == "test":
            r["sweep"]["detected"] = [[e % 2 == 0] for e in range(len(runner.SCALES))]
    text = report.markdown(report.leaderboard(rows), "t")
    assert "**Which detector**" in text and "`a` detects" in text
    short = _rows(lambda s, e: 0, robots=2)
    for r in short:
        r["free_time_s"] = 60.0
    assert "**No verdict**" in report.markdown(report.leaderboard(short), "t")


# -- the run: closed loops at the operating point ----------------------------------------------------------
@pytest.fixture(scope="module")
def v11_run(tmp_path_factory):
    tests = []
    for sensors in ("realistic", "faulty"):
        common = (["keti7"], ["paper_cycle"], ["normal"], ["moderate"], [sensors])
        tests += _grid(*common, ["quasi_static"], 3.0, [1, 2])
        tests += _grid(*common, ["off"], 10.0, [1])
        tests += _grid(*common, ["off"], 10.0, [101], split="val")
    suite = Suite(
        "v11-test",
        "1.1",
        "constructed",
        tuple(tests),
        calibration_episodes=2,
        calibration_s=3.0,
        closed_loop="quasi_static",
        stop_budget=10.0,
        reactions=("reflex",),
        monitored_sensors=("faulty",),
    )
    out = tmp_path_factory.mktemp("v11")
    rows = runner.run(suite, ["rob", "bdob"], out, progress=False)
    return suite, out, rows


def test_the_closed_loop_runs_at_the_validation_chosen_point(v11_run):
    suite, out, rows = v11_run
    scales = scoring.stop_scales(rows, 10.0)
    closed = [r for r in rows if "closed_scale" in r]
    assert closed, "no closed loop at the operating point"
    for r in closed:
        assert r["closed_scale"] == scales[(r["scenario"]["sensors"], r["detector"])]
        assert "reflex" in r["reactions"]
        # the stop is the first alarm at that scale: no detection at that scale comes before it
        i = r["sweep"]["scales"].index(r["closed_scale"])
        stop = r["closed"]["stop_time"]
        for c, d, delay in zip(
            r["collisions"], r["sweep"]["detected"][i], r["sweep"]["delay_ms"][i], strict=True
        ):
            if d:
                assert stop is not None and stop <= c["onset"] + delay / 1e3 + 1e-9
    monitored = {r["scenario"]["sensors"] for r in rows if r["detector"].endswith("+monitor")}
    assert monitored == {"faulty"}
    # the injected faults are in the rows of the faulty preset (and only there), and the false alarms that
    # began in a fault window are some of the false alarms, at every scale
    faulty = [r for r in rows if r["scenario"]["sensors"] == "faulty"]
    assert any(r.get("faults") for r in faulty)
    assert not any(r.get("faults") for r in rows if r["scenario"]["sensors"] == "realistic")
    for r in faulty:
        for total, inside in zip(
            r["sweep"]["false_alarms"], r["sweep"].get("false_alarms_in_fault", []), strict=False
        ):
            assert sum(inside.values()) <= total
    before = (out / runner.CLOSED_FILE).read_text()
    runner.run(suite, ["rob", "bdob"], out, resume=True, progress=False)
    assert (out / runner.CLOSED_FILE).read_text() == before  # resumed: nothing run twice


def test_the_sensor_fault_section_reports_each_detector(v11_run):
    _, out, rows = v11_run
    entries = scoring.sensor_faults([r for r in rows if r["scenario"]["sensors"] == "faulty"])
    assert {e["detector"] for e in entries} == {"rob", "bdob", "rob+monitor", "bdob+monitor"}
    for e in entries:
        assert 0 <= e["flagged"] <= e["faults"] and e["faults"] > 0
    monitored = {e["detector"]: e["flagged"] for e in entries}
    assert monitored["bdob+monitor"] >= monitored["bdob"]
    text = report.markdown(report.leaderboard(runner.load_rows(out)), "t")
    assert "### Sensor faults" in text and "bdob+monitor" in text


def test_harm_is_pending_not_zero_when_the_closed_loops_have_not_run(v11_run, tmp_path):
    """A run stopped between its replay and its closed loops: the stored rows hold open-loop placeholders,
    which must not pass for harm."""
    import shutil

    _, out, _ = v11_run
    copy_of = tmp_path / "run"
    shutil.copytree(out, copy_of)
    (copy_of / runner.CLOSED_FILE).unlink()
    rows = runner.load_rows(copy_of)
    assert any(r.get("closed_pending") for r in rows)
    data = scoring.SuiteData([r for r in rows if r["scenario"]["sensors"] == "realistic"])
    h = scoring.harm(data, "rob")
    assert h["closed_pending"] > 0 and not np.isfinite(h["safety_score"]["value"])
    text = report.markdown(report.leaderboard(rows), "t")
    assert "pending (" in text


def test_the_tau_ratio_table_counts_each_detectors_own_bins():
    """The true peak torque relative to a detector's threshold falls in that detector's bins: 'a' sees
    its 10 collisions at 3x its calibrated threshold, 'b' at 0.7x; both operate at 0.5x (no validation
    false alarm), so at 6x and 1.4x their operating thresholds. Each cell carries its own count."""
    rows = _rows(lambda s, e: 0)
    rows += [dict(copy.deepcopy(r), detector="b") for r in rows]
    for r in rows:
        if r["detector"] == "b":
            r["collisions"][0]["tau_ratio"] = 0.7
    table = report.leaderboard(rows)
    entries = [b for b in table[0]["v1"]["breakdowns"] if b["factor"] == "tau_ratio" and b["collisions"]]
    assert {(b["detector"], b["level"], b["collisions"]) for b in entries} == {
        ("a", ">=5", 10),
        ("b", "1-2", 10),
    }
    text = report.markdown(table, "t")
    section = text.split("### By true peak tau_ext relative to the threshold")[1].split("###")[0]
    assert "| >=5 | per cell |" in section and "(10)" in section
