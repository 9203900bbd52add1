"""What differs between the MuJoCo releases bdob-gym runs on (3.9 to 4.x in CI; 3.3.7 loads), in one place.

- The dense inertia matrix: up to 3.9 ``mj_fullM(m, dst, M)`` expands ``MjData.qM``; from 3.10 on it is
  ``mj_fullM(m, d, dst)`` (reading the CSR ``MjData.M``), and MuJoCo 4 has no ``MjData.qM``.
  `full_inertia` is the Python form, `fullm_pointers` the two arguments after ``m`` of libmujoco's C
  function for the compiled kernels (`bdob_gym.simulation.compiled`). Which signature the installed MuJoCo has
  is read from ``mujoco.introspect``, its own description of its C API; an unknown one raises, in one line.
- ``mj_copyData`` has Python bindings in recent releases only (not in 3.3.7): `copy_data` calls libmujoco's
  C function where they are absent.
- Enums: on MuJoCo 4 ``enum == numpy integer`` is False (and so is ``numpy integer in (enum, ...)``), so
  the package compares model fields with ``int(enum member)`` (`DISABLE_CONTACT`: the contact bit of
  ``opt.disableflags``).
"""

from __future__ import annotations

import mujoco
import numpy as np


def _fullm_form() -> str:
    """'qM' for ``mj_fullM(m, dst, M)``, 'data' for ``mj_fullM(m, d, dst)``."""
    try:
        from mujoco.introspect import functions

        names = tuple(p.name for p in functions.FUNCTIONS["mj_fullM"].parameters)
    except Exception as exc:  # pragma: no cover - a MuJoCo without introspect or mj_fullM
        raise ImportError(
            f"bdob_gym: MuJoCo {mujoco.__version__} does not describe mj_fullM in mujoco.introspect ({exc!r})"
        ) from None
    forms = {("m", "dst", "M"): "qM", ("m", "d", "dst"): "data"}
    if names not in forms:
        raise ImportError(
            f"bdob_gym: MuJoCo {mujoco.__version__} has mj_fullM({', '.join(names)}), a signature bdob-gym "
            "does not know (it knows mj_fullM(m, dst, M) up to 3.9 and mj_fullM(m, d, dst) from 3.10)"
        )
    return forms[names]


FULLM_FORM = _fullm_form()

DISABLE_CONTACT = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)


def full_inertia(model: mujoco.MjModel, data: mujoco.MjData, out: np.ndarray | None = None) -> np.ndarray:
    """The dense joint-space inertia matrix (nv x nv) of ``data``'s last ``mj_makeM`` (e.g. by
    ``mj_forward``/``mj_inverse``), into ``out`` if given (C-contiguous float64)."""
    if out is None:
        out = np.zeros((model.nv, model.nv))
    if FULLM_FORM == "data":
        mujoco.mj_fullM(model, data, out)
    else:
        mujoco.mj_fullM(model, out, data.qM)
    return out


def fullm_pointers(data: mujoco.MjData, dense: np.ndarray) -> np.ndarray:
    """The second and third arguments of libmujoco's ``mj_fullM`` that expand ``data``'s inertia into
    ``dense`` (whose memory must outlive their use), as two addresses."""
    if FULLM_FORM == "data":
        pair = (data._address, dense.ctypes.data)
    else:
        pair = (dense.ctypes.data, data.qM.ctypes.data)
    return np.array(pair, dtype=np.int64)


def copy_data(dest: mujoco.MjData, model: mujoco.MjModel, src: mujoco.MjData) -> None:
    """``mj_copyData(dest, model, src)``: ``src``'s state into ``dest``, in place (its arrays stay where
    they are)."""
    if hasattr(mujoco, "mj_copyData"):
        mujoco.mj_copyData(dest, model, src)
        return
    from bdob_gym.simulation.compiled.libmujoco import mj_copyData

    mj_copyData(dest._address, model._address, src._address)


__all__ = ["DISABLE_CONTACT", "FULLM_FORM", "copy_data", "full_inertia", "fullm_pointers"]
