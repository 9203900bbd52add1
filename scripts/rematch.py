"""Score a finished benchmark run again with today's matching rules and replay, without rerunning the
closed loops whose first alarm and collisions are unchanged; then regenerate its leaderboard files.

    python scripts/rematch.py runs/standard-v1 [--workers 2]

Use it after a change of `bdob_gym.benchmark.matching`: the recordings are simulated again (the same
seeds give the same episodes), every detector replayed and matched, and ``episodes.jsonl`` replaced
atomically. Collision-free episodes (contacts ``off``) are kept as they are."""

from __future__ import annotations

import argparse
from pathlib import Path

from bdob_gym.benchmark import report, runner


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("run", help="a folder written by bdob-gym bench")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    if not (Path(args.run) / runner.EPISODES_FILE).exists():
        parser.error(f"{args.run} holds no {runner.EPISODES_FILE}")
    changed = runner.rematch(args.run, runner.LocalExecutor(args.workers))
    print(f"{changed} row(s) changed")
    report.write(args.run)


if __name__ == "__main__":
    main()
