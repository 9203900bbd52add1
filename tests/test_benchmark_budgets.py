"""The leaderboard shows only what its sample supports: a false-alarm budget column needs 3.0/B hours of
collision-free motion on both splits (else it says how many it needs), every false-alarm rate at a budget
carries its exact Poisson interval, and a safety score on a handful of collisions is withheld."""

import math

import pytest

from bdob_gym import benchmark
from bdob_gym.benchmark import report, scoring, stats


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke")
    benchmark.run(benchmark.make("smoke"), ["rob", "bdob"], out, progress=False)
    return out


def test_a_budget_the_free_time_cannot_resolve_is_withheld_and_says_what_it_needs(smoke):
    table = report.write(smoke, plots=False)
    for row in table:
        assert row["free_hours_test"] < 0.3  # smoke: seconds of collision-free motion
        assert not row["resolvable_10fah"] and not row["resolvable_1fah"]
        assert row["needs_hours_10fah"] == pytest.approx(0.3, rel=2e-3)
        assert row["needs_hours_1fah"] == pytest.approx(3.0, rel=2e-3)
    text = (smoke / "leaderboard.md").read_text()
    assert "needs 0.3 h" in text and "needs 3 h" in text and "Not resolvable here" in text
    # the ranked table: a column that would read "needs" in every row is withheld
    headline = next(b for b in text.split("\n\n") if b.startswith("| rank | detector |"))
    assert "**No verdict**" in text  # and the generated sentences say the budgets cannot be resolved
    assert "det. rate @1/h" not in headline and "det. rate @10/h" not in headline
    compact = report.compact(table)
    assert "false-alarm budgets not resolvable" in compact and "detection @10/h" not in compact


def test_with_enough_hours_the_columns_come_back_with_garwood_intervals(smoke, monkeypatch):
    monkeypatch.setattr(scoring, "ZERO_EVENT_BOUND", 1e-6)  # as if the splits held hours of free motion
    table = report.write(smoke, plots=False)
    for row in table:
        assert row["resolvable_10fah"]
        k, hours = row["false_alarms_at_10fah"], row["free_hours_test"]
        assert row["false_alarms_per_hour_at_10fah_garwood"] == pytest.approx(list(stats.garwood(k, hours)))
    text = (smoke / "leaderboard.md").read_text()
    assert "needs 0.3 h" not in text
    compact = report.compact(table)
    assert "detection @10/h" in compact and "Garwood" in compact


def test_a_safety_score_on_few_collisions_is_withheld(smoke):
    table = report.write(smoke, plots=False)
    assert all(r["quasi_static_collisions"] < scoring.MIN_HARM_COLLISIONS for r in table)
    text = (smoke / "leaderboard.md").read_text()
    assert "(withheld)" in text and "are withheld" in text


def test_resolvability_follows_the_zero_event_bound():
    # 0 events in 3.0/B hours bound the rate at B: the bound is the Garwood one-sided bound
    for budget in scoring.BUDGETS:
        hours = scoring.ZERO_EVENT_BOUND / budget
        assert stats.rate_upper_bound(0, hours) == pytest.approx(budget, rel=1e-9)
    assert math.isclose(scoring.ZERO_EVENT_BOUND, 3.0, rel_tol=2e-3)


def test_the_froc_envelope_is_monotone_and_keeps_the_best_detection():
    from bdob_gym.benchmark.plots import froc_envelope

    curve = [
        {"test_false_alarms_per_hour": fa, "test_detection_rate": d}
        for fa, d in [(100.0, 0.7), (0.0, 0.5), (50.0, 0.4), (50.0, 0.6), (200.0, 0.65), (math.nan, 1.0)]
    ]
    xs, ys = froc_envelope(curve)
    assert xs == [0.0, 50.0, 100.0, 200.0]
    assert ys == [0.5, 0.6, 0.7, 0.7]  # within 200/h the best reachable is still 0.7


def test_a_suite_that_mixes_presets_is_ranked_on_realistic_with_ideal_beside(tmp_path):
    from dataclasses import replace

    smoke = benchmark.make("smoke")
    ideal = tuple(replace(s, sensors="ideal") for s in smoke.tests)
    mixed = replace(smoke, name="mixed", tests=smoke.tests + ideal)
    assert {s.sensors for s in smoke.tests} == {"realistic"}
    benchmark.run(mixed, ["rob"], tmp_path, progress=False)
    table = report.write(tmp_path, plots=False)
    (row,) = table
    realistic_test = sum(1 for s in smoke.tests if s.split == "test")
    assert row["episodes"] == realistic_test  # the headline pools no other preset
    assert row["headline_sensors"] == "realistic"
    text = (tmp_path / "leaderboard.md").read_text()
    assert "**Headline: `realistic` sensors**" in text and "### Upper bound: `ideal` sensors" in text
    assert {e["sensors"] for e in row["v1"]["by_sensors"]} == {"realistic", "ideal"}


def test_the_version_0_table_follows_its_stated_order(smoke):
    from bdob_gym.benchmark.report import _v0_key

    table = report.write(smoke, plots=False)
    text = (smoke / "leaderboard.md").read_text()
    v0 = text[text.index("## Version 0 fields") :]
    rows = [line.split(" | ") for line in v0.splitlines() if line.startswith("| ") and "---" not in line][1:]
    names = [r[1] for r in rows]
    assert names == [r["detector"] for r in sorted(table, key=_v0_key)]
    assert [r[0].strip("| ") for r in rows] == [str(i) for i in range(1, len(rows) + 1)]
    assert "**us/step**" in text
