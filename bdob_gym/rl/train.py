"""Training task policies with stable-baselines3 while a detector may stop the arm.

A run folder holds everything needed to resume, evaluate and audit it::

    config.json        the TrainConfig
    calibration.json   the safety stop's detector and thresholds (when a detector is used)
    checkpoints/       model_<steps>_steps.zip (+ replay buffer for off-policy algorithms)
    logs/              progress.csv and TensorBoard events (SB3's logger); logs/resumed_at_<steps>/ per resume
    monitor/           per-environment episode CSVs (SB3's Monitor, with the safety statistics)
    eval.csv           one row per evaluation: success rate, stops, false stops, collisions stopped, ...
    best_model.zip     the evaluated model with the highest success rate
    model.zip          the final model

A folder whose run holds something worth keeping (a model, a checkpoint or an evaluation) is never
overwritten unasked: ``resume=True`` continues it, ``overwrite=True`` starts over. A folder whose earlier
run stopped before any of them (it failed while calibrating or starting its environments) is started over
without asking: there is nothing in it to lose.
"""

from __future__ import annotations

import json
import logging
import math
import os
import shutil
import zipfile
from dataclasses import asdict, dataclass, field, fields
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym

import bdob_gym  # noqa: F401  (registers the environments, also in subprocesses)
from bdob_gym.envs.reach import ReachEnv
from bdob_gym.envs.safety import SafetyStop, calibrate_stop, detector_with_thresholds
from bdob_gym.registration import REACH
from bdob_gym.rl import ALGORITHMS

log = logging.getLogger(__name__)
# what a run writes into its folder (`train` removes only these when it starts over)
RUN_FILES = ("config.json", "calibration.json", "eval.csv", "best_model.zip", "model.zip")
RUN_FOLDERS = ("checkpoints", "logs", "monitor")
# Per-algorithm defaults for the reach tasks (dense reward, 4 s episodes at 50 Hz): a shorter horizon than
# SB3's default gamma 0.99 suits episodes of at most 200 steps.
DEFAULT_HYPERPARAMETERS: dict[str, dict[str, Any]] = {
    "ppo": dict(n_steps=512, batch_size=256, gamma=0.98, gae_lambda=0.95, n_epochs=10, learning_rate=3e-4),
    "sac": dict(gamma=0.98, learning_starts=2000, batch_size=256, buffer_size=300_000, train_freq=1),
    "td3": dict(gamma=0.98, learning_starts=2000, batch_size=256, buffer_size=300_000, train_freq=1),
}
EPISODE_KEYS = (
    "is_success",
    "time_s",
    "stops",
    "false_stops",
    "collisions",
    "collisions_stopped",
    "collisions_within_limit",
    "contact_force_max",
)


def reach_env_ids() -> list[str]:
    """The registered environments `train` can train on: those whose entry point is `ReachEnv` (or a
    subclass), the one family with velocity actions, a success flag and a stop monitor to install."""
    return [
        env_id
        for env_id, spec in gym.registry.items()
        if spec.entry_point == REACH
        or (isinstance(spec.entry_point, type) and issubclass(spec.entry_point, ReachEnv))
    ]


def check_reach_env(env_id: str, name: str = "env_id") -> None:
    """``env_id`` is a registered reach environment (`reach_env_ids`), checked before a run folder or an
    environment exists; otherwise a one-line ValueError naming ``name``, the id and the supported ids."""
    supported = f"supported: {', '.join(reach_env_ids())}"
    if env_id not in gym.registry:
        raise ValueError(f"{name} {env_id!r} is not registered; {supported}")
    entry_point = gym.spec(env_id).entry_point
    if entry_point == REACH:
        return
    if isinstance(entry_point, str):
        try:
            entry_point = gym.envs.registration.load_env_creator(entry_point)
        except Exception as exc:  # a missing dependency of another family: say so, in one line
            raise ValueError(
                f"{name} {env_id!r}: its entry point {entry_point} does not load "
                f"({' '.join(str(exc).split())}); {supported}"
            ) from exc
    if not (isinstance(entry_point, type) and issubclass(entry_point, ReachEnv)):
        raise ValueError(f"{name} {env_id!r} is not a reach environment; {supported}")


