"""Suite files from outside: every number bounded, the size of a grid and the memory of its episodes
estimated before anything is built, and files too large, too deep or not UTF-8 refused. Each is refused
at load in one line naming the file and the field, quickly and without allocating what it asks for."""

import json
import time
import tracemalloc

import pytest

from bdob_gym import robots, tasks  # noqa: F401
from bdob_gym.benchmark import suite_file, suites
from bdob_gym.cli import main
from bdob_gym.contacts import generator  # noqa: F401
from bdob_gym.simulation import model_error, sensors  # noqa: F401

# imported and built before the guards of `_refused` start, so that they time the loader alone
robots.make("planar2"), robots.make("keti7")

GRID = {
    "robots": ["planar2"],
    "tasks": ["hold"],
    "speeds": ["normal"],
    "model_errors": ["paper_sim"],
    "sensors": ["realistic"],
    "contacts": ["transient"],
    "duration_s": 2.0,
    "seeds": [1],
}


def _write(tmp_path, top: dict | None = None, suffix: str = ".json", **grid) -> object:
    """A JSON suite file of one grid: ``GRID`` with ``grid`` replaced, and the top-level fields ``top``."""
    path = tmp_path / f"suite{suffix}"
    path.write_text(json.dumps({"name": "x", **(top or {}), "grid": [{**GRID, **grid}]}))
    return path


def _refused(path, match: str, **kwargs) -> str:
    """The one-line error of loading ``path``; it must come within 5 s and 50 MiB of Python memory (the
    unbounded loader took 13 s and 3 GB on a billion repeats)."""
    tracemalloc.start()
    start = time.perf_counter()
    try:
        with pytest.raises(ValueError, match=match) as info:
            suite_file.load(path, **kwargs)
    finally:
        elapsed = time.perf_counter() - start
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    message = str(info.value)
    assert message.startswith(f"suite file {path}: ") and "\n" not in message
    assert elapsed < 5.0, f"refused after {elapsed:.1f} s"
    assert peak < 50 << 20, f"allocated {peak / 2**20:.0f} MiB before refusing"
    return message


# -- every number has bounds -----------------------------------------------------------------------------


def test_a_billion_repeats_is_refused_before_the_grid_is_expanded(tmp_path):
    path = _write(tmp_path, repeats=1_000_000_000)
    _refused(path, r"grid\[0\]\.repeats: must be an integer in \[1, 1000\]")


def test_a_grid_is_counted_not_expanded(tmp_path):
    # every field within its bounds, their product (400 x 1000 = 400 000 scenarios) above MAX_SCENARIOS
    path = _write(tmp_path, seeds=list(range(400)), repeats=1000)
    message = _refused(path, r"grid\[0\]\.repeats: the grid expands to 400000 scenarios")
    assert "MAX_SCENARIOS" in message and "seeds 400 x repeats 1000" in message
    # and the count is of all grids together
    body = {"name": "x", "grid": [{**GRID, "seeds": list(range(i * 20, i * 20 + 20)), "repeats": 1000}
                                  for i in range(6)]}  # fmt: skip
    path.write_text(json.dumps(body))
    _refused(path, r"grid\[5\]\.repeats: the grids expand to 120000 scenarios")


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("duration_s", 1e9, r"grid\[0\]\.duration_s: must be a positive number of seconds in \[0.05, 600\]"),
        ("duration_s", 1e4, r"grid\[0\]\.duration_s: must be a positive number of seconds in \[0.05, 600\]"),
        ("duration_s", 1e-9, r"grid\[0\]\.duration_s: must be a positive number of seconds in \[0.05, 600\]"),
        ("seeds", [2**64], r"grid\[0\]\.seeds\[0\]: must be an integer in \[0, 2\*\*63 - 1\]"),
        ("seeds", list(range(10_001)), r"grid\[0\]\.seeds: lists 10001 values; at most 10000"),
        ("repeats", 1001, r"grid\[0\]\.repeats: must be an integer in \[1, 1000\]"),
    ],
)
def test_grid_numbers_out_of_bounds_are_refused_at_load(tmp_path, field, value, match):
    _refused(_write(tmp_path, **{field: value}), match)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("calibration_episodes", 1_000_000_000, r"calibration_episodes: must be an integer in \[1, 100\]"),
        ("calibration_s", 1e9, r"calibration_s: must be a positive number of seconds in \[0.05, 600\]"),
        ("calibration_s", 1e-9, r"calibration_s: must be a positive number of seconds in \[0.05, 600\]"),
    ],
)
def test_calibration_numbers_out_of_bounds_are_refused_at_load(tmp_path, field, value, match):
    _refused(_write(tmp_path, {field: value}), match)
    # and in a template file, which overrides the template's calibration
    path = tmp_path / "template.toml"
    path.write_text(f'template = "smoke"\nrobot = "planar2"\n{field} = {value!r}\n')
    _refused(path, match)


