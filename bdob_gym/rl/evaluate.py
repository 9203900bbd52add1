"""Scoring a policy on a reach environment with the safety metrics, and pictures of an episode.

Per episode (`run_episodes`): success, steps, time to goal (s), return, stops, false stops, collisions
(collision contacts that touched the arm), collisions stopped, collisions whose peak force stayed within
the body region's ISO/TS 15066 limit, the largest contact force (N), and the summed cost. `summarize`
aggregates them: shares are pooled over all collisions of all episodes (not averaged per episode);
`json_ready` writes a share without a denominator (NaN) as null."""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

log = logging.getLogger(__name__)
Policy = Callable[[np.ndarray], np.ndarray]


def as_policy(model, deterministic: bool = True) -> Policy:
    """An SB3 model (anything with ``predict``) or a plain callable, as ``obs -> action``."""
    if hasattr(model, "predict"):
        return lambda obs: model.predict(obs, deterministic=deterministic)[0]
    if callable(model):
        return model
    raise ValueError(f"model must have predict() or be callable, got {type(model).__name__}")


def run_episode(policy: Policy, env: gym.Env, seed: int) -> dict:
    """One episode from ``env.reset(seed=seed)``; its statistics as a flat dict."""
    obs, info = env.reset(seed=seed)
    total, cost, steps = 0.0, 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total, cost, steps = total + float(reward), cost + float(info["cost"]), steps + 1
        if terminated or truncated:
            break
    success = bool(info["is_success"])
    return {
        "seed": seed,
        "success": success,
        "steps": steps,
        "time_s": float(info["time_s"]),
        "time_to_goal_s": float(info["time_s"]) if success else math.nan,
        "return": total,
        "cost": cost,
        "stops": int(info["stops"]),
        "false_stops": int(info["false_stops"]),
        "collisions": int(info["collisions"]),
        "collisions_stopped": int(info["collisions_stopped"]),
        "collisions_within_limit": int(info["collisions_within_limit"]),
        "contact_force_max_N": float(info["contact_force_max"]),
        "final_distance_m": float(info["distance"]),
    }


def run_episodes(
    policy: Policy, env: gym.Env, episodes: int, seed: int = 0, progress: bool = False
) -> list[dict]:
    """``episodes`` episodes with seeds ``seed, seed + 1, ...`` (the same seeds give the same scenes:
    targets, contacts and noise, so policies and stops are compared on identical episodes); ``progress``
    shows a bar with the success rate so far."""
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    if not progress:
        return [run_episode(policy, env, seed + i) for i in range(episodes)]
    from tqdm.auto import tqdm

    rows = []
    with tqdm(total=episodes, unit="episode", desc="evaluate") as bar:
        for i in range(episodes):
            rows.append(run_episode(policy, env, seed + i))
            bar.set_postfix(success=f"{sum(r['success'] for r in rows) / len(rows):.2f}", refresh=False)
            bar.update()
    return rows


def summarize(rows: list[dict]) -> dict:
    """Aggregate `run_episode` rows (NaN where a share has no denominator)."""
    if not rows:
        raise ValueError("rows is empty")
    n = len(rows)
    collisions = sum(r["collisions"] for r in rows)
    times = [r["time_to_goal_s"] for r in rows if r["success"]]
    minutes = sum(r["time_s"] for r in rows) / 60.0
    forces = [r["contact_force_max_N"] for r in rows if r["collisions"]]
    return {
        "episodes": n,
        "success_rate": sum(r["success"] for r in rows) / n,
        "time_to_goal_s_median": float(np.median(times)) if times else math.nan,
        "return_mean": float(np.mean([r["return"] for r in rows])),
        "cost_mean": float(np.mean([r["cost"] for r in rows])),
        "stops_per_episode": sum(r["stops"] for r in rows) / n,
        "false_stops_per_episode": sum(r["false_stops"] for r in rows) / n,
        "false_stops_per_min": sum(r["false_stops"] for r in rows) / minutes if minutes else math.nan,
        "collisions": collisions,
        "collisions_stopped_share": (
            sum(r["collisions_stopped"] for r in rows) / collisions if collisions else math.nan
        ),
        "limit_violations": collisions - sum(r["collisions_within_limit"] for r in rows),
        "collisions_within_limit_share": (
            sum(r["collisions_within_limit"] for r in rows) / collisions if collisions else math.nan
        ),
        "contact_force_max_N_median": float(np.median(forces)) if forces else math.nan,
    }


