"""``--resume`` never mixes two works in one folder: the scenario list, the arms' MJCF files and the
detector list are part of what a folder holds, and a mismatch is refused in one line."""

import json
import shutil
from dataclasses import replace

import pytest

from bdob_gym import benchmark, robots
from bdob_gym.benchmark import runner

DETECTORS = ["rob"]


@pytest.fixture(scope="module")
def planar_run(tmp_path_factory):
    """A smoke run of planar2 given as an MJCF file (so that its file can change under the folder)."""
    folder = tmp_path_factory.mktemp("arm")
    arm = folder / "arm.xml"
    shutil.copy(robots.resolve("planar2").mjcf_path, arm)
    suite = benchmark.make("smoke", robot=str(arm))
    out = folder / "run"
    benchmark.run(suite, DETECTORS, out, progress=False)
    return suite, out, arm


def test_the_folder_stores_a_fingerprint_and_the_same_work_resumes(planar_run):
    suite, out, _ = planar_run
    stored = json.loads((out / "suite.json").read_text())["fingerprint"]
    assert stored == runner.suite_fingerprint(suite)
    benchmark.run(suite, DETECTORS, out, resume=True, progress=False)  # nothing changed: accepted


def test_an_edited_scenario_list_under_the_same_name_is_refused(planar_run, tmp_path):
    suite, out, _ = planar_run
    copy = tmp_path / "run"
    shutil.copytree(out, copy)
    # a file that spoofs the suite's name and version with other scenarios
    spoof = replace(suite, tests=tuple(replace(s, duration_s=s.duration_s + 1) for s in suite.tests))
    with pytest.raises(ValueError, match="another scenario list"):
        benchmark.run(spoof, DETECTORS, copy, resume=True, progress=False)


def test_an_mjcf_edited_between_a_kill_and_resume_is_refused(planar_run, tmp_path):
    suite, out, arm = planar_run
    copy = tmp_path / "run"
    shutil.copytree(out, copy)
    original = arm.read_text()
    try:
        arm.write_text(original.replace("</mujoco>", "<!-- edited -->\n</mujoco>"))
        with pytest.raises(ValueError, match=r"another version of .*arm\.xml"):
            benchmark.run(suite, DETECTORS, copy, resume=True, progress=False)
    finally:
        arm.write_text(original)


def test_resume_with_other_detectors_is_refused(planar_run, tmp_path):
    suite, out, _ = planar_run
    copy = tmp_path / "run"
    shutil.copytree(out, copy)
    with pytest.raises(ValueError, match=r"run with detectors \['rob'\], not \['rob', 'bdob'\]"):
        benchmark.run(suite, ["rob", "bdob"], copy, resume=True, progress=False)
    assert json.loads((copy / "suite.json").read_text())["detectors"] == ["rob"]  # not rewritten


# -- report: nothing to rank -----------------------------------------------------------------------------
def test_a_suite_of_validation_scenarios_only_is_refused_before_it_runs(tmp_path):
    suite = benchmark.make("smoke", robot="planar2")
    only_val = replace(suite, name="only-val", tests=tuple(replace(s, split="val") for s in suite.tests))
    with pytest.raises(ValueError, match="validation scenarios only"):
        benchmark.run(only_val, DETECTORS, tmp_path / "run", progress=False)
    assert not (tmp_path / "run" / runner.EPISODES_FILE).exists()


def test_a_folder_of_validation_rows_only_is_one_line_and_an_empty_table_a_clear_one(planar_run, tmp_path):
    from bdob_gym.benchmark import report
    from bdob_gym.cli import main

    _, out, _ = planar_run
    copy = tmp_path / "run"
    shutil.copytree(out, copy)
    rows = [json.loads(line) for line in (copy / runner.EPISODES_FILE).read_text().splitlines()]
    val = [json.dumps(r) for r in rows if r.get("split") == "val"]
    (copy / runner.EPISODES_FILE).write_text("\n".join(val) + "\n")
    with pytest.raises(ValueError, match="validation episodes only"):
        report.write(copy, plots=False)
    assert main(["leaderboard", str(copy), "--no-plots"]) == 2
    assert report.compact([]) == "no detector has a scored test episode: nothing to rank"


# -- small ones ----------------------------------------------------------------------------------------------
def test_a_truncated_calibration_file_is_named(planar_run, tmp_path):
    suite, out, _ = planar_run
    copy = tmp_path / "run"
    shutil.copytree(out, copy)
    key = next(iter(suite.calibration()))
    path = runner.calibration_path(copy, key, DETECTORS)
    path.write_text(path.read_text()[:20])
    with pytest.raises(ValueError, match=rf"{path.name}: a damaged calibration file"):
        benchmark.run(suite, DETECTORS, copy, resume=True, progress=False)


def test_only_the_headline_suite_writes_the_committed_leaderboard(tmp_path, monkeypatch):
    import importlib.util
    import sys
    from pathlib import Path

    scripts = Path(__file__).resolve().parents[1] / "scripts"
    monkeypatch.syspath_prepend(str(scripts))
    spec = importlib.util.spec_from_file_location("leaderboard_script", scripts / "leaderboard.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    root = tmp_path / "repo"
    root.mkdir()
    (root / "LEADERBOARD.md").write_text("committed headline\n")
    monkeypatch.setattr(module, "ROOT", root)
    monkeypatch.setattr(module, "BUILTIN", {"rob": "bdob_gym.detectors.rob:ROB"})
    monkeypatch.setattr(
        sys, "argv", ["leaderboard.py", "--suite", "smoke", "--workers", "1", "--out", str(tmp_path / "s")]
    )
    module.main()
    assert (root / "LEADERBOARD.md").read_text() == "committed headline\n"
    assert "smoke" in (tmp_path / "s" / "LEADERBOARD.md").read_text()


def test_a_closed_pipe_ends_quietly():
    import subprocess
    import sys

    p = subprocess.Popen(
        [sys.executable, "-m", "bdob_gym", "check-robot", "planar2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    p.stdout.close()  # the reader is gone before anything was written (``| head`` that has finished)
    err = p.stderr.read().decode()
    p.wait(timeout=300)
    assert "Broken pipe" not in err and "Traceback" not in err, err
    assert p.returncode == 141


def test_a_folder_moved_to_another_clone_still_resumes(planar_run, tmp_path):
    """The MJCF hashes are keyed by the robot's name and paths relative to its file, never by where the
    clone lies: a catalogue arm's run folder resumes in another clone of the repository."""
    suite, _, arm = planar_run
    fingerprint = runner.suite_fingerprint(benchmark.make("smoke"))
    assert fingerprint["mjcf_sha256"] == {
        "planar2": {"planar2.xml": runner._file_sha256(robots.resolve("planar2").mjcf_path)}
    }
    moved = tmp_path / "elsewhere"
    moved.mkdir()
    shutil.copy(arm, moved / arm.name)
    relocated = benchmark.make("smoke", robot=str(moved / arm.name))
    assert list(runner.suite_fingerprint(relocated)["mjcf_sha256"].values()) == list(
        runner.suite_fingerprint(suite)["mjcf_sha256"].values()
    )
