"""The base install, without the ``robosuite`` extra: bdob-gym, every catalogue arm (the robosuite arms are
shipped), an episode and the CLI work; the robosuite tasks fail with one line naming the extra. robosuite
is hidden from a subprocess by a ``sys.meta_path`` finder, as if it were not installed."""

from __future__ import annotations

import subprocess
import sys

EXTRA = 'pip install "bdob-gym[robosuite]"'

HIDE_ROBOSUITE = """
import importlib.abc, sys

class HideRobosuite(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "robosuite" or name.startswith("robosuite."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None

sys.meta_path.insert(0, HideRobosuite())
"""

WITHOUT_ROBOSUITE = """
import gymnasium as gym
import numpy as np
import bdob_gym
from bdob_gym.robots import catalogue
from bdob_gym.robots.scene import build_scene

try:
    import robosuite
except ModuleNotFoundError:
    pass
else:
    raise SystemExit("robosuite is not hidden")
for name in catalogue.names():
    robot = catalogue.builtin(name)
    assert robot.mjcf_path.is_relative_to(catalogue._ASSETS), robot.mjcf_path
    scene = build_scene(robot)
    assert len(scene.robot_geom_ids) > 0, name
env = gym.make("bdob_gym/PandaPickPlace-v0")
obs, info = env.reset(seed=0)
for _ in range(300):
    obs, reward, terminated, truncated, info = env.step(0)
assert np.all(np.isfinite(obs)) and not terminated, info
env.close()
try:
    gym.make("bdob_gym/RobosuiteLift-Panda-v0")
except ModuleNotFoundError as exc:
    print("ERROR:", exc)
assert "robosuite" not in sys.modules
print("OK", len(catalogue.names()))
"""


def _run(code: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", HIDE_ROBOSUITE + code, *args], capture_output=True, text=True, timeout=300
    )


def test_base_install_runs_every_catalogue_arm_and_an_episode_without_robosuite():
    result = _run("import sys\n" + WITHOUT_ROBOSUITE)
    assert result.returncode == 0, result.stderr[-3000:]
    lines = result.stdout.splitlines()
    assert lines[-1] == "OK 8"
    (error,) = [line for line in lines if line.startswith("ERROR:")]
    assert EXTRA in error and "robosuite is not installed" in error


def test_cli_names_the_extra_in_one_line_without_robosuite(tmp_path):
    code = "import sys\nfrom bdob_gym.cli import main\nsys.exit(main(sys.argv[1:]))\n"
    result = _run(code, "bench", "--suite", "robosuite-v0", "--out", str(tmp_path / "rs"), "--quiet")
    assert result.returncode == 2, result.stderr[-3000:]
    assert "Traceback" not in result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith("bdob-gym: error:")]
    assert len(errors) == 1 and EXTRA in errors[0], result.stderr