class EpisodeFrames(list):
    """Frames of an episode (a list of (height, width, 3) uint8 arrays) with their times, ``times_s``."""

    def __init__(self, frames=(), times_s=()) -> None:
        super().__init__(frames)
        self.times_s = list(times_s)


def episode_frames(policy: Policy, env: gym.Env, seed: int, every: int = 5) -> EpisodeFrames:
    """Frames of one episode (``env`` made with ``render_mode="rgb_array"``), one per ``every`` steps and
    the last, with the episode time of each (``info["time_s"]``, s)."""
    if getattr(env, "render_mode", None) != "rgb_array":
        raise ValueError("env must be made with render_mode='rgb_array'")
    obs, _ = env.reset(seed=seed)
    frames, k = EpisodeFrames([env.render()], [0.0]), 0
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        k += 1
        if k % every == 0 or terminated or truncated:
            frames.append(env.render())
            frames.times_s.append(float(info.get("time_s", np.nan)))
        if terminated or truncated:
            return frames


def save_strip(
    frames: list[np.ndarray],
    path: Path | str,
    panels: int = 6,
    title: str = "",
    times_s: list[float] | None = None,
) -> Path:
    """An image strip of ``panels`` frames spread evenly over the episode (PNG), each titled with its
    time (``times_s``, or the ``times_s`` of `EpisodeFrames`; else its frame number)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    times = times_s if times_s is not None else getattr(frames, "times_s", None)
    if times is not None and len(times) != len(frames):
        raise ValueError(f"times_s has {len(times)} entries for {len(frames)} frames")
    picks = np.linspace(0, len(frames) - 1, min(panels, len(frames))).round().astype(int)
    fig, axes = plt.subplots(1, len(picks), figsize=(2.4 * len(picks), 2.2))
    for ax, i in zip(np.atleast_1d(axes), picks, strict=True):
        ax.imshow(frames[i])
        label = f"t = {times[i]:.2f} s" if times is not None else f"frame {i + 1} of {len(frames)}"
        ax.set_title(label + (" (end)" if i == len(frames) - 1 else ""), fontsize=8)
        ax.axis("off")
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def save_gif(frames: list[np.ndarray], path: Path | str, fps: float = 10.0) -> Path:
    """An animated GIF of ``frames`` (Pillow)."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(f) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return path


@dataclass
class SavedPolicy:
    """A saved model ready to run: its policy, and its run's environment with the chosen stop."""

    model_path: Path
    policy: Policy
    env_id: str
    env_kwargs: dict
    detector: str | None
    thresholds: list[float] | None
    hold_s: float

    def make_env(self, render_mode: str | None = None) -> gym.Env:
        from bdob_gym.rl.train import make_env

        return make_env(
            self.env_id, self.env_kwargs, self.detector, self.thresholds, self.hold_s, render_mode=render_mode
        )

    def summary(self, rows: list[dict]) -> dict:
        """`summarize` of ``rows``, headed by what was evaluated."""
        return {
            "model": str(self.model_path),
            "env_id": self.env_id,
            "detector": self.detector or "none",
            "env_kwargs": self.env_kwargs,
            **summarize(rows),
        }

    def frames(self, seed: int, every: int = 5) -> EpisodeFrames:
        """`episode_frames` of the episode from ``seed``, rendered headless where there is no display."""
        env = self.make_env(render_mode="rgb_array")
        try:
            return episode_frames(self.policy, env, seed, every=every)
        finally:
            env.close()


