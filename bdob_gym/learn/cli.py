"""``bdob-gym dataset`` and ``bdob-gym fit`` (imported only when one of them runs; torch only by ``fit``).

Also runnable on its own: ``python -m bdob_gym.learn.cli dataset ...``.
"""

from __future__ import annotations

import argparse
import shlex
import sys

from bdob_gym.learn import HELDOUT_ROBOTS, KINDS, SPLITS

COMMANDS = ("dataset", "fit")


def _names(text: str | None) -> tuple[str, ...] | None:
    if text is None:
        return None
    return tuple(n.strip() for n in text.split(",") if n.strip())


def add_parsers(sub: argparse._SubParsersAction, **parser_kwargs) -> None:
    """The ``dataset`` and ``fit`` subcommands (``parser_kwargs``: the formatter and the common options of
    every subcommand)."""
    data = sub.add_parser(
        "dataset", help="write labelled time series for learned detectors (NPZ shards)", **parser_kwargs
    )
    data.add_argument("--suite", default="standard-v1", help="benchmark suite")
    data.add_argument("--split", required=True, choices=SPLITS, help="train, val, test or heldout")
    data.add_argument("--out", required=True, help="dataset folder (resumed if it holds the same plan)")
    data.add_argument(
        "--heldout",
        default=",".join(HELDOUT_ROBOTS),
        help="comma-separated robots kept out of train and val",
    )
    data.add_argument("--robots", help="only these comma-separated robots")
    data.add_argument(
        "--physical-robots", type=int, default=1, help="fresh physical robots per grid point (train, val)"
    )
    data.add_argument(
        "--free-s", type=float, default=30.0, help="collision-free episode length in train and val, s"
    )
    data.add_argument("--limit", type=int, help="only the first N scenarios")
    data.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    data.add_argument("--quiet", action="store_true", help="no progress bar")
    fit = sub.add_parser(
        "fit", help="train a learned detector on a dataset (needs the 'learn' extra)", **parser_kwargs
    )
    fit.add_argument("detector", choices=KINDS)
    fit.add_argument("--data", required=True, action="append", help="dataset folder (repeatable)")
    fit.add_argument("--val", action="append", default=[], help="validation dataset folder (repeatable)")
    fit.add_argument("--out", required=True, help="model file to write (.npz)")
    fit.add_argument("--steps", type=int, help="optimiser steps, >= 1 (none: the detector's, 4000)")
    fit.add_argument("--seed", type=int, default=0, help="seeds the data draws and the initial weights")
    fit.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace, argv: list[str] | None = None) -> None:
    """Run ``args.command``; ``argv`` (default ``sys.argv[1:]``) goes into the dataset card."""
    argv = sys.argv[1:] if argv is None else argv
    command = "bdob-gym " + " ".join(shlex.quote(a) for a in argv)
    if args.command == "dataset":
        from bdob_gym.learn import dataset

        spec = dataset.SplitSpec(
            suite=args.suite,
            split=args.split,
            heldout_robots=_names(args.heldout) or (),
            physical_robots=args.physical_robots,
            free_s=args.free_s,
            robots=_names(args.robots),
            limit=args.limit,
        )
        card = dataset.write(spec, args.out, workers=args.workers, progress=not args.quiet, command=command)
        counts = card["counts"]
        print(
            f"{args.out}: {counts['episodes']} episodes, {counts['samples']} samples "
            f"({counts['seconds'] / 60:.1f} min), {counts['collisions']} collisions, "
            f"{counts['intended_contacts']} intended contacts; robots {', '.join(card['robots'])}"
        )
    elif args.command == "fit":
        import time

        from bdob_gym.learn import train

        kwargs = {"val": args.val, "seed": args.seed, "progress": not args.quiet}
        if args.steps is not None and args.steps < 1:
            raise ValueError(f"--steps must be >= 1, got {args.steps} (0 would save an untrained model)")
        if args.steps is not None:
            kwargs["steps"] = args.steps
        started, cpu = time.perf_counter(), time.process_time()
        model = train.fit(args.detector, args.data, args.out, **kwargs)
        print(
            f"saved {args.out}: {model.kind}, validation loss {model.meta['val_loss']:.4g}, "
            f"{time.perf_counter() - started:.0f} s wall, {time.process_time() - cpu:.0f} s CPU"
        )
    else:
        raise ValueError(f"unknown command {args.command!r}; known: {', '.join(COMMANDS)}")


def main(argv: list[str] | None = None) -> int:
    """The two commands without the rest of ``bdob-gym`` (same errors: one line, exit status 2)."""
    parser = argparse.ArgumentParser(
        prog="bdob-gym", description="Datasets and training of learned detectors."
    )
    from bdob_gym.cli import HelpFormatter  # the defaults in --help, as bdob-gym shows them

    kw = {"formatter_class": HelpFormatter}
    add_parsers(parser.add_subparsers(dest="command", required=True), **kw)
    args = parser.parse_args(argv)
    try:
        run(args, argv)
    except (ValueError, OSError) as exc:
        print(f"bdob-gym: error: {' '.join(str(exc).split()) or type(exc).__name__}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
