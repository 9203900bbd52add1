"""RL with collision-safe stops: the velocity interface, the safety statistics, and short SB3 runs that
train, checkpoint, resume, load, evaluate and render (extra ``rl``)."""

import json
import os

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest

from bdob_gym.envs import SafetyStop, calibrate_stop
from bdob_gym.envs.reach import VelocityReference

pytest.importorskip("stable_baselines3")

from bdob_gym.cli import main
from bdob_gym.rl import evaluate as rl_evaluate
from bdob_gym.rl.train import TrainConfig, load, train

TINY_PPO = {"n_steps": 64, "batch_size": 64, "n_epochs": 2}


def test_velocity_reference_limits_acceleration_and_brakes_before_the_joint_limit():
    a_max = np.array([2.0, 8.0])
    ref = VelocityReference(np.zeros(2), np.array([-1.0, -1.0]), np.array([0.5, 1.0]), a_max)
    ref.velocity = np.array([3.0, -3.0])  # toward the upper limit of joint 1, the lower of joint 2
    qs, vs, accs = [], [], []
    for k in range(1, 3001):
        q, v, a = ref.sample(k * 1e-3)
        qs.append(q.copy()), vs.append(v.copy()), accs.append(a.copy())
    qs, vs, accs = map(np.array, (qs, vs, accs))
    assert np.all(np.abs(accs) <= a_max + 1e-9)
    assert np.all(qs[:, 0] <= 0.5) and np.all(qs[:, 1] >= -1.0)
    # it arrives at the limits and stops there, without a velocity jump at the limit
    assert qs[-1, 0] == pytest.approx(0.5, abs=1e-3) and qs[-1, 1] == pytest.approx(-1.0, abs=1e-3)
    assert np.max(np.abs(np.diff(vs, axis=0))) <= np.max(a_max) * 1e-3 + 1e-9
    assert np.abs(vs[-1]).max() < 0.1
    # the integral of the reported velocity is the reported position (q'' and q' are consistent)
    np.testing.assert_allclose(np.cumsum(vs[:, 1]) * 1e-3, qs[:, 1], atol=0.01)


def test_the_safety_stop_answers_collisions_and_counts_them():
    """Standing in the way of people (contacts at 2 per second), a calibrated bdob stops the arm on
    collisions; the statistics stay consistent."""
    detector = calibrate_stop("bdob", "bdob_gym/PandaReach-v0", episodes=1, seed=0)
    env = SafetyStop(gym.make("bdob_gym/PandaReach-v0", contacts=2.0), detector)
    _, info = env.reset(seed=3)
    for _ in range(150):
        _, _, terminated, truncated, info = env.step(np.zeros(7, dtype=np.float32))
        if terminated or truncated:
            break
    assert info["collisions"] >= 2
    assert 1 <= info["collisions_stopped"] <= info["collisions"]
    assert 0 <= info["collisions_within_limit"] <= info["collisions"]
    assert info["stops"] >= info["collisions_stopped"] + info["false_stops"]
    assert info["contact_force_max"] > 0


def test_calibration_sets_thresholds_above_the_collision_free_peak_and_sees_no_fault():
    """Thresholds are 25 % above the calibration episodes' peak; every sample reaches the detector once,
    in order (a repeated time stamp would be a sensor fault and stop the arm)."""
    from bdob_gym import detectors
    from bdob_gym.envs.safety import calibration_recordings

    recordings = calibration_recordings("bdob_gym/PandaReach-v0", episodes=1, seed=0)
    assert len(recordings) == 1 and np.all(np.diff(recordings[0].t) > 0)
    detector = calibrate_stop("bdob", "bdob_gym/PandaReach-v0", episodes=1, seed=0)
    peak = detectors.calibration.peak_signal(detectors.make("bdob", "panda"), recordings)
    np.testing.assert_allclose(detector.stop.thresholds, np.maximum(1.25 * peak, 1e-3))
    env = SafetyStop(gym.make("bdob_gym/PandaReach-v0", contacts="off"), detector)
    env.reset(seed=5)
    for _ in range(10):
        env.step(np.zeros(7, dtype=np.float32))
    assert env.unwrapped.stop_monitor.faults == 0


