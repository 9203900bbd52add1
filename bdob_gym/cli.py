"""Command line: ``bdob-gym list | bench | leaderboard | calibrate | score | reproduce | train | evaluate |
dataset | fit | check-robot | demo``
(also ``python -m bdob_gym``)."""

from __future__ import annotations

import argparse
import errno
import logging
import os
import sys
import traceback
from pathlib import Path

from bdob_gym import __version__
from bdob_gym.integrations import MissingExtraError

EXAMPLES = """examples:
  bdob-gym list
  bdob-gym bench --suite quick --out runs/quick                 all built-in detectors, 1 worker
  bdob-gym bench --suite standard-v0 --workers 2 --out runs/std --resume
  bdob-gym bench --suite quick --detectors rob,bdob,my_pkg.det:MyDetector --out runs/mine
  bdob-gym bench --suite quick --executor ray --address auto --out runs/ray
  bdob-gym leaderboard runs/quick                                 tables and plots from results
  bdob-gym calibrate --log free.csv --robot panda --out th.json    thresholds from collision-free logs
  bdob-gym score --log my_robot.csv --robot panda --thresholds th.json   score detectors on a real log
  bdob-gym reproduce --quick --out runs/repro                    the paper's numbers beside ours
  bdob-gym train --env bdob_gym/PandaReach-v0 --algo ppo --detector bdob --out runs/rl/ppo
  bdob-gym evaluate runs/rl/ppo/model.zip --detector rob --strip strip.png
  bdob-gym demo --seed 3

Add --verbose to any command for more detail and, on an error, its traceback.
"""


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Each option's default in its help (not where there is none: None, False), the examples as
    written."""

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.default is None or action.default is False or action.default is argparse.SUPPRESS:
            return action.help or ""
        return super()._get_help_string(action)


def _headless_gl() -> None:
    """Without a display, MuJoCo renders through EGL (set before anything imports MuJoCo, which reads
    ``MUJOCO_GL`` once; `bdob_gym.envs.rendering.use_headless_gl` does the same later in Python)."""
    if sys.platform.startswith("linux") and not any(
        os.environ.get(v) for v in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")
    ):
        os.environ["MUJOCO_GL"] = "egl"


def _out_folder(path: str | Path, flag: str = "--out") -> Path:
    """``path`` as an output folder: refused in one line where it is an existing file."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {path} is a file, not a folder; give a folder name")
    return path


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _list() -> None:
    import gymnasium as gym

    from bdob_gym import benchmark, contacts, detectors, reactions, robots
    from bdob_gym.simulation import model_error, sensors

    print("robots:", ", ".join(robots.names()))
    print("environments:", ", ".join(sorted(e for e in gym.registry if e.startswith("bdob_gym/"))))
    print("detectors:", ", ".join(detectors.names()))
    print("reactions:", ", ".join(reactions.names()), f"(default {reactions.DEFAULT})")
    from bdob_gym.benchmark.real import REAL_SUITES

    print("suites:", ", ".join(benchmark.names()), "(simulation);", ", ".join(REAL_SUITES), "(real logs)")
    from bdob_gym import logs

    print("log formats:", ", ".join(logs.formats()))
    print("model error presets:", ", ".join(model_error.PRESETS))
    print("sensor presets:", ", ".join(sensors.PRESETS))
    print("contact presets:", ", ".join(contacts.generator.PRESETS))


def _detector_names(text: str | None) -> list[str]:
    from bdob_gym.detectors.registry import BUILTIN

    if not text:
        return list(BUILTIN)
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ValueError("--detectors names no detector")
    return names


def _print_table(folder: Path, table: list[dict]) -> None:
    from bdob_gym.benchmark import report

    print(report.compact(table))
    print(f"\nfull tables: {folder / 'leaderboard.md'} (also .csv, .json)")


def _bench(args) -> None:
    from bdob_gym import benchmark
    from bdob_gym.benchmark import report, runner
    from bdob_gym.benchmark.real import REAL_SUITES

    _out_folder(args.out)
    names = _detector_names(args.detectors)
    if args.suite in REAL_SUITES:  # real robots' logs: calibrate and score them, no simulation
        from bdob_gym.benchmark import real

        if args.robot or args.resume or args.executor != "local":
            raise ValueError(
                f"--suite {args.suite} is real logs: it takes no --robot, --resume or --executor"
            )
        real.run(REAL_SUITES[args.suite], names, args.out, progress=not args.quiet)
        print((Path(args.out) / "real.md").read_text())
        return
    if not 1 <= args.workers <= 256:
        raise ValueError(f"--workers must lie in [1, 256], got {args.workers}")
    suite = benchmark.make(args.suite, robot=args.robot, workers=args.workers)
    if args.executor == "ray":
        executor = runner.RayExecutor(address=args.address, workers=args.workers)
    elif args.executor == "local":
        executor = runner.LocalExecutor(args.workers)
    else:
        raise ValueError(f"unknown executor {args.executor!r}; known: local, ray")
    reactions = tuple(n.strip() for n in (args.reactions or "").split(",") if n.strip())
    if args.reactions is not None and not reactions:
        raise ValueError("--reactions names no reaction")
    benchmark.run(
        suite,
        names,
        args.out,
        executor=executor,
        resume=args.resume,
        progress=not args.quiet,
        reactions=reactions,
    )
    _print_table(Path(args.out), report.write(args.out, plots=not args.no_plots))


def _leaderboard(args) -> None:
    from bdob_gym.benchmark import report

    folder = Path(args.dir)
    if not (folder / "episodes.jsonl").is_file():
        raise FileNotFoundError(f"{folder} holds no episodes.jsonl (run bdob-gym bench --out {folder} first)")
    _print_table(folder, report.write(folder, plots=not args.no_plots))


