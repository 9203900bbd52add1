"""The benchmark: matching rules, the run (resume, workers, failures), the leaderboard files, the CLI."""

import json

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
    assert len(rows) == 2 * len(DETECTORS) and all(r["status"] == "ok" for r in rows)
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
    ):
        assert column in board.columns
    assert sorted(board["rank"]) == [1, 2]
    assert board["collisions"].min() >= 1
    for name in (
        "leaderboard.md",
        "roc.png",
        "delays.png",
        "false_alarms_vs_delay.png",
        "sample_collision.png",
    ):
        assert (out / name).stat().st_size > 0
    episodes = pd.read_json(out / "episodes.jsonl", lines=True)
    assert len(episodes) == len(rows)


def _table(out):
    return [
        {k: v for k, v in row.items() if k != "us_per_step"}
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
    assert len(keys) == len(set(keys)) == 2 * len(DETECTORS)  # nothing lost, nothing done twice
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
    assert table["tests.test_benchmark:Broken"]["failed"] == 2


def test_cli_bench_leaderboard_and_errors(tmp_path, capsys):
    out = tmp_path / "cli"
    assert (
        main(["bench", "--suite", "smoke", "--detectors", "bdob", "--out", str(out), "--quiet", "--no-plots"])
        == 0
    )
    assert "| 1 | bdob | smoke |" in capsys.readouterr().out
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


def test_ray_executor_gives_the_same_table(smoke_run, tmp_path):
    ray = pytest.importorskip("ray", reason="the ray extra is not installed")
    try:
        executor = runner.RayExecutor(workers=2)
        out = tmp_path / "ray"
        benchmark.run(benchmark.make("smoke"), DETECTORS, out, executor=executor, progress=False)
    finally:
        ray.shutdown()
    assert _table(out) == _table(smoke_run[0])
