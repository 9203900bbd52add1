"""Hardening of the command line's inputs and outputs: logs and thresholds given to ``score``, damaged or
full output folders, workers of a killed run, files written outside ``--out``, model files."""

import errno
import json
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from bdob_gym.cli import main
from bdob_gym.logs import LogError, read_log


def write_log(path, dof=2, rows=2000, dt=1e-3, edit=None):
    """A synthetic CSV log (contact-free; values are arbitrary, only their form matters here)."""
    rng = np.random.default_rng(0)
    columns = ["t"] + [f"{n}{i}" for n in ("q", "dq", "tau") for i in range(1, dof + 1)]
    data = np.column_stack([np.arange(rows) * dt, 0.01 * rng.normal(size=(rows, 3 * dof))])
    if edit is not None:
        edit(data)
    np.savetxt(path, data, delimiter=",", header=",".join(columns), comments="", fmt="%.17g")
    return path


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("bdob-gym: error:"), err
    return err[0]


# -- 7. score: logs ----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("row", "column", "value"),
    [(0, 0, np.nan), (500, 0, np.nan), (500, 0, np.inf), (40, 5, np.inf), (40, 3, -np.inf), (7, 6, np.nan)],
)
def test_nan_or_inf_names_row_and_column(tmp_path, row, column, value):
    names = ["t", "q1", "q2", "dq1", "dq2", "tau1", "tau2"]

    def edit(data):
        data[row, column] = value

    log = write_log(tmp_path / "log.csv", edit=edit)
    with pytest.raises(LogError, match=f"row {row + 2}, column {names[column]}: .* not a finite number"):
        read_log(log, 2)


@pytest.mark.parametrize(("scale", "unit"), [(1e3, "milliseconds"), (1e6, "microseconds")])
def test_time_in_ms_or_us_is_named(tmp_path, scale, unit):
    log = write_log(tmp_path / "log.csv", dt=1e-3 * scale)
    with pytest.raises(LogError, match=f"looks like {unit}"):
        read_log(log, 2)


def test_time_gap_is_refused_not_counted_as_free_time(tmp_path, capsys):
    def edit(data):
        data[1000:, 0] += 1e6

    log = write_log(tmp_path / "log.csv", edit=edit)
    with pytest.raises(LogError, match="column t jumps by 1e\\+06 s at row 1002"):
        read_log(log, 2)
    assert main(["score", "--log", str(log), "--robot", "planar2", "--detectors", "rob"]) == 2
    assert "split the log" in one_error_line(capsys)
    # a stated limit: a larger one accepts the gap
    read_log(log, 2, max_gap_s=2e6)


def test_joint_count_must_match_the_robot(tmp_path, capsys):
    log = write_log(tmp_path / "log7.csv", dof=7)
    with pytest.raises(LogError, match="the log has 7 joints .* the robot 6"):
        read_log(log, 6)
    assert main(["score", "--log", str(write_log(tmp_path / "log2.csv")), "--robot", "panda"]) == 2
    assert "the log has 2 joints (q1..q2), the robot 7" in one_error_line(capsys)


def test_parquet_without_pyarrow_is_one_line(tmp_path, monkeypatch, capsys):
    pytest.importorskip("pandas")
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "fastparquet", None)
    log = tmp_path / "log.parquet"
    log.write_bytes(b"PAR1")
    assert main(["score", "--log", str(log), "--robot", "planar2"]) == 2
    assert "pip install" in one_error_line(capsys)


# -- 7. score: thresholds ----------------------------------------------------------------------------------
def test_thresholds_list_is_refused(tmp_path, capsys):
    log = write_log(tmp_path / "log.csv")
    for text in ("[1.0, 2.0]", "[]", "{}", '{"rob": [1.0]}', '{"rob": "x"}', "not json"):
        (tmp_path / "t.json").write_text(text)
        args = ["score", "--log", str(log), "--robot", "planar2", "--thresholds", str(tmp_path / "t.json")]
        assert main(args) == 2, text
        assert str(tmp_path / "t.json") in one_error_line(capsys)


def test_score_out_file_is_accepted_as_thresholds(tmp_path, monkeypatch, capsys):
    log = write_log(tmp_path / "log.csv")
    th = tmp_path / "th.json"
    common = ["--log", str(log), "--robot", "planar2"]
    assert main(["calibrate", *common, "--detectors", "rob,bdob", "--out", str(th)]) == 0
    first = tmp_path / "first.json"
    assert main(["score", *common, "--thresholds", str(th), "--out", str(first)]) == 0

    def no_calibration(*args, **kwargs):
        raise AssertionError("recalibrated although --thresholds gave every detector's thresholds")

    monkeypatch.setattr("bdob_gym.logs.scoring.calibrate_logs", no_calibration)
    second = tmp_path / "second.json"
    args = ["score", *common, "--thresholds", str(first), "--out", str(second)]
    assert main(args) == 0
    before, after = json.loads(first.read_text()), json.loads(second.read_text())
    assert [r["detector"] for r in after["results"]] == ["rob", "bdob"]
    assert [r["thresholds"] for r in after["results"]] == [r["thresholds"] for r in before["results"]]
    capsys.readouterr()
    # a detector the file has no thresholds for is refused, not silently calibrated
    assert main([*args[:-2], "--detectors", "rob,dob"]) == 2
    assert "no thresholds for dob" in one_error_line(capsys)


