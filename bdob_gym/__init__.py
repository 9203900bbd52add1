"""bdob-gym: a testbed for proprioceptive human-robot collision detection under model error.

Flow of one control step (see docs/design.md): plant (MuJoCo, true parameters) -> sensors -> signals
-> detector (nominal Pinocchio model) -> stop signal -> reaction (controller).

Importing the package writes nothing outside the caller's ``--out`` folders:

- numba's cache goes to ``NUMBA_CACHE_DIR``; unless the user set it, that is
  ``$XDG_CACHE_HOME/bdob-gym/numba`` (``~/.cache/bdob-gym/numba``), not the installed source tree.
- MuJoCo's warnings (e.g. "Nan, Inf or huge value in QACC"), which its default handler appends to
  ``MUJOCO_LOG.TXT`` in the working directory, become Python ``RuntimeWarning``s instead, unless a
  handler was already installed (``mujoco.set_mju_user_warning``). MuJoCo errors are already Python
  exceptions in its bindings and write no log.
"""

import os
import sys
from pathlib import Path

__version__ = "0.1.0"


def _numba_cache_dir() -> None:
    """Point numba's cache at a user cache folder (before numba reads its configuration)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    folder = base / "bdob-gym" / "numba"
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    if "numba" in sys.modules:  # imported before us: its configuration is already read
        sys.modules["numba"].config.CACHE_DIR = str(folder)


def _mujoco_warning(message: str) -> None:
    import warnings

    warnings.warn(f"MuJoCo: {message}", RuntimeWarning, stacklevel=2)


def _install_mujoco_warning(mujoco) -> None:
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_mujoco_warning)


class _MujocoImportHook:
    """Installs `_mujoco_warning` when ``mujoco`` is first imported: importing MuJoCo here would double
    the package's import time, and every simulation imports it anyway."""

    def find_spec(self, name, path=None, target=None):
        if name != "mujoco":
            return None
        import importlib.util

        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_and_install(module):
            exec_module(module)
            _install_mujoco_warning(module)

        spec.loader.exec_module = exec_and_install
        return spec


_numba_cache_dir()
if "mujoco" in sys.modules:
    _install_mujoco_warning(sys.modules["mujoco"])
elif not any(isinstance(f, _MujocoImportHook) for f in sys.meta_path):
    sys.meta_path.insert(0, _MujocoImportHook())

from bdob_gym.registration import register_all as _register_all  # noqa: E402

_register_all()