def test_the_bounds_themselves_are_accepted(tmp_path):
    path = _write(
        tmp_path, {"calibration_episodes": 100, "calibration_s": 0.05}, duration_s=600, repeats=1000
    )
    suite = suite_file.load(path)
    assert len(suite.tests) == 1000 and (suite.calibration_episodes, suite.calibration_s) == (100, 0.05)
    path = _write(tmp_path, {"calibration_s": 600}, duration_s=0.05, seeds=[0, 2**63 - 1])
    suite = suite_file.load(path)
    assert {s.duration_s for s in suite.tests} == {0.05} and suite.calibration_s == 600


# -- the memory a run needs ------------------------------------------------------------------------------


def test_the_memory_of_an_episode_with_workers_is_estimated_at_load(tmp_path):
    # 600 s of keti7 (7 joints) is about 1.3 GB of recorded samples and model terms: one worker is fine,
    # eight hold eight such episodes at once
    path = _write(tmp_path, robots=["keti7"], tasks=["paper_cycle"], model_errors=["paper"], duration_s=600)
    suite_file.load(path)
    message = _refused(path, r"grid\[0\]\.duration_s: an episode of 600 s on a 7-joint arm", workers=8)
    assert "x 8 workers" in message and "above the limit of 4 GiB (MAX_MEMORY_BYTES)" in message
    one = suite_file.episode_bytes(7, 600)
    assert 8 * one > suite_file.MAX_MEMORY_BYTES > one


def test_the_memory_of_a_template_on_an_arm_is_estimated_at_load(tmp_path):
    # standard-v1's 135 s collision-free episodes on keti7: about 0.3 GB each, 16 workers hold 4.9 GB
    path = tmp_path / "template.toml"
    path.write_text('template = "standard-v1"\nrobot = "keti7"\n')
    suite_file.load(path, workers=8)
    message = _refused(path, r"robot: the template's episodes of 135 s on a 7-joint arm need", workers=16)
    assert "x 16 workers" in message


def test_the_memory_of_calibration_is_estimated_at_load(tmp_path):
    # a physical robot's calibration episodes are held at once: 100 x 600 s on keti7 is about 130 GB
    top = {"calibration_episodes": 100, "calibration_s": 600}
    path = _write(tmp_path, top, robots=["keti7"], tasks=["paper_cycle"], model_errors=["paper"])
    message = _refused(path, r"calibration_s: calibration_episodes \(100\) x calibration_s \(600 s\)")
    assert "7-joint arm" in message and "above the limit of 4 GiB" in message


def test_the_calibration_episodes_of_all_physical_robots_are_counted(tmp_path):
    # 2000 physical robots x 100 calibration episodes each: 200 000 episodes to build and run
    path = _write(tmp_path, {"calibration_episodes": 100, "calibration_s": 0.05}, seeds=list(range(2000)))
    _refused(path, r"calibration_episodes: 2000 physical robots x 100 calibration episodes = 200000")


def test_the_cli_prints_a_refused_suite_in_one_line(tmp_path, capsys):
    path = tmp_path / "suite.toml"
    path.write_text(
        'name = "x"\n[[grid]]\nrobots = ["planar2"]\ntasks = ["hold"]\nspeeds = ["normal"]\n'
        'model_errors = ["paper_sim"]\nsensors = ["realistic"]\ncontacts = ["transient"]\n'
        "duration_s = 2.0\nseeds = [1]\nrepeats = 1000000000\n"
    )
    start = time.perf_counter()
    assert main(["bench", "--suite", str(path), "--out", str(tmp_path / "run"), "--quiet"]) == 2
    assert time.perf_counter() - start < 5.0
    err = capsys.readouterr().err
    assert err.startswith(f"bdob-gym: error: suite file {path}: grid[0].repeats: ") and err.count("\n") == 1


