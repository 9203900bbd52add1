"""Headless ``rgb_array`` rendering of an arm's scene: EGL without a display (`use_headless_gl`), a light
background, a floor and a brighter headlight, so that a dark arm reads well on a page."""

from __future__ import annotations

import os
import sys

import mujoco
import numpy as np

RENDER_MODES = (None, "rgb_array")
BACKGROUND = (232, 236, 242)  # RGB of the pixels no geometry covers (MuJoCo leaves them black)
FLOOR_RGBA = (0.84, 0.83, 0.80, 1.0)
HEADLIGHT = {"ambient": 0.35, "diffuse": 0.55, "specular": 0.2}  # MuJoCo's default: 0.1, 0.4, 0.5
TOP_LIGHT_DIR = (-0.3, 0.2, -1.0)  # a directional light from above, so the floor is not lit at a graze


def needs_headless_gl() -> bool:
    """Linux without a display (no ``DISPLAY``, no ``WAYLAND_DISPLAY``) and no ``MUJOCO_GL`` chosen."""
    return (
        sys.platform.startswith("linux")
        and not os.environ.get("MUJOCO_GL")
        and not os.environ.get("DISPLAY")
        and not os.environ.get("WAYLAND_DISPLAY")
    )


def use_headless_gl() -> str | None:
    """Render through EGL where `needs_headless_gl` (MuJoCo's default, GLFW, needs a display); return
    the backend in use (``MUJOCO_GL``), None for MuJoCo's default.

    MuJoCo reads ``MUJOCO_GL`` once, when it is imported, and an environment imports it long before it
    renders; so besides setting the variable this points MuJoCo's renderer at the EGL context."""
    if needs_headless_gl():
        os.environ["MUJOCO_GL"] = "egl"
        from mujoco import egl

        renderer_module = sys.modules[mujoco.Renderer.__module__]
        renderer_module.gl_context.GLContext = egl.GLContext
    return os.environ.get("MUJOCO_GL") or None


def check_render_mode(render_mode: str | None, render_size: tuple[int, int]) -> tuple[int, int]:
    """Validate the render arguments of an environment; return ``render_size`` as a tuple."""
    if render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
    size = tuple(render_size)
    if len(size) != 2 or not all(isinstance(v, int) and v > 0 for v in size):
        raise ValueError(f"render_size must be (width, height) in pixels, got {render_size!r}")
    return size


class ArmRenderer:
    """An offscreen renderer with a fixed camera on the arm; optional marker spheres (e.g. a goal).

    Created on first use so environments stay picklable and cheap when nobody renders; `close` frees the
    GL context (MuJoCo asks for an explicit close). The scene gets a floor, a brighter headlight and a
    light from above, collision geoms inside visual meshes are hidden, and the background (found by a
    depth pass: the far plane) is painted `BACKGROUND`; the model itself is not changed."""

    def __init__(self, model: mujoco.MjModel, size: tuple[int, int], lookat=(0.0, 0.0, 0.4)) -> None:
        width, height = size
        use_headless_gl()
        self.model = model
        self.renderer = mujoco.Renderer(model, height=height, width=width)
        self.camera = mujoco.MjvCamera()
        self.camera.lookat[:] = lookat
        self.camera.distance, self.camera.azimuth, self.camera.elevation = 1.8, 135.0, -20.0
        # collision geoms drawn inside a body's visual meshes (robosuite: group 0 inside group 1) show
        # through them in speckles: they are made invisible in the picture
        visual_bodies = set(model.geom_bodyid[model.geom_group >= 1].tolist())
        self.hidden = (model.geom_group == 0) & np.isin(model.geom_bodyid, list(visual_bodies))

    def _add_geom(self, kind, size, position, rgba) -> None:
        scene = self.renderer.scene
        if scene.ngeom >= scene.maxgeom:
            return
        mujoco.mjv_initGeom(
            scene.geoms[scene.ngeom],
            kind,
            np.asarray(size, dtype=float),
            np.asarray(position, dtype=float),
            np.eye(3).ravel(),
            np.asarray(rgba, dtype=np.float32),
        )
        scene.ngeom += 1

    def _add_top_light(self) -> None:
        scene = self.renderer.scene
        if scene.nlight >= len(scene.lights):
            return
        light = scene.lights[scene.nlight]
        light.dir[:] = np.asarray(TOP_LIGHT_DIR) / np.linalg.norm(TOP_LIGHT_DIR)
        light.pos[:] = (0.0, 0.0, 3.0)
        light.ambient[:], light.diffuse[:], light.specular[:] = 0.0, 0.45, 0.1
        light.headlight, light.castshadow = 0, 0
        if hasattr(light, "type"):  # MuJoCo >= 3.3.1 names the light's kind; before, a flag
            light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
        else:
            light.directional = 1
        scene.nlight += 1

    def render(self, data: mujoco.MjData, markers: tuple[tuple[np.ndarray, float, tuple], ...] = ()):
        """One frame (height, width, 3) uint8; ``markers`` are (position m, radius m, rgba) spheres."""
        self.renderer.update_scene(data, camera=self.camera)
        scene = self.renderer.scene
        for light in scene.lights[: scene.nlight]:
            if light.headlight:
                for name, value in HEADLIGHT.items():
                    getattr(light, name)[:] = value
        self._add_top_light()
        for geom in scene.geoms[: scene.ngeom]:
            if int(geom.objtype) == int(mujoco.mjtObj.mjOBJ_GEOM) and self.hidden[geom.objid]:
                geom.rgba[3] = 0.0
        self._add_geom(mujoco.mjtGeom.mjGEOM_PLANE, (1.2, 1.2, 0.05), (0.0, 0.0, -0.002), FLOOR_RGBA)
        for position, radius, rgba in markers:
            self._add_geom(mujoco.mjtGeom.mjGEOM_SPHERE, np.full(3, radius), position, rgba)
        frame = self.renderer.render()
        self.renderer.enable_depth_rendering()
        depth = self.renderer.render()
        self.renderer.disable_depth_rendering()
        far = self.model.vis.map.zfar * self.model.stat.extent
        frame[depth >= 0.999 * far] = BACKGROUND
        return frame

    def close(self) -> None:
        self.renderer.close()
