"""Module layering: the ground-truth types, matching and log scoring load without the simulation stack."""

import subprocess
import sys


def test_matching_and_log_scoring_import_no_simulation_stack():
    code = (
        "import sys\n"
        "import bdob_gym.truth, bdob_gym.benchmark.matching, bdob_gym.logs\n"
        "heavy = [m for m in ('mujoco', 'pinocchio', 'numba', 'bdob_gym.simulation') if m in sys.modules]\n"
        "print(','.join(heavy))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"imported: {out.stdout.strip()}"


def test_a_registered_backend_runs_its_tasks_and_an_unknown_one_names_the_task():
    import pytest

    from bdob_gym.benchmark import backends, episodes
    from bdob_gym.benchmark.suites import Scenario

    calls = []

    class Fake:
        @staticmethod
        def run(scenario, detector=None):
            calls.append((scenario.task, detector))
            return "episode"

        @staticmethod
        def robot_and_nominal(scenario):
            return "robot", "nominal"

    backends.register("fake", Fake)
    scenario = Scenario("panda", "fake/Reach", "normal", "exact", "ideal", "off", 1.0, 0, 0)
    assert episodes.run(scenario) == "episode" and calls == [("fake/Reach", None)]
    assert episodes.robot_and_nominal(scenario) == ("robot", "nominal")
    with pytest.raises(ValueError, match="reaction must be None"):
        episodes.run(scenario, reaction="reflex")
    unknown = Scenario("panda", "nowhere/Reach", "normal", "exact", "ideal", "off", 1.0, 0, 0)
    with pytest.raises(ValueError, match=r"task 'nowhere/Reach': no backend 'nowhere' \(known: .*robosuite"):
        episodes.run(unknown)
    assert backends.name_of("pick_place") is None and backends.for_task("pick_place") is None
