"""The README's Python snippets run as a reader runs them: each ```python block saved as a file in an
empty folder and run as a script (``python snippet.py``), so a missing main guard, an import that only
works from the repository or a folder left behind by an earlier run shows here.

A snippet that trains for minutes may opt out with a line ``# readme-test: skip (<why>)``; none does:
they are kept small enough to run in seconds."""

import re
import subprocess
import sys
from importlib.util import find_spec
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
OPT_OUT = "# readme-test: skip"
# what a snippet needs beyond the base install, by what it imports
EXTRAS = {"bdob_gym.rl": "stable_baselines3", "integrations import robosuite": "robosuite"}
# what each section's snippet prints when it works (a snippet can exit 0 and still be wrong)
EXPECT = {
    "Detectors": r"thresholds \[[0-9. ]+\] N m; first alarm at 1\.5\d+ s",
    "Reinforcement learning with collision-safe stops": r"success rate [0-9.]+",
}


def snippets() -> list[tuple[str, str]]:
    """(section heading, code) of every ```python block of the README, numbered within a section."""
    found, heading, seen = [], "top", {}
    lines = README.read_text().splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("#") and not line.startswith("#!"):
            heading = line.lstrip("#").strip()
        if line.strip() == "```python":
            end = next(j for j in range(i + 1, len(lines)) if lines[j].strip() == "```")
            seen[heading] = seen.get(heading, 0) + 1
            found.append((f"{heading} {seen[heading]}", "\n".join(lines[i + 1 : end]) + "\n"))
            i = end
        i += 1
    return found


def test_the_readme_has_the_snippets_this_file_checks():
    names = [name for name, _ in snippets()]
    assert len(names) >= 4
    for section in EXPECT:
        assert f"{section} 1" in names


@pytest.mark.parametrize(("name", "code"), snippets(), ids=[name for name, _ in snippets()])
def test_readme_snippet_runs_as_a_script(name, code, tmp_path):
    if OPT_OUT in code:
        pytest.skip(code.split(OPT_OUT, 1)[1].splitlines()[0].strip() or "opted out")
    for marker, module in EXTRAS.items():
        if marker in code and find_spec(module) is None:
            pytest.skip(f"needs {module}")
    script = tmp_path / "snippet.py"
    script.write_text(code)
    done = subprocess.run(
        [sys.executable, script.name], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, f"{name} failed:\n{done.stderr[-3000:]}"
    assert "Traceback" not in done.stderr, done.stderr[-3000:]
    section = name.rsplit(" ", 1)[0]
    if section in EXPECT:
        assert re.search(EXPECT[section], done.stdout), done.stdout[-2000:]


def test_the_real_robots_commands_run_as_written(tmp_path):
    """The README's "Real robots" shell block, pasted into bash in an empty folder: calibrate, score and
    check-model on the shipped Franka logs, each exiting 0, and the files they say they write."""
    text = README.read_text()
    section = text[text.index("## Real robots") :]
    block = section[
        section.index("```bash\n") + len("```bash\n") : section.index("```\n", section.index("```bash"))
    ]
    result = subprocess.run(
        ["bash", "-e", "-c", block], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert (tmp_path / "thresholds.json").is_file() and (tmp_path / "scores.json").is_file()
    assert "bdob |" in result.stdout and "setCollisionBehavior" in result.stdout
