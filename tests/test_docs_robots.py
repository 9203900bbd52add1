"""docs/robots.md, the bring-your-own-arm walkthrough: its Python steps run as written, and the messages
and suite file it shows are the ones bdob-gym gives."""

import re
import shutil
from pathlib import Path

import pytest

from bdob_gym import robots
from bdob_gym.benchmark import suites

ROOT = Path(__file__).resolve().parents[1]
DOC = (ROOT / "docs" / "robots.md").read_text()


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC, flags=re.S)


def test_the_walkthrough_runs(tmp_path, monkeypatch):
    shutil.copytree(ROOT / "docs" / "examples", tmp_path / "docs" / "examples")
    monkeypatch.chdir(tmp_path)
    blocks = _python_blocks()
    assert len(blocks) == 6
    try:
        for block in blocks:
            # quick on the Puma takes a minute: the test runs the same steps on the smoke template
            code = block.replace('"quick"', '"smoke"').replace("puma-quick", "puma-smoke")
            exec(compile(code, "docs/robots.md", "exec"), {"__name__": "walkthrough"})
    finally:
        for name in ("puma560", "puma560_fast"):
            if name in robots.names():
                robots.unregister(name)
    assert (tmp_path / "puma_log.csv").is_file()
    assert "smoke@puma560" in (tmp_path / "runs" / "puma-smoke" / "leaderboard.md").read_text()


def test_the_check_it_shows_is_the_check_it_runs():
    shown = re.findall(r"^  (PASS|FAIL|SKIP)  (\w+)", DOC, flags=re.M)
    report = robots.check_robot(str(ROOT / "docs" / "examples" / "puma560.xml"), states=3, motion_s=0.3)
    assert [name for _, name in shown] == [c.name for c in report.checks]
    assert report.passed and {status for status, _ in shown} == {"PASS"}


@pytest.mark.parametrize(
    ("edit", "shown"),
    [
        ("", r"joint 'j6' needs exactly one torque actuator and has none: .*"),
        ('<motor joint="j6" gear="0" ctrlrange="-21.3 21.3"/>', r"joint 'j6': its actuator has gear 0 .*"),
    ],
)
def test_the_refusals_it_shows_are_the_ones_given(tmp_path, edit, shown):
    text = (ROOT / "docs" / "examples" / "puma560.xml").read_text()
    path = tmp_path / "arm.xml"
    path.write_text(text.replace('<motor joint="j6" ctrlrange="-21.3 21.3"/>', edit))
    with pytest.raises(ValueError) as info:
        robots.make(str(path))
    message = str(info.value).removeprefix(f"{path}: ")
    assert re.search(shown, message)
    assert f"arm.xml: {message}" in DOC


def test_the_example_suite_file_loads():
    suite = suites.load(ROOT / "docs" / "examples" / "puma560_suite.toml")
    assert suite.name == "puma-errors" and len(suite.tests) == 8
    assert {s.model_error for s in suite.tests} == {"exact", "paper"}
    assert {s.contacts for s in suite.tests} == {"transient", "off"}
