"""Module layering: the ground-truth types, matching and log scoring load without the simulation stack;
detectors, reactions, controller and nominal model never import the simulation; nothing inside imports
the old paths of moved modules."""

import ast
import subprocess
import sys
from pathlib import Path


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


ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "bdob_gym"
SHIMS = {
    "bdob_gym.plant",
    "bdob_gym.plant_kernels",
    "bdob_gym.fastpath",
    "bdob_gym.fastcontact",
    "bdob_gym.sensors",
    "bdob_gym.model_error",
    "bdob_gym.mjcompat",
    "bdob_gym.robots.check",
}
"""Old paths of moved modules, kept one release as re-exports (issue #28): nothing inside imports them."""


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> list[tuple[int, str]]:
    """Every module an ``import``/``from ... import`` anywhere in the file names (module level or inside
    functions): for ``from a import b`` both ``a`` and ``a.b`` (``b`` may be a submodule)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            found.append((node.lineno, node.module))
            found += [(node.lineno, f"{node.module}.{alias.name}") for alias in node.names]
    return found


def _within(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def test_no_module_inside_imports_a_moved_modules_old_path():
    roots = [PACKAGE, ROOT / "tests", ROOT / "scripts"]
    offenders = [
        f"{path.relative_to(ROOT)}:{line}: {name}"
        for root in roots
        for path in sorted(root.rglob("*.py"))
        if _module_name(path) not in SHIMS
        for line, name in _imports(path)
        if name in SHIMS
    ]
    assert not offenders, "imports of an old path (import the new one):\n" + "\n".join(offenders)


def test_the_old_paths_still_import_and_name_the_moved_objects():
    import importlib
    import pickle

    from bdob_gym.simulation.compiled.mj_nominal import MjNominal
    from bdob_gym.simulation.plant import Plant

    for name in SHIMS:
        assert importlib.import_module(name).__doc__.startswith("Moved to ")
    assert importlib.import_module("bdob_gym.plant").Plant is Plant
    assert importlib.import_module("bdob_gym.fastpath").MjNominal is MjNominal
    # a pickle written before the move names the old module: it still loads
    old = pickle.dumps(Plant, protocol=0).replace(b"bdob_gym.simulation.plant\n", b"bdob_gym.plant\n")
    assert old.startswith(b"cbdob_gym.plant\nPlant\n")
    assert pickle.loads(old) is Plant


LOWER = ("bdob_gym.detectors", "bdob_gym.reactions", "bdob_gym.control", "bdob_gym.nominal")
"""Below the simulated world: they never import `bdob_gym.simulation` (module level or in functions)."""
KNOWN = {"bdob_gym/detectors/monitor.py": {"bdob_gym.simulation", "bdob_gym.simulation.sensors"}}
"""The one upward import left (issue #28): `FaultMonitorParams.for_sensors` resolves a sensor preset name
through `bdob_gym.simulation.sensors`, inside the function. The sensor specs and presets are data that
belong below the simulation; when they move there, this entry goes (the test fails on a stale entry)."""


def test_detectors_reactions_control_and_nominal_never_import_the_simulation():
    files = []
    for name in LOWER:
        base = PACKAGE / name.split(".", 1)[1]
        files += sorted(base.rglob("*.py")) if base.is_dir() else [base.with_suffix(".py")]
    assert len(files) > 20
    offenders, known = [], set()
    for path in files:
        where = str(path.relative_to(ROOT))
        for line, name in _imports(path):
            if _within(name, "bdob_gym.simulation") or name in SHIMS or name == "bdob_gym.robot_check":
                if name in KNOWN.get(where, ()):
                    known.add((where, name))
                else:
                    offenders.append(f"{where}:{line}: {name}")
    assert not offenders, "imports upwards, of the simulation:\n" + "\n".join(offenders)
    assert known == {(w, n) for w, names in KNOWN.items() for n in names}, "stale KNOWN entries"