def test_train_checkpoints_resumes_loads_and_evaluates(tmp_path):
    out = tmp_path / "run"
    code = main(
        [
            "train", "--algo", "ppo", "--timesteps", "128", "--n-envs", "2", "--vec-env", "dummy",
            "--detector", "rob", "--calibration-episodes", "1", "--algo-kwargs", json.dumps(TINY_PPO),
            "--eval-freq", "128",
            "--eval-episodes", "1", "--checkpoint-freq", "128", "--out", str(out), "--quiet",
            "--env-kwargs", json.dumps({"contacts": 0.5, "max_episode_steps": 40}),
        ]
    )  # fmt: skip
    assert code == 0
    for name in ("config.json", "calibration.json", "model.zip", "best_model.zip", "eval.csv"):
        assert (out / name).is_file(), name
    progress = pd.read_csv(out / "logs" / "progress.csv")
    assert "time/total_timesteps" in progress and "eval/success_rate" in progress
    assert list(pd.read_csv(out / "eval.csv")["timesteps"]) == [128]
    assert len(list((out / "monitor").glob("*.monitor.csv"))) == 2
    assert list((out / "logs").glob("events.out.tfevents.*"))  # TensorBoard
    # an existing run is never overwritten; resume continues from the checkpoint to the new total
    config = TrainConfig.from_dict(json.loads((out / "config.json").read_text()))
    with pytest.raises(FileExistsError):
        train(config, out, progress=False)
    monitored = sum(len(pd.read_csv(f, skiprows=1)) for f in (out / "monitor").glob("*.monitor.csv"))
    config.timesteps = 256
    model = train(config, out, resume=True, progress=False)
    assert model.num_timesteps == 256
    assert list(pd.read_csv(out / "eval.csv")["timesteps"]) == [128, 256]
    # nothing of the first part is lost: its episodes and its log stay, the resumed part adds its own
    monitor = [pd.read_csv(f, skiprows=1) for f in (out / "monitor").glob("*.monitor.csv")]
    assert monitored >= 2 and sum(len(m) for m in monitor) >= monitored + 2
    assert sum(m["l"].sum() for m in monitor) >= 2 * (128 - 2 * 40)  # each part, less unfinished episodes
    assert len(pd.read_csv(out / "logs" / "progress.csv")) == len(progress)
    assert (out / "logs" / "resumed_at_128" / "progress.csv").is_file()
    # load and evaluate, with the trained stop, without a stop, and with another detector
    loaded, loaded_config, folder = load(out / "model.zip")
    assert loaded_config.detector == "rob" and folder == out and loaded.num_timesteps == 256
    summary, rows, frames = rl_evaluate.evaluate_saved(out / "model.zip", episodes=2, seed=7)
    assert summary["detector"] == "rob" and len(rows) == 2 and frames == []
    assert 0.0 <= summary["success_rate"] <= 1.0 and summary["episodes"] == 2
    again, _, _ = rl_evaluate.evaluate_saved(out / "model.zip", episodes=2, seed=7)
    assert again == summary  # same seeds, deterministic policy: same episodes
    none, _, _ = rl_evaluate.evaluate_saved(out / "model.zip", episodes=2, seed=7, detector="none")
    assert none["detector"] == "none" and none["stops_per_episode"] == 0
    code = main(
        [
            "evaluate", str(out / "model.zip"), "--episodes", "1", "--detector", "bdob",
            "--json", str(tmp_path / "s.json"), "--csv", str(tmp_path / "r.csv"),
        ]
    )  # fmt: skip
    assert code == 0 and json.loads((tmp_path / "s.json").read_text())["detector"] == "bdob"
    assert len(pd.read_csv(tmp_path / "r.csv")) == 1


def test_training_with_the_same_seed_is_reproducible(tmp_path):
    def parameters(folder, seed):
        config = TrainConfig(
            algo="ppo", timesteps=128, n_envs=2, vec_env="dummy", seed=seed, detector=None,
            algo_kwargs=TINY_PPO, eval_freq=0, checkpoint_freq=0,
        )  # fmt: skip
        model = train(config, tmp_path / folder, progress=False)
        return np.concatenate([p.detach().numpy().ravel() for p in model.policy.parameters()])

    a, b, c = parameters("a", 0), parameters("b", 0), parameters("c", 1)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_bad_training_configuration_names_the_field():
    with pytest.raises(ValueError, match="algo"):
        TrainConfig(algo="dqn")
    with pytest.raises(ValueError, match="n_envs"):
        TrainConfig(n_envs=0)
    with pytest.raises(ValueError, match="detector"):
        TrainConfig(detector="nope")
    with pytest.raises(ValueError, match="env_id"):
        TrainConfig(env_id="bdob_gym/Nope-v0")


