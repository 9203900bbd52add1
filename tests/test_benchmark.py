"""The benchmark: matching rules, the run (resume, workers, failures), the leaderboard files, the CLI."""

import json

import numpy as np
import pandas as pd
import pytest

from bdob_gym import benchmark
from bdob_gym.benchmark import report, runner
from bdob_gym.cli import main
from bdob_gym.detectors.rob import ROB

DETECTORS = ["rob", "bdob"]


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke")
    rows = benchmark.run(benchmark.make("smoke"), DETECTORS, out, progress=False)
    table = report.write(out)
    return out, rows, table


def test_run_writes_results_that_pandas_reads(smoke_run):
    out, rows, _ = smoke_run
    assert len(rows) == 3 * len(DETECTORS) and all(r["status"] == "ok" for r in rows)  # 2 test, 1 val
    frame = pd.read_csv(out / "leaderboard.csv")
    assert set(frame["detector"]) == set(DETECTORS)
    board = pd.read_json(out / "leaderboard.json")
    for column in (
        "collisions",
        "detected",
        "missed",
        "detection_rate",
        "false_alarms",
        "false_alarms_per_hour",
        "delay_ms_median",
        "delay_ms_p95",
        "peak_force_n_median",
        "iso_violation_rate",
        "interaction_stops",
        "us_per_step",
        "roc_auc",
        "rank",
        "detection_rate_at_10fah",
        "detection_rate_at_1fah",
        "pauc_10fah",
        "safety_score",
        "tied_with_above",
    ):
        assert column in board.columns
    breakdown = pd.read_csv(out / "breakdown.csv")
    factors = {"robot", "model_error", "sensors", "kind", "region", "link", "tau_ratio"}
    assert factors <= set(breakdown["factor"])
    assert sorted(board["rank"]) == [1, 2]
    assert board["collisions"].min() >= 1
    for name in (
        "leaderboard.md",
        "roc.png",
        "delays.png",
        "false_alarms_vs_delay.png",
        "sample_collision.png",
        "tradeoff.png",
        "breakdown.csv",
        "operating_points.csv",
    ):
        assert (out / name).stat().st_size > 0
    episodes = pd.read_json(out / "episodes.jsonl", lines=True)
    assert len(episodes) == len(rows)


def _table(out):
    return [
        report._clean({k: v for k, v in row.items() if k != "us_per_step"})  # NaN as None: comparable
        for row in report.leaderboard(runner.read_lines(out / "episodes.jsonl"))
    ]


