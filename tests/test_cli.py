"""The command line and the demo."""

import subprocess
import sys

import numpy as np
import pytest

from bdob_gym.cli import main
from bdob_gym.demo import run_demo


def test_demo_contact_shows_in_the_true_external_torque():
    result = run_demo(seed=1)
    # A 40 N push on link 1 loads joint 1 only (link 2 is outboard of the contact).
    assert result.peak_force_n > 39.0
    lever = np.linalg.norm(result.contact_point_m[[0, 2]])
    assert result.peak_tau_ext_nm[0] == pytest.approx(result.peak_force_n * lever, rel=1e-3)
    assert result.peak_tau_ext_nm[1] < 1e-9
    # The unmodelled 5 kg payload is a static torque of several N m on joint 1 in the naive signal.
    assert result.model_error_nm[0] > 5.0


def test_cli_list_and_errors(capsys):
    assert main(["list"]) == 0
    assert "keti7" in capsys.readouterr().out


def test_import_is_light():
    """``import bdob_gym`` (what `bdob-gym --help` needs) loads none of the heavy libraries: the physics,
    the compiler and the plotting come with the modules that use them (checked by what is imported, not
    by a time, which a loaded machine would make flaky)."""
    code = (
        "import sys, bdob_gym; print(' '.join(m for m in ('mujoco', 'pinocchio', 'numba', 'torch', 'scipy', "
        "'matplotlib', 'pandas') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def _error(capsys, argv: list[str]) -> str:
    """Run the command line, expect exit status 2 and one line on stderr without a traceback."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.startswith("bdob-gym: error:")]
    assert len(lines) == 1, err
    return lines[0]


def test_an_out_that_is_a_file_is_one_line_naming_out(tmp_path, capsys):
    existing = tmp_path / "README.md"
    existing.write_text("not a folder")
    for command in (["bench", "--suite", "smoke"], ["reproduce", "--quick"], ["train"]):
        line = _error(capsys, [*command, "--out", str(existing)])
        assert "--out" in line and "is a file, not a folder" in line
    assert existing.read_text() == "not a folder"
    line = _error(capsys, ["score", "--log", "x.csv", "--robot", "panda", "--out", str(tmp_path)])
    assert "--out" in line and "is a folder" in line


def test_verbose_shows_the_traceback_of_an_error(tmp_path, capsys):
    existing = tmp_path / "file"
    existing.write_text("")
    assert main(["bench", "--out", str(existing), "--verbose"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.rstrip().splitlines()[-1].startswith("bdob-gym: error: --out")


def test_version_and_help_show_defaults_and_choices(capsys):
    import argparse

    from bdob_gym import __version__
    from bdob_gym.cli import build_parser

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0 and __version__ in capsys.readouterr().out
    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    assert {"bench", "train", "evaluate", "reproduce", "score"} <= set(commands)
    for name, sub in commands.items():
        text = " ".join(sub.format_help().split())
        assert "--verbose" in text, name
        for action in sub._actions:
            if not action.option_strings or action.default in (None, argparse.SUPPRESS):
                continue
            if action.default is not False:
                assert f"(default: {action.default})" in text, (name, action.dest)
            if action.choices:
                assert "{" + ",".join(action.choices) + "}" in text, (name, action.dest)
    assert "{ppo,sac,td3}" in " ".join(commands["train"].format_help().split())


def test_a_json_argument_that_does_not_parse_names_its_flag(tmp_path, capsys):
    line = _error(capsys, ["train", "--algo-kwargs", "{bad", "--out", str(tmp_path / "run")])
    assert "--algo-kwargs" in line and "--env-kwargs" not in line
    line = _error(capsys, ["train", "--env-kwargs", "[1, 2]", "--out", str(tmp_path / "run")])
    assert "--env-kwargs" in line and "JSON object" in line
    assert not (tmp_path / "run").exists()


def test_train_and_evaluate_without_the_rl_extra_name_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "torch", None)  # import torch now raises ImportError
    for argv in (["train", "--out", str(tmp_path / "run")], ["evaluate", str(tmp_path / "model.zip")]):
        line = _error(capsys, argv)
        assert "'rl' extra" in line and 'pip install "bdob-gym[rl]"' in line
    assert not (tmp_path / "run").exists()


def test_the_compact_table_fits_a_terminal_and_names_the_full_one():
    from bdob_gym.benchmark import report

    names = ["fixed_band_dob", "bdob", "rob", "dob", "energy", "torque_threshold"]
    v1 = [
        {
            "rank": i + 1,
            "detector": d,
            "tied_with_above": i > 0,
            "detection_rate_at_10fah": 0.8 - 0.01 * i,
            "detection_rate_at_10fah_ci": [0.734, 0.823],
            "detection_rate_at_1fah": 0.7,
            "delay_ms_median_at_10fah": 12.5,
            "false_alarms_per_hour_at_10fah": 6.41,
            "safety_score": float("nan"),
            **{c: 1.0 for c in report.COLUMNS if c not in ("rank", "detector")},
        }
        for i, d in enumerate(names)
    ]
    v0 = [{k: v for k, v in row.items() if "fah" not in k} for row in v1]
    for table in (v1, v0):
        text = report.compact(table)
        lines = text.splitlines()
        assert max(map(len, lines)) <= 100
        assert all(any(line.split()[1:2] == [d] for line in lines) for d in names)
        headers = [h for h in lines[0].split("  ") if h.strip()]
        assert 5 <= len(headers) <= 8  # a few headline columns of the 22
    assert "0.8 [0.734, 0.823]" in report.compact(v1) and "2=" in report.compact(v1)


def test_reproduce_prints_a_line_per_stage(capsys):
    from bdob_gym.paper.reproduce import _Stages

    stage = _Stages(3, enabled=True)
    stage("first")
    stage("second")
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "reproduce [1/3] first"
    assert err[1].startswith("reproduce [2/3] second (previous stage ")
    _Stages(3, enabled=False)("silent")
    assert capsys.readouterr().err == ""