@dataclass
class TrainConfig:
    """What to train, on what, for how long.

    Attributes:
        env_id: a reach environment id (``bdob_gym/PandaReach-v0``, ``bdob_gym/Keti7Reach-v0``; any
            other is refused here, `check_reach_env`).
        algo: ``ppo``, ``sac`` or ``td3``.
        timesteps: agent steps in all environments together.
        n_envs: parallel environments.
        seed: seeds the algorithm, the environments (env i: seed + i) and the calibration.
        detector: the safety stop's detector (`bdob_gym.detectors` name), or None for no stop.
        hold_s: how long a stop holds before control returns to the policy, s.
        calibration_episodes: collision-free episodes the detector's thresholds are calibrated on.
        env_kwargs: keyword arguments of the environment (e.g. ``contacts``, ``model_error``).
        algo_kwargs: overrides of `DEFAULT_HYPERPARAMETERS`.
        eval_freq: agent steps between evaluations (0: none).
        eval_episodes: episodes per evaluation.
        checkpoint_freq: agent steps between checkpoints (0: none).
        vec_env: ``subproc`` (one process per environment) or ``dummy`` (all in this process).
        torch_threads: threads for the networks' arithmetic. 1 (default): these small networks gain
            nothing from more, and beside the environment processes more threads oversubscribe the cores
            (on this 2-core machine under load an Adam step of a 256x256 network was over 40x slower with
            2 threads than with 1).
    """

    env_id: str = "bdob_gym/PandaReach-v0"
    algo: str = "ppo"
    timesteps: int = 100_000
    n_envs: int = 4
    seed: int = 0
    detector: str | None = "bdob"
    hold_s: float = 0.5
    calibration_episodes: int = 8
    env_kwargs: dict = field(default_factory=dict)
    algo_kwargs: dict = field(default_factory=dict)
    eval_freq: int = 20_000
    eval_episodes: int = 20
    checkpoint_freq: int = 20_000
    vec_env: str = "subproc"
    torch_threads: int = 1

    def __post_init__(self) -> None:
        check_reach_env(self.env_id)
        if self.algo not in ALGORITHMS:
            raise ValueError(f"algo must be one of {', '.join(ALGORITHMS)}, got {self.algo!r}")
        for name in ("timesteps", "n_envs", "calibration_episodes", "eval_episodes", "torch_threads"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        for name in ("seed", "eval_freq", "checkpoint_freq"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
        if not (isinstance(self.hold_s, (int, float)) and math.isfinite(self.hold_s) and self.hold_s > 0):
            raise ValueError(f"hold_s must be a positive number of seconds, got {self.hold_s!r}")
        if self.vec_env not in ("subproc", "dummy"):
            raise ValueError(f"vec_env must be 'subproc' or 'dummy', got {self.vec_env!r}")
        if self.detector is not None:
            from bdob_gym import detectors

            if self.detector not in detectors.names() and ":" not in self.detector:
                raise ValueError(
                    f"detector {self.detector!r} is unknown; known: {', '.join(detectors.names())}, or None"
                )

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> TrainConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown TrainConfig field(s): {', '.join(sorted(unknown))}")
        return cls(**data)

    def hyperparameters(self) -> dict[str, Any]:
        return {**DEFAULT_HYPERPARAMETERS[self.algo], **self.algo_kwargs}


def algorithm_class(algo: str):
    """The stable-baselines3 class of ``algo``."""
    import stable_baselines3

    if algo not in ALGORITHMS:
        raise ValueError(f"algo must be one of {', '.join(ALGORITHMS)}, got {algo!r}")
    return getattr(stable_baselines3, algo.upper())


def make_env(
    env_id: str,
    env_kwargs: dict,
    detector: str | None = None,
    thresholds: list[float] | None = None,
    hold_s: float = 0.5,
    render_mode: str | None = None,
) -> gym.Env:
    """One environment, with the safety stop of ``detector`` at ``thresholds`` when given (picklable:
    vectorised environments build it in their own processes)."""
    kwargs = dict(env_kwargs)
    if render_mode is not None:
        kwargs["render_mode"] = render_mode
    env = gym.make(env_id, **kwargs)
    if detector is not None:
        robot = env.unwrapped.robot
        env = SafetyStop(env, detector_with_thresholds(detector, robot, thresholds), hold_s=hold_s)
    return env


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (never a torn file)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def calibration_for(config: TrainConfig, detector: str) -> list[float]:
    """Thresholds of ``detector`` calibrated for ``config``'s environment and robot (seeded by
    ``config.seed``: the same for training and for any later evaluation)."""
    kwargs = {k: v for k, v in config.env_kwargs.items() if k != "contacts"}
    calibrated = calibrate_stop(
        detector, config.env_id, episodes=config.calibration_episodes, seed=config.seed, **kwargs
    )
    return calibrated.stop.thresholds.tolist()


def calibration(config: TrainConfig, out: Path) -> dict | None:
    """The safety stop's thresholds for ``config`` (read from ``out/calibration.json`` if present)."""
    if config.detector is None:
        return None
    path = out / "calibration.json"
    if path.is_file():
        saved = json.loads(path.read_text())
        if saved["detector"] == config.detector:
            return saved
    saved = {
        "detector": config.detector,
        "thresholds": calibration_for(config, config.detector),
        "episodes": config.calibration_episodes,
        "seed": config.seed,
        "rule": "25 % above the peak over collision-free exploration episodes (bdob_gym.envs.safety)",
    }
    write_atomic(path, json.dumps(saved, indent=1))
    return saved


def env_factory(config: TrainConfig, thresholds: list[float] | None, **overrides):
    """A picklable zero-argument factory of ``config``'s environment (with its safety stop)."""
    return partial(
        make_env,
        config.env_id,
        {**config.env_kwargs, **overrides},
        config.detector,
        thresholds,
        config.hold_s,
    )


def check_model_file(path: Path) -> None:
    """Refuse a model file that is not a zip archive before stable-baselines3 opens it.

    SB3 model files unpickle parts of their content, so a file from an untrusted source can run code even
    when it is a zip; this check only stops anything else (a bare pickle, a renamed file) early, with one
    line."""
    import zipfile

    if not zipfile.is_zipfile(path):
        raise ValueError(
            f"{path} is not a zip file (bdob-gym train writes models as SB3 zip files); refusing to load it"
        )


def latest_checkpoint(out: Path) -> Path | None:
    """The checkpoint with the most steps in ``out/checkpoints``, or None."""
    found = sorted((out / "checkpoints").glob("model_*_steps.zip"), key=lambda p: int(p.stem.split("_")[-2]))
    return found[-1] if found else None


def holds_results(out: Path) -> bool:
    """Whether the run folder ``out`` holds something worth keeping: a model, a checkpoint or an
    evaluation."""
    return any((out / name).is_file() for name in ("model.zip", "best_model.zip", "eval.csv")) or (
        latest_checkpoint(out) is not None
    )


def clear_run(out: Path, keep_calibration: bool = False) -> None:
    """Remove what a run wrote into ``out`` (`RUN_FILES`, `RUN_FOLDERS`; nothing else in the folder)."""
    for name in RUN_FILES:
        if not (keep_calibration and name == "calibration.json"):
            (out / name).unlink(missing_ok=True)
    for name in RUN_FOLDERS:
        if (out / name).is_dir():
            shutil.rmtree(out / name)


def _same_run(a: TrainConfig, b: TrainConfig) -> bool:
    """The same run but for its length (``timesteps`` may grow on resume)."""
    return {**a.to_dict(), "timesteps": 0} == {**b.to_dict(), "timesteps": 0}


def prepare_folder(config: TrainConfig, out: Path, resume: bool = False, overwrite: bool = False) -> None:
    """Make ``out`` ready for ``config``: keep it for ``resume``, clear it for ``overwrite``, start over
    in a folder whose earlier run left nothing worth keeping, and refuse a folder that holds results."""
    if resume and overwrite:
        raise ValueError("resume (--resume) and overwrite (--overwrite) exclude each other")
    if out.exists() and not out.is_dir():
        raise ValueError(f"the run folder {out} is a file, not a folder")
    config_path = out / "config.json"
    if not config_path.is_file():
        return
    try:
        saved = TrainConfig.from_dict(json.loads(config_path.read_text()))
    except (ValueError, TypeError) as exc:
        if not overwrite:
            raise ValueError(
                f"{config_path} is not a readable run configuration ({exc}); pass overwrite=True "
                "(--overwrite) to start over"
            ) from None
        saved = None
    if overwrite:
        clear_run(out, keep_calibration=saved is not None and _same_run(saved, config))
        return
    if resume:
        if not _same_run(saved, config):
            raise ValueError(f"{config_path} differs from the given configuration; resume needs the same one")
        return
    if holds_results(out):
        checkpoint = latest_checkpoint(out)
        what = (
            "a finished run"
            if (out / "model.zip").is_file()
            else f"an unfinished run (last checkpoint at {checkpoint.stem.split('_')[-2]} steps)"
            if checkpoint is not None
            else "an unfinished run (with evaluations)"
        )
        raise FileExistsError(
            f"{out} holds {what}: pass resume=True (--resume) to continue it, overwrite=True (--overwrite) "
            "to start over, or another folder"
        )
    # an earlier run stopped before its first checkpoint or evaluation (e.g. it failed while calibrating
    # or starting its environments): nothing to keep, so a retry just works
    log.warning("%s holds a run that stopped before saving anything; starting it over", out)
    clear_run(out, keep_calibration=_same_run(saved, config))


def train(
    config: TrainConfig,
    out: Path | str,
    *,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    verbose: int = 0,
):
    """Train ``config`` into the run folder ``out``; return the trained model.

    ``resume=True`` continues from the latest checkpoint in ``out`` (with its replay buffer for
    off-policy algorithms) up to ``config.timesteps``; the environments are seeded afresh, so a resumed
    run is not bit-identical to an uninterrupted one. A folder holding a finished or checkpointed run is
    an error without ``resume``, so that no result is overwritten; ``overwrite=True`` clears it first
    (`prepare_folder`). ``progress`` prints a line before each slow step (calibration, starting the
    environments) and a bar over the agent steps."""
    from bdob_gym.rl.checks import check_algo_kwargs, check_env_kwargs

    out = Path(out)
    # before anything starts: a wrong key fails here, not after the calibration
    check_algo_kwargs(config.algo, config.algo_kwargs)
    check_env_kwargs(config.env_id, config.env_kwargs)
    prepare_folder(config, out, resume=resume, overwrite=overwrite)

    import torch
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from bdob_gym.rl import say
    from bdob_gym.rl.callbacks import ProgressBar, SafetyEvaluation

    torch.set_num_threads(config.torch_threads)
    config_path = out / "config.json"
    checkpoint = latest_checkpoint(out) if resume else None
    if checkpoint is not None:
        check_model_file(checkpoint)
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(config_path, json.dumps(config.to_dict(), indent=1))
    if progress and config.detector is not None and not (out / "calibration.json").is_file():
        say(
            f"train: calibrating the {config.detector} stop on {config.calibration_episodes} collision-free "
            f"episodes of {config.env_id}"
        )
    calib = calibration(config, out)
    thresholds = calib["thresholds"] if calib else None

    vec_cls = SubprocVecEnv if config.vec_env == "subproc" and config.n_envs > 1 else DummyVecEnv
    if progress:
        say(f"train: starting {config.n_envs} environment(s) ({vec_cls.__name__}) and {config.algo.upper()}")
    vec_env = make_vec_env(
        env_factory(config, thresholds),
        n_envs=config.n_envs,
        seed=config.seed,
        vec_env_cls=vec_cls,
        monitor_dir=str(out / "monitor"),
        # a resumed run appends its episodes to the monitor files (nothing of the first part is lost)
        monitor_kwargs=dict(info_keywords=EPISODE_KEYS, override_existing=checkpoint is None),
    )
    cls = algorithm_class(config.algo)
    if checkpoint is not None:
        model = cls.load(checkpoint, env=vec_env, device="cpu")
        steps = checkpoint.stem.split("_")[-2]
        buffer = checkpoint.with_name(f"model_replay_buffer_{steps}_steps.pkl")
        if hasattr(model, "load_replay_buffer") and buffer.is_file():
            model.load_replay_buffer(buffer)
    else:
        model = cls(
            "MlpPolicy", vec_env, seed=config.seed, device="cpu", verbose=verbose, **config.hyperparameters()
        )
    # SB3's CSV log is rewritten when opened: a resumed run logs into its own subfolder
    logs = out / "logs" if checkpoint is None else out / "logs" / f"resumed_at_{model.num_timesteps}"
    model.set_logger(configure(str(logs), ["csv", "tensorboard"] + (["stdout"] if verbose else [])))

    callbacks = [ProgressBar(config.timesteps)] if progress else []
    if config.checkpoint_freq:
        callbacks.append(
            CheckpointCallback(
                save_freq=max(config.checkpoint_freq // config.n_envs, 1),
                save_path=str(out / "checkpoints"),
                name_prefix="model",
                save_replay_buffer=config.algo != "ppo",
            )
        )
    if config.eval_freq:
        callbacks.append(
            SafetyEvaluation(
                env_factory(config, thresholds),
                out,
                eval_freq=max(config.eval_freq // config.n_envs, 1),
                episodes=config.eval_episodes,
                seed=config.seed + 1_000_003,
            )
        )
    remaining = config.timesteps - (model.num_timesteps if checkpoint is not None else 0)
    if remaining > 0:
        model.learn(remaining, callback=CallbackList(callbacks), reset_num_timesteps=checkpoint is None)
    model.save(out / "model.zip")
    vec_env.close()
    return model


def resolve_model(model_path: Path | str) -> Path:
    """The model file ``model_path`` names. A run folder names its best model; a run's
    ``best_model.zip`` that was never written (no evaluation ran: a short run, or ``eval_freq=0``) falls
    back to the run's last model, ``model.zip``, else its latest checkpoint, as rl-zoo's ``enjoy`` falls
    back to the last model; the fallback is logged."""
    path = Path(model_path)
    if path.is_dir():
        path = path / "best_model.zip"
    if path.is_file() or path.name != "best_model.zip":
        return path
    for candidate in (path.parent / "model.zip", latest_checkpoint(path.parent)):
        if candidate is not None and candidate.is_file():
            log.warning("%s does not exist (no evaluation ran in this run); using %s", path, candidate)
            return candidate
    return path


def load(model_path: Path | str):
    """A saved model and the `TrainConfig` of its run folder (``config.json`` beside it or one up).
    ``model_path`` goes through `resolve_model` (a run folder, or a missing best model, is the last
    model)."""
    model_path = resolve_model(model_path)
    if not model_path.is_file():
        raise FileNotFoundError(f"model {model_path} does not exist")
    check_model_file(model_path)
    for folder in (model_path.parent, model_path.parent.parent):
        if (folder / "config.json").is_file():
            config = TrainConfig.from_dict(json.loads((folder / "config.json").read_text()))
            break
    else:
        raise FileNotFoundError(f"no config.json beside {model_path} or in its parent folder")
    try:
        model = algorithm_class(config.algo).load(model_path, device="cpu")
    except (AssertionError, KeyError, ValueError, EOFError, OSError, RuntimeError, zipfile.BadZipFile) as exc:
        # SB3's loader: "No data found in the saved file" (an empty zip), broken JSON, damaged tensors
        raise ValueError(
            f"{model_path}: not a readable {config.algo} model ({type(exc).__name__}: {exc})"
        ) from None
    return model, config, folder


def thresholds_of(folder: Path) -> list[float] | None:
    path = Path(folder) / "calibration.json"
    return json.loads(path.read_text())["thresholds"] if path.is_file() else None
