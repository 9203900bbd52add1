"""Benchmark suites on a user's arm: templates applied to a robot, suite files, scenarios that name a
robot by path, and one small run end to end."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from bdob_gym import benchmark, robots
from bdob_gym.benchmark import episodes, suites
from bdob_gym.benchmark.suites import Scenario

PUMA = Path(__file__).resolve().parents[1] / "docs" / "examples" / "puma560.xml"


def test_named_suites_are_their_templates_on_their_robots():
    for name, template in suites.TEMPLATES.items():
        assert suites.make(name) == template.suite()
    quick = suites.make("quick")
    keti7 = suites.make("quick", robot="KETI7")
    assert keti7.name == "quick@keti7" and keti7.version == quick.version
    # the template on a catalogue arm is that arm's part of the named suite, same seeds
    assert keti7.tests == tuple(s for s in quick.tests if s.robot == "keti7")
    assert keti7.calibration() == {k: v for k, v in quick.calibration().items() if k.startswith("keti7|")}


def test_a_suite_on_an_mjcf_file(tmp_path):
    suite = suites.make("quick", robot=str(PUMA))
    assert suite.name == "quick@puma560" and "on puma560" in suite.description
    assert {s.robot for s in suite.tests} == {str(PUMA)}
    assert {s.task for s in suite.tests} == {"pick_place"} and {s.model_error for s in suite.tests} == {
        "paper"
    }
    assert len(suite.tests) == len(suites.make("quick", robot="keti7").tests)
    # seeded by the robot's name: the same episodes wherever the file lies and however the path is written
    elsewhere = tmp_path / "arms" / "puma560.xml"
    elsewhere.parent.mkdir()
    shutil.copy(PUMA, elsewhere)
    moved = suites.for_robot("quick", elsewhere)
    assert [(s.seed, s.plant_seed) for s in moved.tests] == [(s.seed, s.plant_seed) for s in suite.tests]
    assert {s.robot for s in moved.tests} == {str(elsewhere)}
    # and not the episodes of another arm
    assert not {s.seed for s in suite.tests} & {s.seed for s in suites.make("quick", robot="keti7").tests}


def test_a_registered_robot_in_a_suite():
    robots.register("Puma", PUMA)
    try:
        suite = suites.make("smoke", robot="puma")
        assert suite.name == "smoke@Puma" and {s.robot for s in suite.tests} == {"Puma"}
        robot, nominal = episodes.robot_and_nominal(suite.tests[0])
        assert robot.name == "puma560" and nominal.dof == 6
    finally:
        robots.unregister("Puma")


def test_scenarios_spell_catalogue_robots_one_way():
    a = Scenario("IIWA", "pick_place", "normal", "exact", "ideal", "off", 1.0, 1, 1)
    b = Scenario("iiwa", "pick_place", "normal", "exact", "ideal", "off", 1.0, 1, 1)
    assert a.robot == "iiwa" and a == b and a.key == b.key
    with pytest.raises(ValueError, match="scenario robot must be a robot name or an MJCF path"):
        Scenario("", "hold", "normal", "exact", "ideal", "off", 1.0, 1, 1)


@pytest.mark.parametrize(
    ("name", "robot", "message"),
    [
        ("paper", "keti7", "suite 'paper' cannot be applied to another robot; suites that can: quick"),
        ("quick2", "keti7", "unknown suite 'quick2'"),
        ("quick", "nowhere/arm.xml", "no such MJCF file"),
        ("quick", "r2d2", "unknown robot name 'r2d2'"),
        ("quick", robots.make("keti7"), "robot must be a robot name or the path of an MJCF file"),
        ("my_suite.toml", "keti7", "names its own robots"),
    ],
)
def test_bad_suite_and_robot_choices_name_them(name, robot, message):
    with pytest.raises(ValueError, match=message):
        suites.make(name, robot=robot)


def test_unknown_suite_names_mention_suite_files():
    with pytest.raises(ValueError, match=r"unknown suite 'nope'; known suites: quick.*\.toml or \.json"):
        suites.make("nope")


# -- suite files -----------------------------------------------------------------------------------------


def test_a_toml_template_file_with_a_path_relative_to_it(tmp_path):
    (tmp_path / "arms").mkdir()
    shutil.copy(PUMA, tmp_path / "arms" / "puma560.xml")
    path = tmp_path / "suite.toml"
    path.write_text('template = "smoke"\nrobot = "arms/puma560.xml"\nversion = "7"\ncalibration_s = 4.0\n')
    suite = suites.load(path)
    expected = suites.for_robot("smoke", tmp_path / "arms" / "puma560.xml")
    assert suite.tests == expected.tests and suite.name == "smoke@puma560"
    assert (suite.version, suite.calibration_s, suite.calibration_episodes) == ("7", 4.0, 1)
    assert benchmark.make(str(path)) == suite


def test_a_json_grid_file(tmp_path):
    path = tmp_path / "grid.json"
    grid = {
        "robots": ["IIWA", str(PUMA)],
        "tasks": ["pick_place"],
        "speeds": ["normal"],
        "model_errors": ["exact", "paper"],
        "sensors": ["realistic"],
        "contacts": ["transient", "off"],
        "duration_s": 3,
        "seeds": [1, 2],
    }
    path.write_text(json.dumps({"name": "mine", "closed_loop": "quasi_static", "grid": [grid]}))
    suite = suites.make(path)
    assert (suite.name, suite.version, suite.closed_loop) == ("mine", "1", "quasi_static")
    assert len(suite.tests) == 2 * 2 * 2 * 2
    assert {s.robot for s in suite.tests} == {"iiwa", str(PUMA)}
    assert {s.duration_s for s in suite.tests} == {3.0} and {s.split for s in suite.tests} == {"test"}
    # the file's puma episodes are the template's way of seeding it: by the robot's name
    puma = [s for s in suite.tests if s.robot == str(PUMA)]
    assert puma == suites._grid(
        [str(PUMA)], ["pick_place"], ["normal"], ["exact", "paper"], ["realistic"], ["transient", "off"], 3.0,
        [1, 2], seed_names={str(PUMA): "puma560"},
    )  # fmt: skip


GRID = (
    '[[grid]]\nrobots = ["keti7"]\ntasks = ["paper_cycle"]\nspeeds = ["normal"]\nmodel_errors = ["paper"]\n'
    'sensors = ["realistic"]\ncontacts = ["transient"]\nduration_s = 2.0\nseeds = [1]\n'
)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            'name = "x"\n' + GRID.replace('"paper"]', '"papr"]'),
            r"grid\[0\]\.model_errors\[0\]: unknown value 'papr'",
        ),
        (
            'name = "x"\n' + GRID.replace("duration_s = 2.0", "duration_s = -1"),
            r"grid\[0\]\.duration_s: must be a posi",
        ),
        (
            'name = "x"\n' + GRID.replace("seeds = [1]", "seeds = [1, 1]"),
            r"grid\[0\]\.seeds: lists a value twice",
        ),
        (
            'name = "x"\n' + GRID.replace('robots = ["keti7"]', 'robots = ["no.xml"]'),
            r"grid\[0\]\.robots\[0\]: robot",
        ),
        ('name = "x"\n' + GRID + "colour = 3\n", r"grid\[0\]\.colour: unknown field"),
        ('name = "x"\n' + GRID.replace('tasks = ["paper_cycle"]\n', ""), r"grid\[0\]\.tasks: missing"),
        (GRID, "name: missing"),
        ('name = "x"\nsplit = "test"\n' + GRID, "split: unknown field"),
        ('name = "x"\n', "give either template .* or grid"),
        ('template = "quick"\nrobot = "keti7"\n' + GRID, "give either template .* or grid, not both"),
        ('template = "paper"\nrobot = "keti7"\n', "template: unknown value 'paper'; known: quick"),
        ('template = "quick"\n', "robot: missing"),
        (
            'template = "quick"\nrobot = "keti7"\ncalibration_episodes = 0\n',
            "calibration_episodes: must be an int",
        ),
        ('name = "x"\nclosed_loop = "some"\n' + GRID, "closed_loop: unknown value 'some'"),
        ('name = "x"\n' + GRID + GRID, "holds the same scenario twice"),
        ("name = [", "not valid TOML"),
    ],
)
def test_a_bad_suite_file_is_refused_in_one_line_naming_the_field(tmp_path, text, message):
    path = tmp_path / "suite.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        suites.load(path)
    assert str(info.value).startswith(f"suite file {path}: ") and "\n" not in str(info.value)


def test_suite_file_paths_and_kinds(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        suites.load(tmp_path / "missing.toml")
    (tmp_path / "s.yaml").write_text("")
    with pytest.raises(ValueError, match="must end in .toml or .json"):
        suites.load(tmp_path / "s.yaml")
    (tmp_path / "s.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="must hold a table of fields"):
        suites.load(tmp_path / "s.json")
    bad_arm = tmp_path / "arm.xml"
    bad_arm.write_text(PUMA.read_text().replace('<motor joint="j6" ctrlrange="-21.3 21.3"/>', ""))
    (tmp_path / "t.toml").write_text('template = "quick"\nrobot = "arm.xml"\n')
    with pytest.raises(ValueError, match="robot: .*joint 'j6' needs exactly one torque actuator"):
        suites.load(tmp_path / "t.toml")


# -- running it ------------------------------------------------------------------------------------------


def test_an_episode_on_an_mjcf_arm():
    scenario = Scenario(str(PUMA), "pick_place", "normal", "moderate", "realistic", "transient", 1.5, 3, 3)
    robot, nominal = episodes.robot_and_nominal(scenario)
    assert robot is robots.make(str(PUMA)) and nominal.robot is robot
    episode = episodes.run(scenario)
    assert episode.recording.q.shape == (1501, 6) and np.all(np.isfinite(episode.recording.tau))
    assert episode.contacts and max(c.peak_force for c in episode.contacts) > 1.0  # the arm was touched
    # the torque reached the arm: it followed its task (an unpowered arm falls by far more)
    assert np.max(np.abs(episode.recording.q[0] - robot.home)) < 1e-2


def test_a_suite_runs_on_an_mjcf_arm(tmp_path):
    suite = suites.make("smoke", robot=str(PUMA))
    benchmark.run(suite, ["rob"], tmp_path / "run", progress=False)
    rows = [json.loads(line) for line in (tmp_path / "run" / "episodes.jsonl").read_text().splitlines()]
    assert len(rows) == len(suite.tests) and all(r["status"] == "ok" and r["calibrated"] for r in rows)
    assert {r["scenario"]["robot"] for r in rows} == {str(PUMA)}
    assert sum(len(r["collisions"]) for r in rows) > 0
    saved = json.loads((tmp_path / "run" / "suite.json").read_text())
    assert (saved["suite"], saved["version"]) == ("smoke@puma560", "2")