# -- 8. output folders -------------------------------------------------------------------------------------
@pytest.mark.parametrize("line", ["{}", '{"key": "a"', '{"key": "a", "detector": "rob"}\n' * 2])
def test_damaged_results_are_one_line(tmp_path, capsys, line):
    (tmp_path / "episodes.jsonl").write_text(line.rstrip("\n") + "\n")
    assert main(["leaderboard", str(tmp_path), "--no-plots"]) == 2
    assert f"{tmp_path / 'episodes.jsonl'}:" in one_error_line(capsys)


def test_full_disk_is_one_line(tmp_path, monkeypatch, capsys):
    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "episodes.jsonl"))

    monkeypatch.setattr("bdob_gym.benchmark.run", full)
    assert main(["bench", "--suite", "smoke", "--out", str(tmp_path), "--quiet", "--no-plots"]) == 2
    line = one_error_line(capsys)
    assert "No space left on device" in line and "--resume" in line


PARENT = """
import os, sys, time
from bdob_gym.benchmark.workers import pool

def work(path):
    open(path + str(os.getpid()), "w").close()
    time.sleep(60)

if __name__ == "__main__":
    with pool(2) as p:
        for k in range(2):
            p.submit(work, sys.argv[1] + str(k) + "_")
        time.sleep(60)
"""


def test_workers_end_with_a_killed_parent(tmp_path):
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    parent = subprocess.Popen([sys.executable, str(script), str(tmp_path / "w")])
    deadline = time.monotonic() + 60
    while len(list(tmp_path.glob("w*_*"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    pids = [int(p.name.split("_")[-1]) for p in tmp_path.glob("w*_*")]
    assert len(pids) == 2
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 10
    alive = pids
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = [p for p in pids if _alive(p)]
    assert not alive, f"workers {alive} outlived their parent"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (dead, not yet reaped by init) counts as ended
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split(")")[-1].split()[0] != "Z"


# -- 9. files written outside --out ------------------------------------------------------------------------
def _python(code: str, cwd, **env) -> subprocess.CompletedProcess:
    environ = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        cwd=cwd,
        env={**environ, **env},
        capture_output=True,
        text=True,
        check=True,
    )


def test_numba_cache_goes_to_a_user_cache_dir(tmp_path):
    code = "import bdob_gym, numba; print(numba.config.CACHE_DIR)"
    out = _python(code, tmp_path, HOME=str(tmp_path))
    assert out.stdout.strip() == str(tmp_path / ".cache" / "bdob-gym" / "numba")
    out = _python(code, tmp_path, HOME=str(tmp_path), NUMBA_CACHE_DIR=str(tmp_path / "mine"))
    assert out.stdout.strip() == str(tmp_path / "mine")


def test_no_mujoco_log_in_the_working_directory(tmp_path):
    code = """
        import numpy as np
        import bdob_gym, mujoco
        m = mujoco.MjModel.from_xml_string(
            '<mujoco><worldbody><body><joint/><geom size=".1"/></body></worldbody></mujoco>'
        )
        d = mujoco.MjData(m)
        d.qvel[0] = np.nan
        mujoco.mj_step(m, d)
    """
    out = _python(code, tmp_path)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert "MuJoCo: Nan, Inf or huge value in QVEL" in out.stderr


def test_roll_pitch_chain_removes_its_temporary_folder(tmp_path):
    code = """
        from bdob_gym.analysis import roll_pitch_chain
        from bdob_gym.nominal import NominalModel
        for n in (1, 2, 3):
            NominalModel(roll_pitch_chain(n))
    """
    _python(code, tmp_path, TMPDIR=str(tmp_path))
    assert not list(tmp_path.glob("bdob_chain*"))


# -- 10. model files ---------------------------------------------------------------------------------------
class _Payload:
    def __reduce__(self):
        return (open, ("PWNED", "w"))


def test_evaluate_refuses_a_model_that_is_not_a_zip(tmp_path, monkeypatch, capsys):
    from bdob_gym.rl.train import TrainConfig

    monkeypatch.chdir(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps(TrainConfig().to_dict()))
    model = tmp_path / "model.zip"
    model.write_bytes(pickle.dumps(_Payload()))
    assert main(["evaluate", str(model), "--episodes", "1"]) == 2
    assert "is not a zip file" in one_error_line(capsys)
    assert not (tmp_path / "PWNED").exists()


def test_train_resume_refuses_a_checkpoint_that_is_not_a_zip(tmp_path, monkeypatch):
    from bdob_gym.rl import train as rl_train

    config = rl_train.TrainConfig(timesteps=10)
    (tmp_path / "config.json").write_text(json.dumps(config.to_dict()))
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "model_8_steps.zip").write_bytes(pickle.dumps(_Payload()))

    def no_calibration(*args, **kwargs):
        raise AssertionError("calibrated before checking the checkpoint")

    monkeypatch.setattr(rl_train, "calibration", no_calibration)
    with pytest.raises(ValueError, match="is not a zip file"):
        rl_train.train(config, tmp_path, resume=True, progress=False)
