"""Simulated robot time per CPU second: one benchmark episode's recording against bare MuJoCo steps.

For keti7 and panda, side by side in one run: the time of `bdob_gym.benchmark.episodes.run` of one 4 s
quick-suite-like episode (fast and reference physics) against 4000 bare ``mj_step`` calls of the same
arm's scene at 1 ms with Euler and no controller, and their ratio; fastest of ``--repeat`` interleaved
repetitions. Beside fast physics, the same with its contact phase stepped in Python instead of compiled
(`bdob_gym.envs.stop_signal.StopSignalEnv.advance_contact` off). Also the cost of the closed loops of
three stop indices by `episodes.closed_loops` (the open loop plus one tail per branch) against three
`closed_loop`-like reruns from t = 0. ``--sensors``:
instead, the CPU time per simulated second of a 20 s collision-free episode with ``realistic`` and with
``faulty`` sensors, for every catalogue arm but planar2.

    python scripts/bench_throughput.py [--repeat 3] [--sensors]
"""

from __future__ import annotations

import argparse
import time

import mujoco

from bdob_gym.benchmark import episodes
from bdob_gym.benchmark.suites import Scenario, _task
from bdob_gym.robots import catalogue
from bdob_gym.robots.scene import build_scene


def bare_steps(robot: str, steps: int = 4000) -> float:
    scene = build_scene(catalogue.make(robot), timestep=1e-3, n_body_slots=1, integrator="Euler")
    model, data = scene.model, mujoco.MjData(scene.model)
    data.qpos[scene.qpos_adr] = catalogue.make(robot).home
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return time.perf_counter() - t0


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def contacts_stepped(scenario: Scenario) -> None:
    """`episodes.run` on fast physics with the contact phase stepped in Python."""
    env = episodes.make_env(scenario)
    env.contact_steps = lambda limit: 0
    episodes.run_env(env, scenario.seed, scenario.plant_seed)
    env.close()


def bench(robot: str, repeat: int) -> str:
    scenario = Scenario(robot, "paper_cycle", "normal", "paper", "realistic", "transient", 4.0, 0, 0)
    episodes.run(scenario, physics="fast")  # compile
    best = {"bare": float("inf"), "fast": float("inf"), "reference": float("inf"), "stepped": float("inf")}
    for _ in range(repeat):
        best["bare"] = min(best["bare"], bare_steps(robot))
        for physics in ("fast", "reference"):
            best[physics] = min(best[physics], timed(lambda p=physics: episodes.run(scenario, physics=p)))
        best["stepped"] = min(best["stepped"], timed(lambda: contacts_stepped(scenario)))
    stops = {"a": 800, "b": 1800, "c": 3000}
    branch = min(timed(lambda: episodes.closed_loops(scenario, stops)) for _ in range(repeat))
    rerun = min(
        timed(
            lambda: [
                episodes.run_env(episodes.make_env(scenario), 0, 0, stop_index=k) for k in stops.values()
            ]
        )
        for _ in range(repeat)
    )
    return (
        f"{robot}: bare mj_step x4000 (Euler 1 ms) {best['bare'] * 1e3:.1f} ms | episodes.run fast "
        f"{best['fast'] * 1e3:.0f} ms = {best['fast'] / best['bare']:.1f}x (contact phase stepped "
        f"{best['stepped'] * 1e3:.0f} ms = {best['stepped'] / best['bare']:.1f}x) | reference "
        f"{best['reference'] * 1e3:.0f} ms = {best['reference'] / best['bare']:.1f}x | 3 closed loops: "
        f"closed_loops {branch * 1e3:.0f} ms (open loop included; branches "
        f"{(branch - best['fast']) * 1e3:.0f} ms), reruns from t=0 {rerun * 1e3:.0f} ms"
    )


def sensor_cost(robot: str, repeat: int) -> str:
    """CPU ms per simulated second of a 20 s collision-free episode, per sensor preset (fastest of
    ``repeat``)."""
    parts = []
    for sensors in ("realistic", "faulty"):
        scenario = Scenario(robot, _task(robot), "normal", "moderate", sensors, "off", 20.0, 1, 1)
        episodes.run(scenario)  # compile, warm
        best = float("inf")
        for _ in range(repeat):
            t0 = time.process_time()
            episodes.run(scenario)
            best = min(best, time.process_time() - t0)
        parts.append(f"{sensors} {best / scenario.duration_s * 1e3:.0f} ms/sim-s")
    return f"{robot}: " + " | ".join(parts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--sensors", action="store_true", help="CPU per simulated second by sensor preset")
    args = parser.parse_args()
    if args.sensors:
        for robot in ("keti7", "panda", "iiwa", "ur5e", "kinova3", "jaco"):
            print(sensor_cost(robot, args.repeat), flush=True)
        return
    for robot in ("keti7", "panda"):
        print(bench(robot, args.repeat), flush=True)


if __name__ == "__main__":
    main()
