"""Bring your own log: scoring a CSV log, and clear errors for malformed ones."""

import json

import numpy as np
import pandas as pd
import pytest

from bdob_gym.cli import main
from bdob_gym.envs import StopSignalEnv
from bdob_gym.logs import LogError, read_log


def write_log(path, steps=3000):
    env = StopSignalEnv(
        "planar2",
        task="hold",
        model_error="paper_sim",
        sensors="realistic",
        contacts="paper_sim",
        default_steps=steps,
    )
    obs, info = env.reset(seed=0)
    rows = []
    for _ in range(steps):
        rows.append([info["t"], *obs[:6], int(info["collision"])])
        obs, _, _, _, info = env.step(0)
    columns = ["t", "q1", "q2", "dq1", "dq2", "tau1", "tau2", "contact"]
    pd.DataFrame(rows, columns=columns).to_csv(path, index=False)


def test_score_a_log(tmp_path, capsys):
    log = tmp_path / "robot.csv"
    write_log(log)
    out = tmp_path / "scores.json"
    assert (
        main(["score", "--log", str(log), "--robot", "planar2", "--detectors", "rob,bdob", "--out", str(out)])
        == 0
    )
    scores = pd.DataFrame(json.loads(out.read_text())["results"])
    assert list(scores["detector"]) == ["rob", "bdob"]
    assert scores["collisions"].tolist() == [1, 1]
    assert scores.loc[scores.detector == "bdob", "detected"].item() == 1
    # calibrated on the log itself: its false alarms are withheld, and the table says why
    assert scores["false_alarms_per_hour"].isna().all()
    assert "detector | detected / collisions" in capsys.readouterr().out


def test_malformed_logs_name_the_column_or_row(tmp_path):
    good = tmp_path / "good.csv"
    write_log(good, steps=50)
    frame = pd.read_csv(good)
    frame.drop(columns=["dq2"]).to_csv(tmp_path / "missing.csv", index=False)
    with pytest.raises(LogError, match="missing column.*dq2"):
        read_log(tmp_path / "missing.csv", 2)
    bad = frame.astype(object)
    bad.loc[7, "tau1"] = "oops"
    bad.to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(LogError, match="row 9, column tau1: 'oops' is not a number"):
        read_log(tmp_path / "bad.csv", 2)
    back = frame.copy()
    back.loc[10, "t"] = 0.0
    back.to_csv(tmp_path / "back.csv", index=False)
    with pytest.raises(LogError, match="column t does not increase at row 12"):
        read_log(tmp_path / "back.csv", 2)
    with pytest.raises(LogError, match="does not exist"):
        read_log(tmp_path / "none.csv", 2)
    rec, contact, _ = read_log(good, 2)
    assert rec.q.shape == (50, 2) and contact is not None and not np.any(contact)
    assert main(["score", "--log", str(tmp_path / "missing.csv"), "--robot", "planar2"]) == 2
