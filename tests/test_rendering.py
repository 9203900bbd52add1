"""Pictures of an episode without a display: the backend chosen by itself, a light background, the
shipped arms drawn by their collision hulls, and collision geoms that would show through visual meshes
hidden."""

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


def test_frames_have_a_light_background_and_show_the_shipped_arms_collision_hulls():
    env = gym.make("bdob_gym/PandaReach-v0", render_mode="rgb_array", render_size=(80, 60))
    env.reset(seed=0)
    frame = env.render()
    renderer = env.unwrapped._renderer
    model = renderer.model
    env.close()
    assert tuple(frame[0, 0]) == rendering.BACKGROUND  # the top corner sees no geometry
    assert frame.mean() > 120  # not a dark arm on black
    # the shipped panda has no visual meshes: its collision hulls are the picture, none hidden
    arm = np.isin(model.geom_bodyid, [model.body(f"link{i}").id for i in range(8)])
    assert arm.sum() == 8 and not renderer.hidden[arm].any()
    assert (frame != rendering.BACKGROUND).any(axis=2).mean() > 0.02  # the arm covers part of the frame


HIDDEN_XML = """
<mujoco>
  <worldbody>
    <body name="link">
      <geom name="visual" type="box" size="0.1 0.1 0.1" group="1" contype="0" conaffinity="0"/>
      <geom name="collision" type="box" size="0.09 0.09 0.09" group="0"/>
    </body>
    <body name="part" pos="0.5 0 0">
      <geom name="part" type="sphere" size="0.05" group="0"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_collision_geoms_inside_visual_meshes_are_hidden():
    # an arm with visual meshes (robosuite's own files, a user's MJCF): the collision geom of a body
    # that has visual geoms would show through them in speckles; a body with only collision geoms shows
    import mujoco

    model = mujoco.MjModel.from_xml_string(HIDDEN_XML)
    renderer = rendering.ArmRenderer(model, (32, 24))
    try:
        hidden = {model.geom(g).name for g in np.flatnonzero(renderer.hidden)}
    finally:
        renderer.close()
    assert hidden == {"collision"}
