"""Share of generated contacts that land on the link the generator aimed at.

Records benchmark-like episodes (moderate model error, realistic sensors, 6 s, open loop) with the
``transient`` and ``quasi_static`` contact presets for each robot and seed, and prints per robot: the
contacts that took force, the share whose main body (largest share of the normal impulse) is the intended
link, with a 95 % Wilson interval, the share that loaded only the fixed base, and the share that is
unobservable (max |tau_ext| below 0.05 N m over the contact).

    python scripts/contact_aim.py                       # every catalogue robot, seeds 1..14
    python scripts/contact_aim.py --seeds 20 --robots panda keti7
"""

from __future__ import annotations

import argparse
import math
import time
from concurrent.futures import ProcessPoolExecutor

from bdob_gym.benchmark import episodes
from bdob_gym.benchmark.suites import CATALOGUE, Scenario, _task

UNOBSERVABLE_NM = 0.05
PRESETS = ("transient", "quasi_static")


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a share k / n."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def _episode(args: tuple[str, str, int]) -> list[tuple[str, str, bool, bool, bool]]:
    robot, contacts, seed = args
    scenario = Scenario(robot, _task(robot), "normal", "moderate", "realistic", contacts, 6.0, seed, seed)
    episode = episodes.run(scenario)
    return [
        (
            c.kind,
            c.link,
            c.link == c.intended_link,
            c.base_only,
            max(c.tau_ext_peak, default=0.0) < UNOBSERVABLE_NM,
        )
        for c in episode.contacts
    ]


def _line(name: str, rows: list) -> str:
    n = len(rows)
    on = sum(r[2] for r in rows)
    lo, hi = wilson(on, n)
    base = sum(r[3] for r in rows)
    hidden = sum(r[4] for r in rows)
    if n == 0:
        return f"{name:10s} {0:5d}"
    return (
        f"{name:10s} {n:5d}   {100 * on / n:5.1f} [{100 * lo:5.1f}, {100 * hi:5.1f}]"
        f"   {100 * base / n:5.1f}   {100 * hidden / n:5.1f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, default=14, help="episode seeds per robot and preset (1..N)")
    parser.add_argument("--robots", nargs="+", default=list(CATALOGUE), choices=CATALOGUE)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    jobs = [(r, c, s) for r in args.robots for c in PRESETS for s in range(1, args.seeds + 1)]
    start = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(_episode, jobs))
    per_robot: dict[str, list] = {r: [] for r in args.robots}
    for (robot, _, _), rows in zip(jobs, results, strict=True):
        per_robot[robot] += rows
    print(f"{'robot':10s} {'n':>5s}   {'on intended link, % [95 % CI]':29s} {'base':>5s}   {'unobs':>5s}")
    for robot, rows in per_robot.items():
        print(_line(robot, rows))
    pooled = [r for rows in per_robot.values() for r in rows]
    print(_line("pooled", pooled))
    for kind in sorted({r[0] for r in pooled}):
        print(_line(kind, [r for r in pooled if r[0] == kind]))
    print(f"({len(jobs)} episodes, {time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