def test_episode_pictures(tmp_path):
    os.environ.setdefault("MUJOCO_GL", "egl")
    env = gym.make("bdob_gym/PandaReach-v0", render_mode="rgb_array", render_size=(96, 64))
    frames = rl_evaluate.episode_frames(lambda obs: np.zeros(7, dtype=np.float32), env, seed=0, every=50)
    env.close()
    assert len(frames) >= 4 and frames[0].shape == (64, 96, 3) and frames[0].std() > 1.0
    strip = rl_evaluate.save_strip(frames, tmp_path / "strip.png", panels=3)
    gif = rl_evaluate.save_gif(frames, tmp_path / "episode.gif")
    from PIL import Image

    assert Image.open(strip).size[0] > Image.open(strip).size[1]
    # Pillow merges identical consecutive frames (the shipped arms' plain hulls can render a still arm
    # pixel for pixel) and adds up their durations: the GIF lasts one frame period per frame
    animation = Image.open(gif)
    durations = []
    for i in range(animation.n_frames):
        animation.seek(i)
        durations.append(animation.info["duration"])
    assert 2 <= animation.n_frames <= len(frames) and sum(durations) == 100 * len(frames)


TINY_ARGS = [
    "--algo", "ppo", "--timesteps", "128", "--n-envs", "2", "--vec-env", "dummy", "--detector", "none",
    "--algo-kwargs", json.dumps(TINY_PPO), "--eval-freq", "0", "--checkpoint-freq", "64", "--quiet",
    "--env-kwargs", json.dumps({"max_episode_steps": 40}),
]  # fmt: skip


