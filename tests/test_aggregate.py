"""The aggregate over arms (`bdob_gym.benchmark.aggregate`): cases with a known answer, and every figure
against rliable's own functions (Agarwal et al., NeurIPS 2021) on constructed score matrices.

Against rliable: point estimates agree within 1e-12. Intervals agree within 1e-12 when our bootstrap is fed
rliable's own resampling indices (the same method), and, with our own generator and the same number of
draws, within the Monte-Carlo tolerance `MC_TOLERANCE` x the interval's width (the standard error of a 2.5 %
bootstrap quantile is about 0.085 sigma at 1000 draws, i.e. about 2 % of a 95 % interval's width; two
independent estimates differ by about 3 %; 15 % is about 5 standard errors). A profile's bands move in steps
of one arm-run's share (1/N), so they may also differ by that step."""

import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.figure
import matplotlib.pyplot as plt
import numpy as np
import pytest

from bdob_gym.benchmark import aggregate, plots, scoring

MC_TOLERANCE = 0.15
REPS = 2000
POI_REPS = 1000  # rliable's probability-of-improvement bootstrap calls scipy per arm and draw: slow


def _matrices() -> dict[str, np.ndarray]:
    """Score matrices (runs, arms) as rliable takes them: continuous, and detection rates with many ties."""
    rng = np.random.default_rng(20211206)
    continuous = rng.beta(2.0, 2.0, size=(10, 5))
    rates = rng.integers(0, 7, size=(6, 4)) / 6.0  # k of 6 collisions detected
    return {"continuous": continuous, "rates": rates}


def _better(x: np.ndarray, seed: int = 1) -> np.ndarray:
    """Y scored on the same physical robots as ``x``: x's robot effect, lower and noisier."""
    rng = np.random.default_rng(seed)
    return np.clip(x - 0.08 + 0.1 * rng.normal(size=x.shape), 0.0, 1.0)


# ----- known answers -----


def test_iqm_of_a_known_array_drops_a_quarter_at_each_end():
    assert aggregate.interquartile_mean(np.arange(1.0, 9.0).reshape(4, 2)) == 4.5  # mean of 3, 4, 5, 6
    # outliers at either end do not move it; ragged arms pool their runs
    assert aggregate.interquartile_mean([np.array([-100.0, 2.0, 100.0]), np.array([3.0])]) == 2.5


def test_probability_of_improvement_is_one_when_every_run_of_x_beats_every_run_of_y():
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0.6, 0.9, size=(5, 3)), rng.uniform(0.1, 0.4, size=(5, 3))
    assert aggregate.probability_of_improvement(x, y) == 1.0
    assert aggregate.probability_of_improvement(y, x) == 0.0
    for paired in (True, False):
        estimate = aggregate.improvement_estimate(x, y, paired=paired, reps=500)
        assert estimate["value"] == 1.0 and estimate["ci"] == [1.0, 1.0]
    # the same scores: one half, and exactly one half in every paired draw
    assert aggregate.improvement_estimate(x, x, paired=True, reps=500)["ci"] == [0.5, 0.5]


def test_probability_of_improvement_by_hand_counts_ties_half_and_averages_over_arms():
    # arm 1: pairs (1, 1.5) lost, (1, 2) lost, (2, 1.5) won, (2, 2) tied -> 1.5 / 4; arm 2: won -> 1
    x = [np.array([1.0, 2.0]), np.array([1.0])]
    y = [np.array([1.5, 2.0]), np.array([0.0])]
    assert aggregate.probability_of_improvement(x, y) == pytest.approx((0.375 + 1.0) / 2, abs=1e-15)
    rng = np.random.default_rng(3)
    a, b = rng.integers(0, 4, size=(6, 3)) / 3.0, rng.integers(0, 4, size=(6, 3)) / 3.0
    assert aggregate.probability_of_improvement(a, b) + aggregate.probability_of_improvement(
        b, a
    ) == pytest.approx(1.0, abs=1e-15)


def test_performance_profile_is_the_share_of_arm_runs_strictly_above_tau():
    scores = [np.array([0.1, 0.5, 0.9]), np.array([0.5])]
    profile = aggregate.performance_profile(scores, [0.0, 0.5, 0.95])
    assert profile.tolist() == [1.0, 0.25, 0.0]
    estimate = aggregate.profile_estimate(scores, [0.0, 0.95], reps=300)
    assert estimate["ci"][0].tolist() == [1.0, 0.0] and estimate["ci"][1].tolist() == [1.0, 0.0]