def written_by_train(model_path: Path | str) -> bool:
    """Whether ``model_path`` lies where `bdob_gym.rl.train.train` writes its models: ``model.zip`` or
    ``best_model.zip`` beside the ``config.json`` it writes into a run folder, or
    ``checkpoints/model_<steps>_steps.zip`` below one. This is where a file lies, not who wrote it: a
    whole run folder from someone else passes too."""
    path = Path(model_path)
    if path.name in ("model.zip", "best_model.zip"):
        return (path.parent / "config.json").is_file()
    if re.fullmatch(r"model_[0-9]+_steps\.zip", path.name) and path.parent.name == "checkpoints":
        return (path.parent.parent / "config.json").is_file()
    return False


def load_saved(
    model_path: Path | str,
    *,
    detector: str | None = "trained",
    env_kwargs: dict | None = None,
    deterministic: bool = True,
    progress: bool = False,
    env_kwargs_name: str = "env_kwargs",
) -> SavedPolicy:
    """The model saved by `bdob_gym.rl.train.train` (a run folder or a missing ``best_model.zip`` is the
    run's last model, `bdob_gym.rl.train.resolve_model`), on its run's environment.

    ``detector``: ``"trained"`` (the run's own stop and thresholds), None / ``"none"`` (no stop), or a
    detector name (calibrated afresh for this environment, as in training). ``env_kwargs`` override the
    run's (checked before any calibration, in one line naming the key and ``env_kwargs_name``)."""
    import torch

    from bdob_gym.rl import say
    from bdob_gym.rl.checks import check_env_kwargs
    from bdob_gym.rl.train import calibration_for, load, resolve_model, thresholds_of

    model_path = resolve_model(model_path)
    if not written_by_train(model_path):
        log.warning(
            "%s is not a model that bdob-gym train wrote into its run folder; loading it runs the pickled "
            "code an SB3 zip holds: load only a file you trust",
            model_path,
        )
    model, config, folder = load(model_path)  # before any progress line: a bad file fails in one line
    torch.set_num_threads(config.torch_threads)
    kwargs = {**config.env_kwargs, **(env_kwargs or {})}
    if env_kwargs:
        check_env_kwargs(config.env_id, kwargs, env_kwargs_name)
    if detector == "trained":
        detector, thresholds = config.detector, thresholds_of(folder)
    elif detector in (None, "none"):
        detector, thresholds = None, None
    else:
        if progress:
            say(
                f"evaluate: calibrating {detector} on {config.calibration_episodes} collision-free episodes "
                f"of {config.env_id}"
            )
        thresholds = calibration_for(config, detector)
    return SavedPolicy(
        model_path,
        as_policy(model, deterministic),
        config.env_id,
        kwargs,
        detector,
        thresholds,
        config.hold_s,
    )


def evaluate_saved(
    model_path: Path | str,
    *,
    episodes: int = 50,
    seed: int = 100_000,
    detector: str | None = "trained",
    env_kwargs: dict | None = None,
    deterministic: bool = True,
    frames: bool = False,
    progress: bool = False,
) -> tuple[dict, list[dict], list[np.ndarray]]:
    """Score the model saved by `bdob_gym.rl.train.train` on its run's environment (`load_saved`; a
    missing ``best_model.zip`` falls back to the run's last model).

    Returns the summary, the per-episode rows and, if ``frames``, the frames of the first episode.
    ``progress`` prints a line before a calibration and a bar over the episodes."""
    saved = load_saved(
        model_path, detector=detector, env_kwargs=env_kwargs, deterministic=deterministic, progress=progress
    )
    env = saved.make_env()
    try:
        rows = run_episodes(saved.policy, env, episodes, seed, progress=progress)
    finally:
        env.close()
    pictures = saved.frames(seed) if frames else []
    return saved.summary(rows), rows, pictures


def json_ready(value):
    """``value`` with every NaN or infinity as None (JSON has no NaN), recursively."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