# -- the file itself -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("suffix", "text"),
    [
        (".json", "[" * 100_000 + "]" * 100_000),  # the parser's recursion
        (".json", json.dumps({"name": "x", "grid": [{**GRID, "robots": [[[[[[[[["planar2"]]]]]]]]]}]})),
        (".toml", "a = " + "[" * 100_000 + "]" * 100_000),
        (".toml", "a = " + "{b = " * 20_000 + "1" + "}" * 20_000),
        (".toml", "a" + ".a" * 20_000 + " = 1\n"),  # dotted keys: the parser's time grows as their square
        (".toml", "[a" + ".a" * 20_000 + "]\nb = 1\n"),
        (".toml", 'x = [{"a"' + '."a"' * 20_000 + " = 1}]\n"),
    ],
)
def test_deep_nesting_is_refused_naming_the_file(tmp_path, suffix, text):
    path = tmp_path / f"deep{suffix}"
    path.write_text(text)
    _refused(path, r"nested deeper than 8 levels \(MAX_DEPTH\)")


def test_a_file_that_is_not_utf8_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes('name = "café"\n'.encode("latin-1"))
    _refused(path, r"not UTF-8 text: byte 0xe9 at offset 11")


def test_a_file_above_the_size_cap_is_refused_without_reading_it_all(tmp_path):
    path = _write(tmp_path, {"description": "x" * (4 << 20)})
    _refused(path, r"larger than 256 KiB \(MAX_FILE_BYTES\)")


def test_any_parser_error_names_the_file(tmp_path):
    # Python's int() refuses 5000 digits with a plain ValueError, not a JSONDecodeError
    path = tmp_path / "digits.json"
    path.write_text('{"name": "x", "calibration_episodes": ' + "9" * 5000 + "}")
    _refused(path, r"not valid JSON")


def test_the_limits_are_documented_constants():
    assert suite_file.DURATION_S == (0.05, 600.0) and suite_file.CALIBRATION_S == (0.05, 600.0)
    assert suite_file.MAX_MEMORY_BYTES == 4 << 30
    for name in ("DURATION_S", "CALIBRATION_S", "CALIBRATION_EPISODES", "REPEATS", "SEED", "MAX_LIST",
                 "MAX_SCENARIOS", "MAX_MEMORY_BYTES", "MAX_FILE_BYTES", "MAX_DEPTH"):  # fmt: skip
        assert f"``{name}``" in suite_file.__doc__, name
    # the shipped suites keep within them
    for name in suites.names():
        suite = suites.make(name)
        assert len(suite.tests) <= suite_file.MAX_SCENARIOS
        low, high = suite_file.DURATION_S
        assert all(low <= s.duration_s <= high for s in suite.tests)
        assert suite_file.CALIBRATION_S[0] <= suite.calibration_s <= suite_file.CALIBRATION_S[1]


# -- small ones: a suite's name, one arm named twice ---------------------------------------------------
@pytest.mark.parametrize("name", ["two\nlines", "a|b", "", "x" * 101, "tick`"])
def test_a_suite_name_that_would_break_the_leaderboard_is_refused(name):
    from dataclasses import replace

    from bdob_gym import benchmark

    with pytest.raises(ValueError, match="suite name must be 1-100 printable characters"):
        replace(benchmark.make("smoke"), name=name)


def test_one_arm_named_twice_is_refused():
    from dataclasses import replace

    from bdob_gym import benchmark, robots

    suite = benchmark.make("smoke", robot="planar2")
    by_file = str(robots.resolve("planar2").mjcf_path)
    twice = suite.tests + tuple(replace(s, robot=by_file) for s in suite.tests)
    with pytest.raises(ValueError, match="names one arm twice: .*planar2"):
        replace(suite, tests=twice)


def test_bench_workers_enter_the_memory_estimate(tmp_path, capsys):
    """The command's --workers is the count the estimate uses: a file that fits one worker is refused at 8."""
    from bdob_gym.cli import main

    path = _write(tmp_path, robots=["keti7"], tasks=["paper_cycle"], model_errors=["paper"], duration_s=600)
    assert (
        main(["bench", "--suite", str(path), "--workers", "8", "--out", str(tmp_path / "o"), "--quiet"]) == 2
    )
    assert "x 8 workers" in capsys.readouterr().err