def _one_error(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bdob-gym: error:"), err
    return lines[0]


def test_unknown_or_bad_keyword_arguments_fail_before_anything_starts(tmp_path, capsys):
    out = tmp_path / "run"
    for flag, text, key in (
        ("--algo-kwargs", '{"learning_rat": 0.001}', "'learning_rat'"),
        ("--env-kwargs", '{"contact": 0.2}', "'contact'"),
        ("--algo-kwargs", '{"seed": 3}', "'seed'"),  # set by training itself (--seed)
    ):
        assert main(["train", flag, text, "--out", str(out)]) == 2
        line = _one_error(capsys)
        assert flag in line and key in line, line
    assert "did you mean learning_rate" in _run_error(
        capsys, ["train", "--algo-kwargs", '{"learning_rat": 1}']
    )
    # a bad value fails with the environment's own message, still before any calibration
    line = _run_error(capsys, ["train", "--env-kwargs", '{"contacts": "bogus"}', "--out", str(out)])
    assert "--env-kwargs" in line and "bogus" in line
    assert not out.exists()
    with pytest.raises(ValueError, match="algo_kwargs: SAC takes no argument 'n_epochs'"):
        train(TrainConfig(algo="sac", algo_kwargs={"n_epochs": 2}), out, progress=False)
    assert not out.exists()


def _run_error(capsys, argv: list[str]) -> str:
    assert main(argv) == 2
    return _one_error(capsys)


def test_a_failed_run_does_not_block_its_folder_and_results_are_never_overwritten_unasked(tmp_path, capsys):
    out = tmp_path / "run"
    config = TrainConfig(**{**json.loads(json.dumps(TrainConfig().to_dict())), "timesteps": 128})
    out.mkdir()
    (out / "config.json").write_text(json.dumps(config.to_dict()))  # what a run failed while calibrating left
    (out / "calibration.json").write_text("{}")
    (out / "notes.txt").write_text("mine")
    assert main(["train", *TINY_ARGS, "--out", str(out)]) == 0
    assert "stopped before saving anything; starting it over" in capsys.readouterr().err
    assert (out / "model.zip").is_file() and not (out / "calibration.json").exists()  # no stop: none
    # a finished run is refused in one line naming both ways on; --overwrite starts over, --resume goes on
    line = _run_error(capsys, ["train", *TINY_ARGS, "--out", str(out)])
    assert "holds a finished run" in line and "--resume" in line and "--overwrite" in line
    (out / "model.zip").unlink()
    line = _run_error(capsys, ["train", *TINY_ARGS, "--out", str(out)])
    assert "unfinished run (last checkpoint at 128 steps)" in line
    assert main(["train", *TINY_ARGS, "--out", str(out), "--overwrite"]) == 0
    assert (out / "model.zip").is_file() and (out / "notes.txt").read_text() == "mine"
    with pytest.raises(SystemExit):
        main(["train", *TINY_ARGS, "--out", str(out), "--overwrite", "--resume"])
    capsys.readouterr()

    # no evaluation ran (--eval-freq 0): best_model.zip, or the folder, is the last model (rl-zoo's way)
    assert not (out / "best_model.zip").exists()
    summary, rows, _ = rl_evaluate.evaluate_saved(out / "best_model.zip", episodes=1, seed=3)
    assert summary["model"] == str(out / "model.zip") and len(rows) == 1
    assert rl_evaluate.evaluate_saved(out, episodes=1, seed=3)[0] == summary
    (out / "model.zip").unlink()
    summary, _, _ = rl_evaluate.evaluate_saved(out / "best_model.zip", episodes=1, seed=3)
    assert summary["model"] == str(out / "checkpoints" / "model_128_steps.zip")
    for checkpoint in (out / "checkpoints").glob("*.zip"):
        checkpoint.unlink()
    with pytest.raises(FileNotFoundError, match="best_model.zip does not exist"):
        rl_evaluate.evaluate_saved(out / "best_model.zip", episodes=1)
    assert "using " + str(out / "model.zip") in capsys.readouterr().err  # each fallback is told
    line = _run_error(capsys, ["evaluate", str(out / "best_model.zip")])
    assert "does not exist" in line


def test_evaluate_writes_valid_json_before_rendering(tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    assert main(["train", *TINY_ARGS, "--out", str(out)]) == 0
    capsys.readouterr()
    summary_path, rows_path = tmp_path / "s.json", tmp_path / "rows.csv"
    argv = [
        "evaluate", str(out / "model.zip"), "--episodes", "1", "--env-kwargs", '{"contacts": "off"}',
        "--json", str(summary_path), "--csv", str(rows_path), "--quiet",
    ]  # fmt: skip
    assert main(argv) == 0
    text = summary_path.read_text()

    def no_constants(name):
        raise AssertionError(f"{name} is not JSON")

    summary = json.loads(text, parse_constant=no_constants)
    assert summary["collisions"] == 0 and summary["collisions_stopped_share"] is None
    assert json.loads(capsys.readouterr().out, parse_constant=no_constants) == summary
    # rendering that fails: one line naming the backend, with the numbers already written
    summary_path.unlink()

    def broken(self, seed, every=5):
        raise RuntimeError("no GL context")

    monkeypatch.setattr(rl_evaluate.SavedPolicy, "frames", broken)
    line = _run_error(capsys, [*argv, "--strip", str(tmp_path / "strip.png")])
    assert "rendering failed" in line and "MUJOCO_GL" in line and str(summary_path) in line
    assert json.loads(summary_path.read_text())["episodes"] == 1
    line = _run_error(
        capsys, ["evaluate", str(out / "model.zip"), "--env-kwargs", '{"contact": 0.2}', "--quiet"]
    )
    assert "--env-kwargs" in line and "'contact'" in line


def test_evaluate_renders_without_a_display_and_without_mujoco_gl(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "run"
    assert main(["train", *TINY_ARGS, "--out", str(out)]) == 0
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    strip, gif, summary = tmp_path / "strip.png", tmp_path / "episode.gif", tmp_path / "s.json"
    argv = ["evaluate", str(out / "model.zip"), "--episodes", "1", "--strip", str(strip), "--gif", str(gif)]
    done = subprocess.run(
        [sys.executable, "-m", "bdob_gym", *argv, "--json", str(summary)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "Traceback" not in done.stderr
    assert "evaluate: rendering" in done.stderr  # progress lines, before and around the bar
    from PIL import Image

    assert Image.open(strip).size[0] > Image.open(strip).size[1] and Image.open(gif).n_frames >= 2
    assert json.loads(summary.read_text())["episodes"] == 1
