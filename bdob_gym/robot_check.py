"""`check_robot`: whether an arm is ready to be benchmarked, in small checks that compose (as Gymnasium's
``check_env`` does for an environment).

    >>> from bdob_gym.robot_check import check_robot
    >>> report = check_robot("path/to/arm.xml")
    >>> print(report)                   # one line per check
    >>> report.passed, report["rob_residual"].value

Checks, in order (a check whose input could not be built is skipped):

- ``load``: the robot resolves (catalogue name, registered name or MJCF path) and its file loads (a file
  with physics the nominal model cannot see, or whose dynamics disagree with Pinocchio's at a few states,
  is refused here: `bdob_gym.robots.unmodelled`);
- ``actuators``: every joint is driven by exactly one torque motor with a usable gear and torque limit
  (`bdob_gym.robots.actuators`), and the robot's torque limits are within what the motors can apply;
- ``nominal``: Pinocchio reads the same joints from the file (the nominal model can be built);
- ``actuation``: a commanded torque reaches MuJoCo's joints unchanged (``qfrc_actuator = tau``);
- ``inverse_dynamics``, ``mass_matrix``, ``gravity``: Pinocchio against MuJoCo at random states, with the
  robot's armature, damping and friction (the exact model: only the stated model error may separate them);
- ``limits``: position limits, home pose, speed limits, and gravity at home within the torque limits;
- ``tracking``, ``rob_residual``: a short pick-and-place motion on the exact model with ideal sensors:
  the computed-torque controller tracks, and the momentum observer (ROB) reads no external torque.

`CheckReport` and `CheckResult` (`bdob_gym.check_report`) are shared with
`bdob_gym.detectors.check_detector`. It runs a simulation, so it stands above `bdob_gym.simulation`
(it was ``bdob_gym.robot_check``, which imported upwards).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from bdob_gym.check_report import CheckReport, CheckResult, Status, one_line
from bdob_gym.robots.robot import Robot
from bdob_gym.robots.unmodelled import COMPARISONS, INVERSE_DYNAMICS_TOL, differences, random_states

TRACKING_TOL_RAD = math.radians(1.0)
"""Largest tracking error of the exact-model motion, rad."""
RESIDUAL_SHARE = 1e-4
"""Largest ROB residual on the exact-model motion, as a share of the largest torque limit (at least
1e-4 N m). The catalogue arms read 1e-8 to 1e-6 of it; a large Coulomb friction reads more (its smooth
zone is sampled at 1 kHz: about 1e-5 for a Puma 560's); a model that differs from the plant, or an arm
the torque never reaches, reads 1e-2 and more."""


def _span(values: np.ndarray) -> str:
    low, high = float(np.min(values)), float(np.max(values))
    return f"{low:g}" if low == high else f"{low:g}-{high:g}"


def _worst(errors: Sequence[float], scales: Sequence[float]) -> tuple[float, float]:
    """The largest error and its bound ``INVERSE_DYNAMICS_TOL * (1 + largest value)``."""
    return float(max(errors)), INVERSE_DYNAMICS_TOL * (1.0 + float(max(scales)))


def _compare(name: str, what: str, unit: str, errors: list[float], scales: list[float]) -> CheckResult:
    worst, limit = _worst(errors, scales)
    status: Status = "pass" if worst <= limit else "fail"
    return CheckResult(
        name,
        status,
        f"{what}: max |Pinocchio - MuJoCo| = {worst:.2g} {unit} over {len(errors)} states "
        f"(limit {limit:.2g})",
        worst,
        limit,
    )


def _actuators(robot: Robot) -> CheckResult:
    import mujoco

    from bdob_gym.robots.actuators import joint_motors

    model = mujoco.MjModel.from_xml_path(str(robot.mjcf_path))
    joints = []
    for name in robot.joint_names:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            return CheckResult("actuators", "fail", f"joint {name!r} is not in {robot.mjcf_path}")
        joints.append(j)
    motors = joint_motors(model, joints, robot.mjcf_path)
    for m, tau_max in zip(motors, robot.tau_max, strict=True):
        if tau_max > m.tau_max * (1 + 1e-12):
            return CheckResult(
                "actuators",
                "fail",
                f"joint {m.joint!r}: the robot's torque limit {tau_max:g} N m exceeds its motor's "
                f"{m.tau_max:g} N m (MuJoCo would apply less than the torque sensor reports)",
            )
    unnamed = sum(not m.name for m in motors)
    geared = [m.joint for m in motors if not m.canonical]
    notes = [f"{unnamed} unnamed"] if unnamed else []
    notes += [f"gear != 1 on {', '.join(geared)} (scaled to N m in the scene)"] if geared else []
    return CheckResult(
        "actuators",
        "pass",
        f"one torque motor per joint ({len(motors)}{'; ' + '; '.join(notes) if notes else ''}); "
        f"torque limits {_span(robot.tau_max)} N m",
    )


def _actuation(plant) -> CheckResult:
    import mujoco

    robot, scene = plant.robot, plant.scene
    rng = np.random.default_rng(7)
    tau = rng.uniform(-0.9, 0.9, robot.dof) * robot.tau_max
    plant.reset(robot.home)
    plant.data.ctrl[scene.actuator_ids] = tau
    mujoco.mj_forward(plant.model, plant.data)
    error = float(np.max(np.abs(plant.data.qfrc_actuator[scene.dof_adr] - tau)))
    limit = 1e-9 * (1.0 + float(np.max(robot.tau_max)))
    plant.data.ctrl[:] = 0.0
    if error > limit:
        worst = int(np.argmax(np.abs(plant.data.qfrc_actuator[scene.dof_adr] - tau)))
        return CheckResult(
            "actuation",
            "fail",
            f"joint {robot.joint_names[worst]!r}: a command of {tau[worst]:.3g} N m reaches MuJoCo as "
            f"{plant.data.qfrc_actuator[scene.dof_adr][worst]:.3g} N m",
            error,
            limit,
        )
    return CheckResult(
        "actuation", "pass", f"commanded torques reach the joints (max error {error:.2g} N m)", error, limit
    )


def _dynamics(plant, nominal, states: int, seed: int) -> list[CheckResult]:
    """The comparisons of `bdob_gym.robots.unmodelled.differences`, the ones a file passes at load, at
    ``states`` states."""
    found = differences(plant, nominal, states, seed)
    named = {
        "tau": ("inverse_dynamics", "tau = M q'' + C q' + G + friction"),
        "M": ("mass_matrix", "M(q), armature included"),
        "G": ("gravity", "G(q)"),
    }
    return [
        _compare(name, what, COMPARISONS[key][1], found[key][0].max(axis=1).tolist(), found[key][1].tolist())
        for key, (name, what) in named.items()
    ]


def _limits(robot: Robot, nominal, states: int, seed: int) -> CheckResult:
    unlimited = [
        n
        for n, lo, hi in zip(robot.joint_names, robot.q_min, robot.q_max, strict=True)
        if hi - lo >= 4 * np.pi - 1e-9
    ]
    G_home = nominal.terms(robot.home, np.zeros(robot.dof)).G
    ratio_home = np.abs(G_home) / robot.tau_max
    worst = 0.0
    for q, _, _ in random_states(robot, np.random.default_rng(seed + 1), states):
        worst = max(worst, float(np.max(np.abs(nominal.terms(q, np.zeros(robot.dof)).G) / robot.tau_max)))
    notes = [f"unlimited joints (+-2 pi assumed): {', '.join(unlimited)}"] if unlimited else []
    notes.append(f"speed limits {_span(robot.dq_max)} rad/s")
    notes.append(f"gravity needs up to {100 * worst:.0f} % of a torque limit over {states} random poses")
    if np.any(ratio_home > 1):
        j = int(np.argmax(ratio_home))
        return CheckResult(
            "limits",
            "fail",
            f"joint {robot.joint_names[j]!r}: gravity at home needs {abs(G_home[j]):.3g} N m, beyond its "
            f"torque limit {robot.tau_max[j]:g} N m: the arm cannot hold its home pose",
            float(np.max(ratio_home)),
            1.0,
        )
    return CheckResult(
        "limits",
        "pass",
        f"home inside the limits, gravity at home {100 * float(np.max(ratio_home)):.0f} % of the torque "
        f"limits; {'; '.join(notes)}",
        float(np.max(ratio_home)),
        1.0,
    )


def _motion(robot: Robot, motion_s: float, seed: int) -> list[CheckResult]:
    from bdob_gym import tasks
    from bdob_gym.detectors.base import Recording
    from bdob_gym.detectors.rob import ROB
    from bdob_gym.simulation import ArmSimulation

    trajectory = tasks.pick_place(robot, np.random.default_rng(seed), "normal")
    sim = ArmSimulation(robot, model_error="exact", sensors="ideal", trajectory=trajectory, n_body_slots=0)
    steps = max(2, round(motion_s / sim.control_dt))
    rows = {k: np.zeros((steps + 1, robot.dof)) for k in ("q", "dq", "tau", "tau_cmd", "q_ref")}
    t = np.zeros(steps + 1)
    sample = sim.reset(seed)
    for k in range(steps + 1):
        if k:
            sample = sim.step()
        s = sample.signals
        t[k] = s.t
        rows["q"][k], rows["dq"][k], rows["tau"][k], rows["tau_cmd"][k] = s.q, s.dq, s.tau, s.tau_cmd
        rows["q_ref"][k] = trajectory.sample(s.t)[0]
    track = np.abs(rows["q"] - rows["q_ref"])
    error = float(np.max(track))
    saturated = np.any(np.abs(rows["tau_cmd"]) >= robot.tau_max * (1 - 1e-9), axis=0)
    j = int(np.argmax(np.max(track, axis=0)))
    sat = f"; commanded torque saturates on {', '.join(np.array(robot.joint_names)[saturated])}"
    tracking = CheckResult(
        "tracking",
        "pass" if error <= TRACKING_TOL_RAD else "fail",
        f"max |q_ref - q| = {math.degrees(error):.2g} deg (joint {robot.joint_names[j]!r}) over "
        f"{steps * sim.control_dt:g} s of pick-and-place, exact model{sat if saturated.any() else ''}",
        error,
        TRACKING_TOL_RAD,
    )
    rec = Recording(t=t, q=rows["q"], dq=rows["dq"], tau=rows["tau"], tau_cmd=rows["tau_cmd"])
    residual = np.abs(ROB(robot, nominal=sim.nominal).evaluate(rec).signal)
    worst = float(np.max(residual))
    limit = max(1e-4, RESIDUAL_SHARE * float(np.max(robot.tau_max)))
    j = int(np.argmax(np.max(residual, axis=0)))
    rob = CheckResult(
        "rob_residual",
        "pass" if worst <= limit else "fail",
        f"exact-model momentum observer reads max |r| = {worst:.2g} N m (joint {robot.joint_names[j]!r}; "
        f"limit {limit:.2g})",
        worst,
        limit,
    )
    return [tracking, rob]


CHECKS = (
    "load",
    "actuators",
    "nominal",
    "actuation",
    "inverse_dynamics",
    "mass_matrix",
    "gravity",
    "limits",
    "tracking",
    "rob_residual",
)


def check_robot(
    robot: str | Path | Robot, *, states: int = 20, seed: int = 0, motion_s: float = 1.0
) -> CheckReport:
    """Check that ``robot`` (a `Robot`, a robot name or the path of an MJCF file) can be benchmarked.

    Args:
        robot: what to check.
        states: random states for the dynamics comparisons.
        seed: seed of the states and of the motion.
        motion_s: length of the exact-model motion, s.

    Returns the report (one `CheckResult` per name in `CHECKS`); never raises on a bad robot, only on bad
    arguments (ValueError naming the argument)."""
    if not isinstance(states, int) or isinstance(states, bool) or states < 1:
        raise ValueError(f"states must be a positive integer, got {states!r}")
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    if not (isinstance(motion_s, (int, float)) and math.isfinite(motion_s) and motion_s > 0):
        raise ValueError(f"motion_s must be a positive number of seconds, got {motion_s!r}")
    from bdob_gym.nominal import NominalModel
    from bdob_gym.robots.registry import resolve
    from bdob_gym.robots.scene import build_scene
    from bdob_gym.simulation.plant import Plant

    subject = str(robot.name if isinstance(robot, Robot) else robot)
    results: list[CheckResult] = []

    def run(name: str, check: Callable[[], CheckResult | list[CheckResult]]) -> bool:
        """Run one check (a check that raises fails with the reason); whether it passed."""
        try:
            out = check()
        except Exception as exc:  # whatever breaks a check is its failure, in one line
            out = CheckResult(name, "fail", one_line(exc))
        out = [out] if isinstance(out, CheckResult) else out
        results.extend(out)
        return all(c.status != "fail" for c in out)

    built: dict = {}

    def load() -> CheckResult:
        built["robot"] = r = resolve(robot)
        return CheckResult("load", "pass", f"{r.name!r}: {r.dof} joints from {r.mjcf_path}")

    def nominal() -> CheckResult:
        built["nominal"] = NominalModel(built["robot"])
        return CheckResult("nominal", "pass", f"Pinocchio reads the {built['robot'].dof} joints in order")

    def actuation() -> CheckResult:
        built["plant"] = Plant(build_scene(built["robot"], n_body_slots=0))
        return _actuation(built["plant"])

    if run("load", load) and run("actuators", lambda: _actuators(built["robot"])):
        r = built["robot"]
        if run("nominal", nominal):
            if run("actuation", actuation):
                run("inverse_dynamics", lambda: _dynamics(built["plant"], built["nominal"], states, seed))
                run("tracking", lambda: _motion(r, motion_s, seed))
            run("limits", lambda: _limits(r, built["nominal"], states, seed))
    done = {c.name for c in results}
    failed = ", ".join(c.name for c in results if c.status == "fail")
    results += [CheckResult(name, "skip", f"not run: {failed} failed") for name in CHECKS if name not in done]
    order = {name: i for i, name in enumerate(CHECKS)}
    results.sort(key=lambda c: order[c.name])
    return CheckReport(subject=subject, checks=tuple(results))


# -- command line ---------------------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The arguments of ``bdob-gym check-robot``."""
    parser.add_argument("robot", help="MJCF file of the arm, or a catalogue or registered robot name")
    parser.add_argument("--states", type=int, default=20, help="random states per dynamics check")
    parser.add_argument("--seed", type=int, default=0, help="seed of the states and the motion")
    parser.add_argument("--motion-s", type=float, default=1.0, help="length of the exact-model motion, s")
    parser.add_argument("--json", metavar="PATH", help="also write the report as JSON here")


def run(args: argparse.Namespace) -> int:
    """Run ``bdob-gym check-robot`` on parsed ``args``: print the report; 0 when it passed, 1 when a
    check failed. Bad arguments raise ValueError (one line, naming the argument)."""
    report = check_robot(args.robot, states=args.states, seed=args.seed, motion_s=args.motion_s)
    print(report)
    if args.json:
        Path(args.json).write_text(json.dumps(report.to_dict(), indent=1))
    return 0 if report.passed else 1


def main(argv: list[str] | None = None) -> int:
    """``python -m bdob_gym.robot_check ROBOT``: `run` with its own parser; 2 on bad arguments."""
    parser = argparse.ArgumentParser(
        prog="bdob-gym check-robot",
        description="Check that an arm can be benchmarked: actuators, limits, Pinocchio against MuJoCo, "
        "and the exact-model momentum observer on a short motion.",
    )
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except (ValueError, OSError) as exc:
        print(f"bdob-gym: error: {one_line(exc)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
