"""Pictures of an episode without a display: the backend chosen by itself, a light background, and the
collision geoms that would show through the visual meshes hidden."""

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np

from bdob_gym.envs import rendering

CODE = """
import os
import gymnasium as gym
import bdob_gym
env = gym.make("bdob_gym/Keti7Reach-v0", render_mode="rgb_array", render_size=(64, 48))
env.reset(seed=0)
frame = env.render()
env.close()
print(os.environ["MUJOCO_GL"], frame.shape, float(frame.std()))
"""


def test_rendering_chooses_egl_itself_where_there_is_no_display():
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    done = subprocess.run([sys.executable, "-c", CODE], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    backend, *_, std = done.stdout.split()
    assert backend == "egl" and "(48, 64, 3)" in done.stdout and float(std) > 1.0


def test_use_headless_gl_leaves_a_chosen_backend_alone(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert not rendering.needs_headless_gl()
    assert rendering.use_headless_gl() == "osmesa" and os.environ["MUJOCO_GL"] == "osmesa"
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.setenv("DISPLAY", ":0")
    assert not rendering.needs_headless_gl()


def test_frames_have_a_light_background_and_no_collision_geoms_showing_through():
    env = gym.make("bdob_gym/PandaReach-v0", render_mode="rgb_array", render_size=(80, 60))
    env.reset(seed=0)
    frame = env.render()
    renderer = env.unwrapped._renderer
    model = renderer.model
    env.close()
    assert tuple(frame[0, 0]) == rendering.BACKGROUND  # the top corner sees no geometry
    assert frame.mean() > 120  # not a dark arm on black
    # robosuite's panda: collision meshes (group 0) inside the visual ones (group 1) are hidden, the
    # body parts of the contacts (their own bodies, group 0) are not
    hidden = renderer.hidden
    assert hidden.any() and not hidden[model.geom_group >= 1].any()
    assert set(np.flatnonzero(hidden)) < set(np.flatnonzero(model.geom_group == 0))
