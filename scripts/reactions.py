"""The force a person feels after the stop, per stop reaction, on scripted clamps and pushes.

Each episode: a StopSignalEnv (``moderate`` model error, ``realistic`` sensors, fast physics) with one
quasi-static contact of a fixed kind (``clamp`` or ``push``) at 0.5 s; the arm is stopped ``--delay-ms``
after the contact's first force (a detection delay), and a ROB detector (uncalibrated: it never stops
the arm itself) supplies the external-torque estimate that ``reflex`` and ``retreat`` follow. The same
seeds run for every reaction and for no stop.

Per robot, contact kind and reaction: the median (over seeds) of the contact force 0.5 s after the stop
and of the peak force after the stop, in N.

    python scripts/reactions.py --robots keti7,panda --seeds 8 --delay-ms 20
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from bdob_gym import detectors, reactions
from bdob_gym.contacts import ContactSpec
from bdob_gym.envs.policy import DetectorPolicy
from bdob_gym.envs.stop_signal import StopSignalEnv

ONSET_S = 0.5
AFTER_S = 0.5


def spec(kind: str) -> ContactSpec:
    """One contact of ``kind`` at 0.5 s, held 1.5 s, force 1.0-1.5 times the region's quasi-static limit."""
    force = (1.0, 1.5)
    return ContactSpec(
        onsets=(ONSET_S,), mix={kind: 1.0}, hold_s=(1.5, 1.5), push_force=force, clamp_force=force
    )


def episode(
    robot: str, kind: str, reaction: str | None, seed: int, delay_ms: float
) -> tuple[float, float] | None:
    """(force 0.5 s after the stop, peak force after the stop) in N, or None when the part never touched;
    ``reaction=None``: never stop (the times are those a stop would have had)."""
    env = StopSignalEnv(
        robot,
        task="paper_cycle",
        model_error="moderate",
        sensors="realistic",
        contacts=spec(kind),
        reaction=reaction or "brake_hold",
        hold_after_stop_s=math.inf,
        physics="fast",
    )
    policy = DetectorPolicy(detectors.make("rob", env.robot))
    obs, info = env.reset(seed=seed)
    policy.reset(obs)
    t_touch = t_stop = None
    after, peak = 0.0, 0.0
    for _ in range(3000):
        policy(obs)
        env.reaction_estimate = policy.estimate
        stop = reaction is not None and t_stop is not None
        obs, _, _, _, info = env.step(int(stop))
        t = info["t"]
        force = info["contact_force_peak"]
        if t_touch is None and force > 0:
            t_touch = t
            t_stop = t + delay_ms * 1e-3
        if t_stop is not None and t > t_stop:
            peak = max(peak, force)
            if t >= t_stop + AFTER_S:
                after = force
                break
    env.close()
    return None if t_touch is None else (after, peak)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--robots", default="keti7,panda")
    parser.add_argument("--kinds", default="clamp,push")
    parser.add_argument("--reactions", default=",".join(reactions.names()))
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--delay-ms", type=float, default=20.0)
    args = parser.parse_args()
    names = [None, *args.reactions.split(",")]
    print("| robot | contact | reaction | force 0.5 s after stop (N) | peak after stop (N) | episodes |")
    print("|---|---|---|---|---|---|")
    for robot in args.robots.split(","):
        for kind in args.kinds.split(","):
            for name in names:
                runs = [episode(robot, kind, name, s, args.delay_ms) for s in range(args.seeds)]
                runs = np.array([r for r in runs if r is not None])
                after, peak = np.median(runs, axis=0)
                label = name or "no stop"
                print(f"| {robot} | {kind} | {label} | {after:.1f} | {peak:.1f} | {len(runs)} |", flush=True)


if __name__ == "__main__":
    main()
