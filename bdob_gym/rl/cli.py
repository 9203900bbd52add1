"""``bdob-gym train`` and ``bdob-gym evaluate`` (imported only when one of them runs)."""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from bdob_gym.rl import ALGORITHMS

REACH_ENVS = ("bdob_gym/PandaReach-v0", "bdob_gym/Keti7Reach-v0")


def json_object(text: str | None, flag: str) -> dict:
    """The JSON object ``text`` given to ``flag`` (empty: {}); a parse error names ``flag``."""
    if not text:
        return {}
    try:
        kwargs = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{flag} must be a JSON object, e.g. '{{\"learning_rate\": 1e-4}}': {exc}") from None
    if not isinstance(kwargs, dict):
        raise ValueError(f"{flag} must be a JSON object (in braces), got {text!r}")
    return kwargs


def _detector(text: str | None) -> str | None:
    return None if text in (None, "none", "None", "") else text


def add_parsers(sub: argparse._SubParsersAction, **parser_kwargs) -> None:
    """The ``train`` and ``evaluate`` subcommands (``parser_kwargs``: the formatter and the common
    options of every subcommand)."""
    train = sub.add_parser(
        "train", help="train a reach policy (stable-baselines3) with a safety stop", **parser_kwargs
    )
    train.add_argument("--env", default=REACH_ENVS[0], help=f"environment id ({', '.join(REACH_ENVS)})")
    train.add_argument("--algo", default="ppo", choices=ALGORITHMS, help="algorithm")
    train.add_argument("--timesteps", type=int, default=100_000, help="agent steps in all environments")
    train.add_argument("--n-envs", type=int, default=4, help="parallel environments")
    train.add_argument("--seed", type=int, default=0, help="seeds the algorithm, environments, calibration")
    train.add_argument("--detector", default="bdob", help="safety-stop detector (see bdob-gym list), or none")
    train.add_argument(
        "--calibration-episodes", type=int, default=8, help="collision-free episodes for the thresholds"
    )
    train.add_argument("--hold-s", type=float, default=0.5, help="stop hold before control returns, s")
    train.add_argument(
        "--reaction", default=None, help="stop reaction (see bdob-gym list; default the env's, brake_hold)"
    )
    train.add_argument(
        "--env-kwargs", help="JSON object of environment arguments, e.g. '{\"contacts\": 0.2}'"
    )
    train.add_argument(
        "--algo-kwargs", help="JSON object of hyperparameters over the defaults, e.g. '{\"gamma\": 0.99}'"
    )
    train.add_argument("--eval-freq", type=int, default=20_000, help="agent steps between evaluations")
    train.add_argument("--eval-episodes", type=int, default=20, help="episodes per evaluation")
    train.add_argument("--checkpoint-freq", type=int, default=20_000, help="agent steps between checkpoints")
    train.add_argument("--vec-env", default="subproc", choices=("subproc", "dummy"), help="vector env")
    train.add_argument("--out", default="runs/rl/ppo", help="run folder")
    folder = train.add_mutually_exclusive_group()
    folder.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    folder.add_argument(
        "--overwrite", action="store_true", help="start over in --out, removing the run it holds"
    )
    train.add_argument("--quiet", action="store_true", help="no progress lines or bar")
    evaluate = sub.add_parser(
        "evaluate", help="score a saved policy: success, stops, forces; pictures", **parser_kwargs
    )
    evaluate.add_argument(
        "model",
        help="a model .zip written by bdob-gym train, or its run folder; a missing best_model.zip "
        "falls back to the run's last model",
    )
    evaluate.add_argument("--episodes", type=int, default=50, help="seeded episodes")
    evaluate.add_argument("--seed", type=int, default=100_000, help="first episode seed")
    evaluate.add_argument(
        "--detector", default="trained", help="safety stop: trained (the run's), none, or a detector name"
    )
    evaluate.add_argument("--env-kwargs", help="JSON object overriding the run's environment arguments")
    evaluate.add_argument(
        "--reactions",
        default=None,
        help="evaluate under each of these stop reactions, comma-separated (default: the run's); the "
        "summary then has one entry per reaction",
    )
    evaluate.add_argument("--stochastic", action="store_true", help="sample actions instead of the mean")
    evaluate.add_argument("--strip", help="write an image strip (PNG) of the first episode here")
    evaluate.add_argument("--gif", help="write an animated GIF of the first episode here")
    evaluate.add_argument("--csv", help="write the per-episode rows here")
    evaluate.add_argument("--json", help="write the summary here (before any rendering)")
    evaluate.add_argument("--quiet", action="store_true", help="no progress lines or bar")


def _out_file(path: str | None, flag: str) -> None:
    if path and Path(path).is_dir():
        raise ValueError(f"{flag} {path} is a folder; give a file name")


