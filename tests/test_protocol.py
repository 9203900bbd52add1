"""The benchmark's protocol rules on constructed cases where the answer is known: matching, observability,
intervals, paired comparisons and ties, operating points."""

from dataclasses import dataclass

import numpy as np
import pytest

from bdob_gym.benchmark import matching, stats


@dataclass(frozen=True)
class Touch:
    onset: float
    end: float
    collision: bool = True
    base_only: bool = False
    tau_ext_peak: tuple[float, ...] = (5.0, 1.0)


T = np.arange(0, 10, 1e-3)


def alarm_between(*spans):
    alarm = np.zeros_like(T, dtype=bool)
    for lo, hi in spans:
        alarm[(T >= lo - 1e-9) & (T < hi - 1e-9)] = True
    return alarm


def test_a_rise_inside_the_window_detects_with_its_delay():
    m = matching.match(T, alarm_between((1.005, 1.2)), np.zeros_like(T, bool), [Touch(1.0, 1.01)])
    assert m.detected == (True,) and m.masked == (False,)
    assert m.delay_ms[0] == pytest.approx(5.0, abs=1e-6)
    assert m.false_alarms == 0 and m.first_alarm == 1005


def test_an_alarm_on_before_the_onset_is_a_false_alarm_and_the_collision_is_masked():
    m = matching.match(T, alarm_between((0.9, 1.2)), np.zeros_like(T, bool), [Touch(1.0, 1.01)])
    assert m.detected == (False,) and m.masked == (True,) and m.delay_ms == (None,)
    assert m.false_alarms == 1
    # the alarm falls and rises again inside the window 80 ms later: the rise merges into the false
    # alarm's event (a chattering alarm), which detects nothing
    m = matching.match(T, alarm_between((0.9, 0.95), (1.03, 1.2)), np.zeros_like(T, bool), [Touch(1.0, 1.01)])
    assert m.detected == (False,) and m.false_alarms == 1
    # off for longer than REFRACTORY_S before the rise: a new event, a detection after all
    m = matching.match(T, alarm_between((0.4, 0.5), (1.03, 1.2)), np.zeros_like(T, bool), [Touch(1.0, 1.01)])
    assert m.detected == (True,) and m.masked == (False,)
    assert m.delay_ms[0] == pytest.approx(30.0, abs=1e-6)


def test_false_alarms_interaction_and_fault_stops():
    alarm = alarm_between((3.0, 3.1), (5.05, 5.1), (7.0, 7.01))
    fault = alarm_between((7.0, 7.01))
    contacts = [Touch(1.0, 1.01), Touch(5.0, 5.5, collision=False), Touch(8.0, 8.02)]
    m = matching.match(T, alarm, fault, contacts)
    assert m.detected == (False, False)
    assert (m.false_alarms, m.interaction_stops, m.fault_stops, m.interactions) == (1, 1, 1, 1)
    assert m.free_windows >= 5 and m.false_windows == 1
    assert list(matching.alarm_events(T, alarm)) == [3000, 5050, 7000]


def test_base_hits_are_excluded_and_unobservable_collisions_are_labelled():
    assert matching.is_base(Touch(1, 2, base_only=True))
    assert not matching.is_observable(Touch(1, 2, base_only=True))
    assert not matching.is_observable(Touch(1, 2, tau_ext_peak=(0.0, 0.01)))
    assert matching.is_observable(Touch(1, 2, tau_ext_peak=(0.0, -matching.OBSERVABLE_FLOOR_NM)))


def test_weighted_median_equals_the_median_of_the_repeated_values():
    rng = np.random.default_rng(1)
    values = rng.normal(size=9)
    episode = np.array([0, 0, 1, 2, 2, 2, 3, 4, 4])
    weights = rng.integers(0, 4, size=(50, 5)).astype(float)
    got = stats.weighted_median(weights, values, episode)
    for w, g in zip(weights, got, strict=True):
        repeated = np.repeat(values, w[episode].astype(int))
        assert (np.isnan(g) and not len(repeated)) or g == pytest.approx(np.median(repeated))


def test_the_bootstrap_keeps_strata_and_resamples_whole_robots():
    strata = np.array(["a"] * 6 + ["b"] * 4)
    clusters = np.array([0, 0, 0, 1, 1, 1, 2, 2, 3, 3])
    w = stats.resample_weights(strata, clusters, draws=200, seed=3)
    assert np.all(w[:, :6].sum(axis=1) == 6) and np.all(w[:, 6:].sum(axis=1) == 4)
    # a draw that never picks robot 0 gives its episodes no weight at all
    assert np.any(w[:, :3].sum(axis=1) == 0) and np.any(w[:, 3:6].sum(axis=1) == 0)


