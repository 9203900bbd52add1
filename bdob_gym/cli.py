"""Command line: ``bdob-gym list | demo`` (also ``python -m bdob_gym``)."""

from __future__ import annotations

import argparse
import sys

EXAMPLES = """examples:
  bdob-gym list            robots, model-error and sensor presets
  bdob-gym demo --seed 3   the paper's simulation case with one contact
"""


def _list() -> None:
    from bdob_gym import model_error, robots, sensors

    print("robots:", ", ".join(robots.names()))
    print("model error presets:", ", ".join(model_error.PRESETS))
    print("sensor presets:", ", ".join(sensors.PRESETS))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="bdob-gym",
        description="Testbed for proprioceptive human-robot collision detection under model error.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list robots and presets")
    demo = sub.add_parser("demo", help="run the paper's simulation case with one contact and print it")
    demo.add_argument("--seed", type=int, default=0, help="seed of the plant and the contact (default 0)")
    args = parser.parse_args(argv)
    try:
        if args.command == "list":
            _list()
        elif args.command == "demo":
            from bdob_gym.demo import main as demo_main

            demo_main(seed=args.seed)
    except (ValueError, FileNotFoundError) as exc:
        print(f"bdob-gym: error: {exc}", file=sys.stderr)
        return 2
    return 0