def test_two_workers_and_a_resumed_run_give_the_same_table(smoke_run, tmp_path):
    reference = _table(smoke_run[0])
    parallel = tmp_path / "parallel"
    benchmark.run(
        benchmark.make("smoke"), DETECTORS, parallel, executor=runner.LocalExecutor(2), progress=False
    )
    assert _table(parallel) == reference
    # a run killed mid-write: one complete line kept, the next torn
    killed = tmp_path / "killed"
    killed.mkdir()
    lines = (smoke_run[0] / "episodes.jsonl").read_text().splitlines(keepends=True)
    (killed / "episodes.jsonl").write_text(lines[0] + lines[1][: len(lines[1]) // 2])
    with pytest.raises(ValueError, match="pass --resume"):
        benchmark.run(benchmark.make("smoke"), DETECTORS, killed, progress=False)
    benchmark.run(benchmark.make("smoke"), DETECTORS, killed, resume=True, progress=False)
    resumed = runner.read_lines(killed / "episodes.jsonl")
    keys = [(r["key"], r["detector"]) for r in resumed]
    assert len(keys) == len(set(keys)) == 3 * len(DETECTORS)  # nothing lost, nothing done twice
    assert resumed[0] == json.loads(lines[0])  # the complete line was kept, not recomputed
    assert _table(killed) == reference


class Broken(ROB):
    name = "broken"

    def _run(self, *args):
        raise RuntimeError("this detector always fails")


def test_a_failing_detector_is_recorded_and_the_run_goes_on(tmp_path):
    rows = benchmark.run(
        benchmark.make("smoke"), ["rob", "tests.test_benchmark:Broken"], tmp_path, progress=False
    )
    broken = [r for r in rows if r["detector"] == "tests.test_benchmark:Broken"]
    assert broken and all(r["status"] == "failed" and "always fails" in r["error"] for r in broken)
    assert all(r["status"] == "ok" for r in rows if r["detector"] == "rob")
    table = {row["detector"]: row for row in report.leaderboard(rows)}
    assert table["tests.test_benchmark:Broken"]["failed"] == 2  # its test episodes


def test_cli_bench_leaderboard_and_errors(tmp_path, capsys):
    out = tmp_path / "cli"
    assert (
        main(["bench", "--suite", "smoke", "--detectors", "bdob", "--out", str(out), "--quiet", "--no-plots"])
        == 0
    )
    printed = capsys.readouterr().out
    assert "bdob" in printed and "leaderboard.md" in printed
    assert main(["leaderboard", str(out), "--no-plots"]) == 0
    assert main(["bench", "--suite", "nope", "--out", str(tmp_path / "x")]) == 2
    assert "unknown suite 'nope'" in capsys.readouterr().err
    assert main(["bench", "--suite", "smoke", "--detectors", "magic", "--out", str(tmp_path / "y")]) == 2
    assert "unknown detector name 'magic'" in capsys.readouterr().err
    assert main(["leaderboard", str(tmp_path / "empty")]) == 2
    assert "holds no episodes.jsonl" in capsys.readouterr().err
    assert main(["list"]) == 0
    listing = capsys.readouterr().out
    assert "bdob_gym/Keti7Cycle-v0" in listing and "standard-v0" in listing and "bdob" in listing
    assert "reactions: brake_hold" in listing and "reflex" in listing and "reactions-v1" in listing
    assert main(["bench", "--suite", "smoke", "--reactions", "hover", "--out", str(tmp_path / "z")]) == 2
    assert "hover" in capsys.readouterr().err
    assert main(["bench", "--suite", "smoke", "--reactions", ",", "--out", str(tmp_path / "w")]) == 2
    assert "--reactions names no reaction" in capsys.readouterr().err


def test_ray_executor_gives_the_same_table(smoke_run, tmp_path):
    ray = pytest.importorskip("ray", reason="the ray extra is not installed")
    try:
        executor = runner.RayExecutor(workers=2)
        out = tmp_path / "ray"
        benchmark.run(benchmark.make("smoke"), DETECTORS, out, executor=executor, progress=False)
    finally:
        ray.shutdown()
    assert _table(out) == _table(smoke_run[0])


# -- version 1 protocol rules -------------------------------------------------------------------------
def _row(detector, key, split, robot, plant, detected_at, false_alarms_at, free_s=3600.0, delay=5.0):
    """A constructed result row: one observable collision detected at the scales where ``detected_at``
    is true, ``false_alarms_at`` false alarms per scale."""
    scales = list(runner.SCALES)
    return {
        "status": "ok",
        "detector": detector,
        "key": key,
        "split": split,
        "suite": "constructed",
        "scenario": {"robot": robot, "plant_seed": plant, "model_error": "exact", "sensors": "ideal"},
        "collisions": [
            {
                "kind": "transient",
                "region": "hand",
                "link": "link2",
                "intended_link": "link2",
                "observable": True,
                "base": False,
                "tau_ratio": 3.0,
                "speed": 0.3,
                "open_peak_force": 100.0,
                "limit": 280.0,
                "detected": detected_at(1.0),
                "masked": False,
                "delay_ms": delay if detected_at(1.0) else None,
            }
        ],
        "sweep": {
            "scales": scales,
            "detected": [[detected_at(s)] for s in scales],
            "delay_ms": [[delay if detected_at(s) else None] for s in scales],
            "masked": [[False] for s in scales],
            "false_alarms": [false_alarms_at(s) for s in scales],
        },
        "false_alarms": false_alarms_at(1.0),
        "free_time_s": free_s,
        "fault_stops": 0,
        "interaction_stops": 0,
        "closed": {"stop_time": None, "collisions": []},
        "roc": {
            str(s): {"detected": 1, "false_alarms": 0, "false_windows": 0, "free_windows": 1}
            for s in runner.ROC_SCALES
        },
        "us_per_step": 1.0,
    }


def test_the_threshold_for_a_budget_comes_from_the_validation_split():
    """On validation, 'a' has 20 false alarms per hour below scale 2 and none from 2 on; on the test
    episodes it has none at any scale. The 10/h point must take scale 2 from validation (a test-chosen
    scale would be 0.5), and so miss the collisions that only scales below 2 detect."""
    rows = []
    for e in range(40):
        rows.append(_row("a", f"t{e}", "test", "r", e % 10, lambda s: s < 2.0, lambda s: 0))
        rows.append(_row("b", f"t{e}", "test", "r", e % 10, lambda s: True, lambda s: 0))
    for e in range(10):
        rows.append(_row("a", f"v{e}", "val", "r", 100 + e, lambda s: True, lambda s: 20 if s < 2.0 else 0))
        rows.append(_row("b", f"v{e}", "val", "r", 100 + e, lambda s: True, lambda s: 0))
    table = {r["detector"]: r for r in report.leaderboard(rows)}
    assert table["a"]["scale_10fah"] == 2.0 and table["b"]["scale_10fah"] == 0.5
    assert table["a"]["detection_rate_at_10fah"] == 0.0 and table["b"]["detection_rate_at_10fah"] == 1.0
    assert table["b"]["rank"] == 1 and table["a"]["tied_with_above"] is False


def test_calibration_leaves_out_injected_fault_samples():
    from bdob_gym.benchmark import episodes
    from bdob_gym.benchmark.suites import Scenario
    from bdob_gym.detectors import make
    from bdob_gym.detectors.base import Recording

    scenario = Scenario("planar2", "hold", "normal", "paper_sim", "realistic", "off", 3.0, 7, 7)
    clean = episodes.run(scenario)
    rec = clean.recording
    tau = rec.tau.copy()
    tau[1500:1503] += 40.0  # a spike the detector cannot tell from a torque: finite, plausible
    spiked = Recording(t=rec.t, q=rec.q, dq=rec.dq, tau=tau, tau_cmd=rec.tau_cmd)
    fault = np.zeros(len(rec), dtype=bool)
    fault[1500:1503] = True
    faulty = episodes.Episode(spiked, (), fault, None)
    robot, nominal = episodes.robot_and_nominal(scenario)
    for name in ("rob", "bdob"):
        det = make(name, robot, nominal=nominal)
        batch = [(spiked, nominal.terms_batch(rec.q, rec.dq))]
        mask = runner.calibration_mask(faulty)
        tail = round(runner.FAULT_TAIL_S / 1e-3)
        assert not mask[1500 : 1503 + tail].any() and mask[:1500].all() and mask[1504 + tail :].all()
        with_mask, _ = runner.calibrated_thresholds(det, batch, [mask])
        without, _ = runner.calibrated_thresholds(det, batch, [np.ones(len(rec), dtype=bool)])
        reference, _ = runner.calibrated_thresholds(det, [(rec, nominal.terms_batch(rec.q, rec.dq))], [mask])
        assert np.all(without > with_mask + 1.0), (without, with_mask)  # the spike would have set them
        np.testing.assert_allclose(with_mask, reference, rtol=0.05)  # spike remains


def test_thresholds_converge_with_60_s_of_calibration():
    """Thresholds from 60 s and from 120 s of collision-free motion of the same physical robot agree
    within 20 % (keti7 on its cycle, moderate model error, realistic sensors)."""
    from bdob_gym.benchmark import episodes
    from bdob_gym.benchmark.suites import Scenario

    long = episodes.run(
        Scenario("keti7", "paper_cycle", "normal", "moderate", "realistic", "off", 120.0, 3, 5)
    )
    robot, nominal = episodes.robot_and_nominal(
        Scenario("keti7", "paper_cycle", "normal", "moderate", "realistic", "off", 1.0, 3, 5)
    )
    rec = long.recording
    terms = nominal.terms_batch(rec.q, rec.dq)
    half = len(rec) // 2 + 1
    from bdob_gym.detectors import make
    from bdob_gym.detectors.base import Recording

    first = Recording(
        t=rec.t[:half], q=rec.q[:half], dq=rec.dq[:half], tau=rec.tau[:half], tau_cmd=rec.tau_cmd[:half]
    )
    for name in ("rob", "bdob", "dob"):
        det = make(name, robot, nominal=nominal)
        th60, _ = runner.calibrated_thresholds(
            det, [(first, nominal.terms_batch(first.q, first.dq))], [np.ones(half, bool)]
        )
        th120, _ = runner.calibrated_thresholds(det, [(rec, terms)], [np.ones(len(rec), bool)])
        assert np.all(th60 <= th120 + 1e-12)
        assert np.all(th60 >= 0.8 * th120), (name, th60 / th120)


def test_a_second_run_into_a_busy_folder_is_refused(tmp_path):
    with runner._locked(tmp_path):  # another run holds the folder
        with pytest.raises(ValueError, match="in use by another bdob-gym bench run"):
            benchmark.run(benchmark.make("smoke"), ["rob"], tmp_path, progress=False)
    assert not (tmp_path / runner.EPISODES_FILE).exists()


def test_resume_into_another_suites_folder_is_refused(smoke_run, tmp_path):
    import shutil

    copy = tmp_path / "q2"
    shutil.copytree(smoke_run[0], copy)
    other = benchmark.Suite("other", "1", "a different suite", benchmark.make("smoke").tests)
    with pytest.raises(ValueError, match="holds suite 'smoke' version '2'"):
        benchmark.run(other, DETECTORS, copy, resume=True, progress=False)
    # duplicated lines (two runs that both wrote) are refused on read, naming the line
    lines = (copy / runner.EPISODES_FILE).read_text().splitlines(keepends=True)
    (copy / runner.EPISODES_FILE).write_text("".join(lines + lines[:1]))
    with pytest.raises(ValueError, match=rf"episodes.jsonl:{len(lines) + 1}: duplicate of line 1"):
        runner.read_lines(copy / runner.EPISODES_FILE)


def test_rematch_rescores_the_matching_and_keeps_the_closed_loops(smoke_run, tmp_path):
    import shutil

    copy = tmp_path / "rematch"
    shutil.copytree(smoke_run[0], copy)
    rows = runner.read_lines(copy / runner.EPISODES_FILE)
    stale = rows[0]
    stale["false_alarms"] += 7  # as an older matching rule might have counted
    stale["closed"]["marker"] = "kept"  # the closed loop is not rerun when its first alarm is unchanged
    (copy / runner.EPISODES_FILE).write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in rows))
    assert runner.rematch(copy, progress=False) == 1
    fresh = {(r["key"], r["detector"]): r for r in runner.read_lines(copy / runner.EPISODES_FILE)}
    again = fresh[(stale["key"], stale["detector"])]
    assert again["false_alarms"] == stale["false_alarms"] - 7 and again["closed"]["marker"] == "kept"
    assert _table(copy) != [] and len(fresh) == len(rows)