def build_parser() -> argparse.ArgumentParser:
    """The ``bdob-gym`` parser: every subcommand shows its defaults and choices in ``--help`` and takes
    ``--verbose``."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "-v", "--verbose", action="store_true", help="more detail; on an error, its full traceback"
    )
    kw = dict(formatter_class=HelpFormatter, parents=[common])
    parser = argparse.ArgumentParser(
        prog="bdob-gym",
        description="Testbed for proprioceptive human-robot collision detection under model error.",
        epilog=EXAMPLES,
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sub.add_parser("list", help="robots, environments, detectors, suites and presets", **kw)
    bench = sub.add_parser("bench", help="score detectors on a benchmark suite", epilog=EXAMPLES, **kw)
    bench.add_argument(
        "--suite", default="quick", help="suite name (see bdob-gym list), or a .toml/.json suite file"
    )
    bench.add_argument(
        "--robot",
        default=None,
        help="run the suite on this arm: a robot name or an MJCF path (suites quick, smoke, standard-v0, "
        "standard-v1)",
    )
    bench.add_argument("--detectors", help="comma-separated names or module:Class (default: all built-in)")
    bench.add_argument(
        "--reactions",
        default=None,
        help="also score these stop reactions in the closed loop, comma-separated (see bdob-gym list); "
        "the leaderboard gets a detector x reaction section",
    )
    bench.add_argument("--out", default="runs/bench", help="output folder")
    bench.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    bench.add_argument("--resume", action="store_true", help="continue a run in --out, skipping what is done")
    bench.add_argument("--executor", default="local", choices=("local", "ray"), help="where episodes run")
    bench.add_argument("--address", default=None, help="Ray cluster address (with --executor ray)")
    bench.add_argument("--no-plots", action="store_true", help="tables only")
    bench.add_argument("--quiet", action="store_true", help="no progress bars")
    board = sub.add_parser("leaderboard", help="render tables and plots from a results folder", **kw)
    board.add_argument("dir", help="a folder written by bdob-gym bench")
    board.add_argument("--no-plots", action="store_true", help="tables only")
    from bdob_gym.logs import cli as logs_cli

    logs_cli.add_parsers(sub, **kw)
    logs_cli.add_model_parsers(sub, **kw)
    repro = sub.add_parser(
        "reproduce", help="reproduce the paper's cases and Table 1, beside its numbers", **kw
    )
    repro.add_argument("--out", default="runs/reproduction", help="output folder")
    repro.add_argument("--quick", action="store_true", help="fewer seeds and cycles (CI-sized)")
    repro.add_argument("--quiet", action="store_true", help="no progress lines")
    from bdob_gym.rl import cli as rl_cli

    rl_cli.add_parsers(sub, **kw)
    from bdob_gym.learn import cli as learn_cli

    learn_cli.add_parsers(sub, **kw)
    from bdob_gym import robot_check

    check = sub.add_parser(
        "check-robot",
        help="check that an arm (MJCF file or robot name) can be benchmarked: actuators, limits, Pinocchio "
        "against MuJoCo, exact-model residual",
        **kw,
    )
    robot_check.add_arguments(check)
    demo = sub.add_parser("demo", help="run the paper's simulation case with one contact and print it", **kw)
    demo.add_argument("--seed", type=int, default=0, help="seed of the plant and the contact")
    return parser


def _logging(verbose: bool) -> None:
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("bdob-gym: %(message)s"))
    logger = logging.getLogger("bdob_gym")
    logger.handlers[:] = [handler]
    logger.setLevel(logging.INFO if verbose else logging.WARNING)
    logger.propagate = False


def _run(args) -> int:
    if args.command == "check-robot":
        from bdob_gym import robot_check

        return robot_check.run(args)  # 0 passed, 1 a check failed
    if args.command == "list":
        _list()
    elif args.command == "bench":
        _bench(args)
    elif args.command == "leaderboard":
        _leaderboard(args)
    elif args.command in ("score", "calibrate", "check-model", "identify"):
        from bdob_gym.logs import cli as logs_cli

        return logs_cli.run(args)
    elif args.command == "reproduce":
        from bdob_gym.paper.reproduce import reproduce

        out = _out_folder(args.out)
        reproduce(out, quick=args.quick, progress=not args.quiet)
        print((out / "REPRODUCTION.md").read_text())
    elif args.command in ("dataset", "fit"):
        from bdob_gym.learn import cli as learn_cli

        learn_cli.run(args)
    elif args.command in ("train", "evaluate"):
        from bdob_gym.rl import cli as rl_cli

        rl_cli.run(args)
    elif args.command == "demo":
        from bdob_gym.demo import main as demo_main

        demo_main(seed=args.seed)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    _headless_gl()
    _logging(args.verbose)
    try:
        code = _run(args)
    except BrokenPipeError:
        # the reader of a pipe stopped early (``bdob-gym check-robot ... | head``): end quietly, as a
        # program killed by SIGPIPE does; stdout goes to /dev/null so that the interpreter's final flush
        # cannot raise again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except (ValueError, OSError, MissingExtraError) as exc:
        # MissingExtraError: an optional extra not installed (robosuite tasks), named in the message.
        # OSError: a missing or unwritable file, a full disk (ENOSPC); a bench run then resumes with --resume
        if args.verbose:
            traceback.print_exc()
        full = getattr(exc, "errno", None) == errno.ENOSPC
        hint = " (free space, then rerun with --resume)" if full else ""
        print(f"bdob-gym: error: {_one_line(exc)}{hint}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("bdob-gym: interrupted", file=sys.stderr)
        return 130
    return code