def run(args: argparse.Namespace) -> None:
    from bdob_gym.rl.checks import require_rl_extra

    env_kwargs = json_object(args.env_kwargs, "--env-kwargs")
    if args.command == "train":
        from bdob_gym.rl.train import check_reach_env

        check_reach_env(args.env, "--env")  # before the extra, the run folder or any environment
    if args.command == "train" and args.reaction is not None:
        env_kwargs = _with_reaction(env_kwargs, args.reaction, "--reaction")
    if args.command == "train":
        algo_kwargs = json_object(args.algo_kwargs, "--algo-kwargs")
        require_rl_extra("bdob-gym train", tensorboard=True)
        _train(args, env_kwargs, algo_kwargs)
    else:
        for flag in ("strip", "gif", "csv", "json"):
            _out_file(getattr(args, flag), f"--{flag}")
        require_rl_extra("bdob-gym evaluate")
        _evaluate(args, env_kwargs)


def _with_reaction(env_kwargs: dict, reaction: str, flag: str) -> dict:
    """``env_kwargs`` with the stop reaction ``reaction`` (checked now: an unknown name fails before
    anything starts); a different one in ``--env-kwargs`` is a conflict."""
    from bdob_gym import reactions

    reactions.reaction_class(reaction)
    if env_kwargs.get("reaction", reaction) != reaction:
        raise ValueError(f"{flag} {reaction} conflicts with --env-kwargs reaction {env_kwargs['reaction']!r}")
    return {**env_kwargs, "reaction": reaction}


def _reaction_names(text: str | None) -> list[str | None]:
    if text is None:
        return [None]
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ValueError("--reactions names no reaction")
    return names


def _train(args: argparse.Namespace, env_kwargs: dict, algo_kwargs: dict) -> None:
    from bdob_gym.rl.checks import check_algo_kwargs, check_env_kwargs
    from bdob_gym.rl.train import TrainConfig, train

    if Path(args.out).exists() and not Path(args.out).is_dir():
        raise ValueError(f"--out {args.out} is a file, not a folder")
    config = TrainConfig(
        env_id=args.env,
        algo=args.algo,
        timesteps=args.timesteps,
        n_envs=args.n_envs,
        seed=args.seed,
        detector=_detector(args.detector),
        hold_s=args.hold_s,
        calibration_episodes=args.calibration_episodes,
        env_kwargs=env_kwargs,
        algo_kwargs=algo_kwargs,
        eval_freq=args.eval_freq,
        eval_episodes=args.eval_episodes,
        checkpoint_freq=args.checkpoint_freq,
        vec_env=args.vec_env,
    )
    check_algo_kwargs(config.algo, algo_kwargs, "--algo-kwargs")
    check_env_kwargs(config.env_id, env_kwargs, "--env-kwargs")
    train(
        config,
        args.out,
        resume=args.resume,
        overwrite=args.overwrite,
        progress=not args.quiet,
        verbose=int(args.verbose),
    )
    print(f"saved {Path(args.out) / 'model.zip'}")
    eval_csv = Path(args.out) / "eval.csv"
    if eval_csv.is_file():
        print(eval_csv.read_text())


def _evaluate(args: argparse.Namespace, env_kwargs: dict) -> None:
    from bdob_gym.rl.evaluate import json_ready, load_saved, run_episodes, save_gif, save_strip
    from bdob_gym.rl.train import resolve_model

    model = resolve_model(args.model)
    if not model.is_file():
        raise ValueError(f"model {args.model} does not exist (give a model .zip or a run folder)")
    progress = not args.quiet
    reaction_names = _reaction_names(args.reactions)
    by_reaction: dict[str, tuple] = {}
    for reaction in reaction_names:
        kwargs = env_kwargs if reaction is None else _with_reaction(env_kwargs, reaction, "--reactions")
        saved = load_saved(
            model,
            detector=args.detector,
            env_kwargs=kwargs,
            deterministic=not args.stochastic,
            progress=progress,
            env_kwargs_name="--env-kwargs",
        )
        env = saved.make_env()
        try:
            reaction_rows = run_episodes(saved.policy, env, args.episodes, args.seed, progress=progress)
        finally:
            env.close()
        by_reaction[reaction or "run"] = (saved, reaction_rows)
    # the numbers first: a failure while rendering must not lose them
    if args.reactions is None:
        saved, rows = by_reaction["run"]
        summary = saved.summary(rows)
    else:
        summary = {name: s.summary(r) for name, (s, r) in by_reaction.items()}
        rows = [{"reaction": name, **row} for name, (_, r) in by_reaction.items() for row in r]
        saved = by_reaction[reaction_names[0]][0]
    text = json.dumps(json_ready(summary), indent=1, allow_nan=False)
    if args.json:
        Path(args.json).write_text(text)
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    print(text)
    if args.strip or args.gif:
        from bdob_gym.envs.rendering import use_headless_gl

        if progress:
            from bdob_gym.rl import say

            say(f"evaluate: rendering the episode of seed {args.seed}")
        try:
            frames = saved.frames(args.seed)
        except Exception as exc:  # a GL backend that cannot start: say which, and keep the numbers above
            backend = use_headless_gl() or "glfw"
            other = "osmesa" if backend == "egl" else "egl"
            written = f"; the summary is in {args.json}" if args.json else ""
            raise ValueError(
                f"rendering failed with MUJOCO_GL={backend} ({' '.join(str(exc).split())}); "
                f"try MUJOCO_GL={other}{written}"
            ) from exc
        if args.strip:
            save_strip(frames, args.strip, title=f"{model}, seed {args.seed}")
        if args.gif:
            save_gif(frames, args.gif)