def test_paired_interval_and_tie_marking_on_constructed_rows():
    """Three detectors on the same 200 episodes with one observable collision each: A detects all, B
    the same as A except 2 episodes, C half. A and B cannot be separated, B and C can."""
    episodes = 200
    rng = np.random.default_rng(0)
    a = np.ones(episodes)
    b = a.copy()
    b[rng.choice(episodes, 2, replace=False)] = 0
    c = (np.arange(episodes) % 2).astype(float)
    w = stats.resample_weights(np.zeros(episodes), np.arange(episodes), draws=1000, seed=0)
    den = np.ones(episodes)
    draws = {name: stats.ratio(w, x, den) for name, x in {"A": a, "B": b, "C": c}.items()}
    ties = stats.mark_ties(["A", "B", "C"], draws)
    assert ties["A"]["tied"] is False and ties["A"]["vs"] is None
    assert ties["B"]["tied"] is True  # 1 % apart: the interval of the difference holds 0
    assert ties["C"]["tied"] is False
    low, high = ties["C"]["difference_ci"]
    assert 0.4 < low < 0.5 < high < 0.6  # B - C = 0.49
    # an unpaired comparison of A and B would say the same; a wrong direction flips the verdict
    assert stats.mark_ties(["C", "A"], draws, higher_is_better=False)["A"]["tied"] is False


def test_the_scale_for_a_budget_is_the_smallest_that_meets_it():
    scales = [0.5, 1.0, 2.0, 4.0]
    assert stats.scale_for_budget(scales, [50, 9, 1, 0], 1.0, 10.0) == (1.0, True)
    assert stats.scale_for_budget(scales, [50, 9, 1, 0], 1.0, 1.0) == (2.0, True)
    assert stats.scale_for_budget(scales, [50, 40, 30, 20], 1.0, 1.0) == (4.0, False)
    with pytest.raises(ValueError, match="free_hours"):
        stats.scale_for_budget(scales, [0, 0, 0, 0], 0.0, 1.0)


def test_partial_auc():
    assert stats.partial_auc([0.0], [1.0], 10.0) == pytest.approx(1.0)
    # detection 0.5 from 5 per hour on: the area is half of the second half
    assert stats.partial_auc([20.0, 5.0], [1.0, 0.5], 10.0) == pytest.approx(0.25, abs=1e-3)


def test_an_alarm_late_in_a_long_push_is_neither_a_detection_nor_false():
    """A push from 1.0 s to 2.5 s: its detection window ends at 2.0 s (MAX_WINDOW_S), but an alarm that
    rises at 2.2 s, while the person still pushes, is caused by the contact: not a false alarm, and the
    push is not collision-free time."""
    push = Touch(1.0, 2.5)
    m = matching.match(T, alarm_between((2.2, 2.3)), np.zeros_like(T, bool), [push])
    assert m.detected == (False,) and m.false_alarms == 0
    after = matching.AFTER_S + matching.SETTLE_S
    assert m.free_time_s == pytest.approx(10.0 - (2.5 + after - 1.0), abs=2e-3)
    # an alarm while the arm recovers (within SETTLE_S) is not false either; one after that is
    m = matching.match(
        T, alarm_between((2.5 + after - 0.2, 2.5 + after - 0.1)), np.zeros_like(T, bool), [push]
    )
    assert m.false_alarms == 0
    m = matching.match(
        T, alarm_between((2.5 + after + 0.1, 2.5 + after + 0.2)), np.zeros_like(T, bool), [push]
    )
    assert m.false_alarms == 1


# -- a joint limit a contact pushed the arm into ------------------------------------------------------
def test_a_contact_that_pushes_the_arm_into_a_joint_limit_adds_no_false_alarm():
    """A push from 1.0 to 1.2 s drives joint 2 into its upper limit, where the open-loop arm stays until 4 s;
    an alarm at 3.0 s (the limit's constraint torque, not in tau_ext) is the contact's consequence, and
    that time is not collision-free. The same limit reached with no contact stays a false alarm."""
    q_min, q_max = np.array([-2.0, -1.0]), np.array([2.0, 1.0])
    q = np.zeros((len(T), 2))
    q[:, 1] = np.clip((T - 1.0) * 2.0, 0.0, 1.0)  # reaches the limit at 1.5 s
    q[T >= 4.0, 1] = 0.5  # pulled back off it at 4 s
    push = [Touch(1.0, 1.2)]
    consequences = matching.limit_consequences(T, q, q_min, q_max, push)
    assert consequences == [(pytest.approx(1.5, abs=2e-3), pytest.approx(4.0 + matching.SETTLE_S, abs=2e-3))]
    alarm = alarm_between((3.0, 3.05))
    before = matching.match(T, alarm, np.zeros_like(T, bool), push)
    after = matching.match(T, alarm, np.zeros_like(T, bool), push, consequences=consequences)
    assert before.false_alarms == 1 and after.false_alarms == 0 and after.consequence_stops == 1
    assert after.free_time_s == pytest.approx(before.free_time_s - (5.0 - 2.3), abs=5e-3)
    # no contact before it: the limit run is collision-free motion, and its alarm a false one
    assert matching.limit_consequences(T, q, q_min, q_max, []) == []
    late = [Touch(8.0, 8.2)]
    assert matching.limit_consequences(T, q, q_min, q_max, late) == []