def test_the_bootstrap_is_stratified_a_single_run_arm_is_in_every_draw():
    # arm 1 has one physical robot, arm 2 three equal ones: every draw holds the same scores
    scores = [np.array([0.2]), np.array([0.8, 0.8, 0.8])]
    assert aggregate.iqm_estimate(scores, reps=500)["ci"] == [0.8, 0.8]  # 4 arm-runs: trim 1 each end


def test_pairing_by_physical_robot_narrows_the_interval_when_rows_share_robots():
    rng = np.random.default_rng(7)
    robot = rng.uniform(0.2, 0.8, size=(8, 4))  # each physical robot's own difficulty, shared by both rows
    x, y = robot + 0.05 + 0.02 * rng.normal(size=robot.shape), robot + 0.02 * rng.normal(size=robot.shape)
    paired = aggregate.improvement_estimate(x, y, paired=True, reps=2000)
    independent = aggregate.improvement_estimate(x, y, paired=False, reps=2000)
    assert paired["value"] == independent["value"]
    assert np.diff(paired["ci"])[0] < 0.5 * np.diff(independent["ci"])[0]


def test_invalid_scores_are_refused_with_a_clear_error():
    with pytest.raises(ValueError, match="finite"):
        aggregate.interquartile_mean([np.array([0.5, np.nan])])
    with pytest.raises(ValueError, match="non-empty"):
        aggregate.interquartile_mean([np.array([])])
    with pytest.raises(ValueError, match="same arms"):
        aggregate.probability_of_improvement(np.ones((3, 2)), np.ones((3, 3)))
    with pytest.raises(ValueError, match="same runs"):
        aggregate.improvement_estimate(np.ones((3, 2)), np.ones((4, 2)), paired=True, reps=10)


def test_too_few_arms_or_runs_withhold_the_profile_and_say_what_it_needs():
    assert aggregate.profile_withheld([3, 3]) is None
    for runs in ([5], [3, 2], []):
        line = aggregate.profile_withheld(runs)
        assert line is not None and "at least 2 arms and 3 physical robots" in line


# ----- scores of a suite -----


def _episode(detector, robot, seed, split, detected, observable, scales=(1.0, 2.0)):
    """A result row with one collision per entry of ``detected`` (at scale 1: ``detected``; at scale 2:
    never)."""
    collisions = [
        {"detected": d, "delay_ms": 5.0, "observable": o} for d, o in zip(detected, observable, strict=True)
    ]
    return {
        "status": "ok",
        "detector": detector,
        "key": f"{robot}|{seed}|{split}",
        "split": split,
        "scenario": {"robot": robot, "plant_seed": seed},
        "collisions": collisions,
        "free_time_s": 10.0,
        "sweep": {
            "scales": list(scales),
            "detected": [list(detected), [False] * len(detected)],
            "delay_ms": [[5.0] * len(detected)] * 2,
            "false_alarms": [0, 0],
            "masked": [[False] * len(detected)] * 2,
        },
    }


def _suite_rows():
    rows = []
    for detector, hits in (("a", (True, True)), ("b", (True, False))):
        for robot in ("arm1", "arm2"):
            for seed in (1, 2, 3):
                rows.append(_episode(detector, robot, seed, "test", hits, (True, True)))
            rows.append(_episode(detector, robot, 9, "test", hits, (False, False)))  # nothing observable
            rows.append(_episode(detector, robot, 101, "val", hits, (True, True)))
    return rows


def test_arm_run_scores_are_per_physical_robot_and_say_their_operating_point():
    data = scoring.SuiteData(_suite_rows())
    resolvable = {d: {"scale_10fah": 2.0, "resolvable_10fah": True} for d in data.detectors}
    table = aggregate.arm_run_scores(data, resolvable)
    assert table["arms"] == ["arm1", "arm2"] and table["runs"] == [[1, 2, 3], [1, 2, 3]]
    assert table["left_out"] == 2  # plant seed 9 of each arm: no observable collision
    assert "10/h operating point" in table["basis"]
    assert all(np.array_equal(s, np.zeros(3)) for d in "ab" for s in table["scores"][d])  # scale 2: none
    calibrated = aggregate.arm_run_scores(data, {d: {"resolvable_10fah": False} for d in data.detectors})
    assert "calibrated thresholds" in calibrated["basis"]
    assert [s.tolist() for s in calibrated["scores"]["a"]] == [[1.0] * 3] * 2
    assert [s.tolist() for s in calibrated["scores"]["b"]] == [[0.5] * 3] * 2
    over = aggregate.over_arms(calibrated, ["a", "b"], reps=500)
    assert over["rows"][0]["iqm"] == {"value": 1.0, "ci": [1.0, 1.0]}
    assert over["rows"][0]["improvement_over_next"]["vs"] == "b"
    assert over["rows"][0]["improvement_over_next"]["value"] == 1.0
    assert "improvement_over_next" not in over["rows"][1] and over["profile_withheld"] is None


def test_the_performance_profile_names_every_detector_and_is_withheld_below_the_minimum(
    tmp_path, monkeypatch
):
    rng = np.random.default_rng(5)
    scores = {d: [rng.integers(0, 5, size=4) / 4.0 for _ in range(3)] for d in ("bdob", "rob")}
    table = {"basis": "at the 10/h operating point", "runs": [[1, 2, 3, 4]] * 3, "scores": scores}
    monkeypatch.setattr(aggregate, "suite_scores", lambda rows, suite: table)
    figures = []
    original = matplotlib.figure.Figure.savefig
    monkeypatch.setattr(
        matplotlib.figure.Figure,
        "savefig",
        lambda self, *a, **k: (figures.append(self), original(self, *a, **k)),
    )
    monkeypatch.setattr(plt, "close", lambda fig=None: None)
    ranked = [{"detector": d, "suite": "s", "detection_rate_at_10fah": 0.5} for d in ("bdob", "rob")]
    plots.performance_profile(tmp_path, [], ranked)
    assert (tmp_path / "performance_profile.png").is_file()
    ax = figures[0].axes[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["bdob", "rob"]
    assert len(ax.collections) == 2  # a 95 % band per detector
    assert "3 arms x 4 physical robots" in ax.get_title()
    plt.close(figures[0])
    table["runs"] = [[1, 2]] * 3  # too few physical robots: withheld, the stale figure removed
    plots.performance_profile(tmp_path, [], ranked)
    assert not (tmp_path / "performance_profile.png").exists()


def test_the_smoke_leaderboard_has_the_aggregate_section_and_withholds_the_profile(tmp_path):
    from bdob_gym import benchmark
    from bdob_gym.benchmark import report

    benchmark.run(benchmark.make("smoke"), ["rob", "bdob"], tmp_path, progress=False)
    table = report.write(tmp_path)
    text = (tmp_path / "leaderboard.md").read_text()
    section = text.split("### Aggregate over arms (rliable's method)")[1].split("###")[0]
    assert "calibrated thresholds (1x; the 10/h budget is not resolvable here)" in section
    for row in table:
        assert f"| {row['rank']} | {row['detector']} | " in section
    assert "Performance profile withheld: 1 arm(s), 2 physical robot(s)" in section
    assert not (tmp_path / "performance_profile.png").exists()
    saved = json.loads((tmp_path / "aggregate.json").read_text())
    assert saved["runs_per_arm"] == [2] and [r["detector"] for r in saved["rows"]] == [
        r["detector"] for r in table
    ]
    assert saved["rows"][0]["improvement_over_next"]["paired"] is True


# ----- against rliable -----


@pytest.fixture
def rliable():
    """rliable's modules, with numpy's global generator (which rliable's bootstrap draws from) restored
    afterwards."""
    pytest.importorskip("rliable")
    from rliable import library, metrics

    state = np.random.get_state()  # noqa: NPY002
    yield library, metrics
    np.random.set_state(state)  # noqa: NPY002


def _seed_rliable(seed: int) -> None:
    """rliable's bootstraps draw from numpy's global generator (``np.random.choice``): seeding it is the
    only way to fix their draws (the ``rliable`` fixture restores it)."""
    np.random.seed(seed)  # noqa: NPY002


class Replay:
    """Hands our bootstrap rliable's own run indices, arm by arm in the order it asks for them."""

    def __init__(self, blocks: list[np.ndarray]) -> None:
        self.blocks = list(blocks)

    def integers(self, high: int, size: tuple[int, int]) -> np.ndarray:
        block = self.blocks.pop(0)
        assert block.shape == size and block.max() < high
        return block


def _rliable_indices(seed: int, reps: int, shapes: list[tuple[int, int]]) -> list[np.ndarray]:
    """The indices rliable's `StratifiedBootstrap` (one score matrix) or `StratifiedIndependentBootstrap`
    (several, each drawn in turn) draws after ``np.random.seed(seed)``: per matrix, per arm (reps, runs)."""
    legacy = np.random.RandomState(seed)  # the stream of np.random.seed(seed)
    draws: list[list[np.ndarray]] = [[] for _ in shapes]
    for _ in range(reps):
        for k, (runs, arms) in enumerate(shapes):
            draws[k].append(legacy.choice(runs, (runs, arms), replace=True))
    return [np.stack(d)[:, :, m] for d in draws for m in range(d[0].shape[1])]


def _close(ours, theirs, width, step=0.0):
    diff = np.abs(np.asarray(ours, dtype=float) - np.asarray(theirs, dtype=float))
    return bool(np.all(diff <= np.maximum(MC_TOLERANCE * np.asarray(width), step) + 1e-12))


@pytest.mark.parametrize("name", ["continuous", "rates"])
def test_point_estimates_equal_rliables(rliable, name):
    library, metrics = rliable
    x = _matrices()[name]
    y = _better(x)
    assert abs(aggregate.interquartile_mean(x) - metrics.aggregate_iqm(x)) < 1e-12
    assert abs(aggregate.probability_of_improvement(x, y) - metrics.probability_of_improvement(x, y)) < 1e-12
    assert abs(aggregate.probability_of_improvement(y, x) - metrics.probability_of_improvement(y, x)) < 1e-12
    taus = np.linspace(0.0, 1.0, 41)
    profile, _ = library.create_performance_profile({"x": x}, taus, reps=10)
    assert np.max(np.abs(aggregate.performance_profile(x, taus) - profile["x"])) < 1e-12


@pytest.mark.parametrize("name", ["continuous", "rates"])
def test_iqm_interval_is_rliables_stratified_bootstrap(rliable, name):
    library, metrics = rliable
    x = _matrices()[name]
    _seed_rliable(11)
    point, ci = library.get_interval_estimates(
        {"x": x}, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=REPS
    )
    theirs = ci["x"].ravel()
    replayed = aggregate.iqm_estimate(x, REPS, Replay(_rliable_indices(11, REPS, [x.shape])))
    assert abs(replayed["value"] - point["x"][0]) < 1e-12
    assert np.max(np.abs(np.array(replayed["ci"]) - theirs)) < 1e-12
    own = aggregate.iqm_estimate(x, REPS, rng=0)
    assert _close(own["ci"], theirs, theirs[1] - theirs[0])


@pytest.mark.parametrize("name", ["continuous", "rates"])
def test_probability_of_improvement_interval_is_rliables(rliable, name):
    library, metrics = rliable
    x = _matrices()[name][:, :3]
    y = _better(x)
    _seed_rliable(12)
    point, ci = library.get_interval_estimates(
        {"xy": [x, y]}, lambda a, b: np.array([metrics.probability_of_improvement(a, b)]), reps=POI_REPS
    )
    theirs = ci["xy"].ravel()
    replay = Replay(_rliable_indices(12, POI_REPS, [x.shape, y.shape]))
    replayed = aggregate.improvement_estimate(x, y, paired=False, reps=POI_REPS, rng=replay)
    assert abs(replayed["value"] - point["xy"][0]) < 1e-12
    assert np.max(np.abs(np.array(replayed["ci"]) - theirs)) < 1e-12
    own = aggregate.improvement_estimate(x, y, paired=False, reps=POI_REPS, rng=0)
    assert _close(own["ci"], theirs, theirs[1] - theirs[0])


@pytest.mark.parametrize("name", ["continuous", "rates"])
def test_performance_profile_bands_are_rliables(rliable, name):
    library, _ = rliable
    x = _matrices()[name]
    taus = np.linspace(0.0, 1.0, 41)
    _seed_rliable(13)
    profile, ci = library.create_performance_profile({"x": x}, taus, reps=REPS)
    replayed = aggregate.profile_estimate(x, taus, REPS, Replay(_rliable_indices(13, REPS, [x.shape])))
    assert np.max(np.abs(replayed["value"] - profile["x"])) < 1e-12
    assert np.max(np.abs(np.array(replayed["ci"]) - ci["x"])) < 1e-12
    own = aggregate.profile_estimate(x, taus, REPS, rng=0)
    assert _close(own["ci"], ci["x"], ci["x"][1] - ci["x"][0], step=1.0 / x.size)
