"""libmujoco's C API as the compiled kernels call it (numba through ctypes): the shared library, the
functions they call (`mj_step` and the rest, each bound once) and the byte layout of the structs they read
(`_layout`, read from `mujoco.introspect` and checked against the Python bindings; `LayoutError` where a
MuJoCo's layout is not one this package knows), with loads of a word at an address (`_load_i32`, ...).
What differs between MuJoCo releases on the Python side is `bdob_gym.simulation.mujoco_versions`."""

from __future__ import annotations

import ctypes
import glob
import os

import mujoco
import numpy as np
from numba import types
from numba.extending import intrinsic


def _load_lib() -> ctypes.CDLL:
    paths = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    if not paths:
        raise ImportError("libmujoco shared library not found next to the mujoco package")
    return ctypes.CDLL(paths[-1])


_lib = _load_lib()
_vp = ctypes.c_void_p


def _fn(name: str, argtypes: list, restype=None):
    f = getattr(_lib, name)
    f.argtypes, f.restype = argtypes, restype
    return f


mj_step = _fn("mj_step", [_vp, _vp])
mj_kinematics = _fn("mj_kinematics", [_vp, _vp])
mj_comPos = _fn("mj_comPos", [_vp, _vp])
mj_makeM = _fn("mj_makeM", [_vp, _vp])
mj_comVel = _fn("mj_comVel", [_vp, _vp])
mj_rne = _fn("mj_rne", [_vp, _vp, ctypes.c_int, _vp])
mj_fullM = _fn("mj_fullM", [_vp, _vp, _vp])  # (m, dst, qM) to 3.9, (m, d, dst) from 3.10: mujoco_versions

mj_contactForce = _fn("mj_contactForce", [_vp, _vp, ctypes.c_int, _vp])
mj_mulJacTVec = _fn("mj_mulJacTVec", [_vp, _vp, _vp, _vp])
mj_jac = _fn("mj_jac", [_vp, _vp, _vp, _vp, _vp, ctypes.c_int])
mj_geomDistance = _fn(
    "mj_geomDistance", [_vp, _vp, ctypes.c_int, ctypes.c_int, ctypes.c_double, _vp], ctypes.c_double
)
mj_copyData = _fn("mj_copyData", [_vp, _vp, _vp], _vp)

_PRIMITIVES = {
    "int": ctypes.c_int,
    "mjtNum": ctypes.c_double,
    "mjtSize": ctypes.c_int64,
    "size_t": ctypes.c_size_t,
    "uintptr_t": ctypes.c_size_t,
    "uint64_t": ctypes.c_uint64,
    "mjtBool": ctypes.c_bool,
    "mjtByte": ctypes.c_ubyte,
    "float": ctypes.c_float,
}


def _ctype(decl, structs, cache):
    kind = type(decl).__name__
    if kind == "PointerType":
        return ctypes.c_void_p
    if kind == "ArrayType":
        inner = _ctype(decl.inner_type, structs, cache)
        return inner * int(np.prod(decl.extents))
    if decl.name in _PRIMITIVES:
        return _PRIMITIVES[decl.name]
    return _struct(decl.name, structs, cache)


def _struct(name, structs, cache, upto=None):
    """A ctypes mirror of MuJoCo struct ``name`` (its fields up to and including ``upto``, if given)."""
    key = (name, upto)
    if key not in cache:
        fields = []
        for f in structs[name].fields:
            fields.append((f.name, _ctype(f.type, structs, cache)))
            if f.name == upto:
                break
        cache[key] = type(name, (ctypes.Structure,), {"_fields_": fields})
    return cache[key]


class LayoutError(ImportError):
    """The installed MuJoCo's struct layout is not the one the compiled contact phase reads (one line)."""


def _layout(structs: dict | None = None) -> np.ndarray:
    """Byte offsets: [ncon, nefc, contact, efc_type, efc_force] in mjData, [sizeof, pos, frame, geom1,
    geom2, efc_address] in mjContact, [opt.timestep] in mjModel, laid out from ``structs`` (default
    ``mujoco.introspect``'s) and checked against the Python bindings on a model with two contacts.

    Raises `LayoutError`, in one line naming the MuJoCo version and the first field that disagrees, where
    the layout cannot be read or the bindings disagree with it: the kernels would read wrong memory."""
    version = mujoco.__version__

    def fail(what: str) -> LayoutError:
        return LayoutError(
            f"bdob_gym.simulation.compiled: MuJoCo {version}'s struct layout is not one the compiled "
            f"contact phase knows ({what}); bdob-gym supports mujoco 3.3.7 to 4.x"
        )

    try:
        if structs is None:
            from mujoco.introspect import structs as introspect

            structs = introspect.STRUCTS
        cache: dict = {}
        data_t = _struct("mjData", structs, cache)
        contact_t = _struct("mjContact", structs, cache)
        model_t = _struct("mjModel", structs, cache, upto="opt")
        option_t = _struct("mjOption", structs, cache)
        d_off = [getattr(data_t, f).offset for f in ("ncon", "nefc", "contact", "efc_type", "efc_force")]
        c_off = [ctypes.sizeof(contact_t)] + [
            getattr(contact_t, f).offset for f in ("pos", "frame", "geom1", "geom2", "efc_address")
        ]
        m_off = [model_t.opt.offset + option_t.timestep.offset]
    except Exception as exc:
        raise fail(f"mujoco.introspect does not describe it: {type(exc).__name__}: {exc}") from None
    layout = np.array(d_off + c_off + m_off, dtype=np.int64)
    xml = """<mujoco><worldbody><geom name="a" type="sphere" size="0.1" pos="0 0 0"/>
      <body><joint type="slide" axis="1 0 0"/><geom name="b" type="sphere" size="0.1" pos="0.15 0 0"/></body>
      <body><joint type="slide" axis="0 1 0"/><geom name="c" type="sphere" size="0.1" pos="0 0.15 0"/></body>
      </worldbody><contact><pair geom1="a" geom2="b" condim="1"/><pair geom1="c" geom2="a" condim="3"/>
      </contact></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    if data.ncon != 2 or not data.nefc > data.ncon:
        raise fail(
            f"the check model has {data.ncon} contacts and {data.nefc} constraint rows, not 2 and more"
        )
    base = data._address

    def word(off, ctype):
        return ctype.from_address(base + int(off)).value

    contact = data.contact
    dist = contact.dist.ctypes.data
    checks = (
        ("mjData.ncon", lambda: word(layout[0], ctypes.c_int) == data.ncon),
        ("mjData.nefc", lambda: word(layout[1], ctypes.c_int) == data.nefc),
        ("mjData.contact", lambda: word(layout[2], ctypes.c_size_t) == dist),
        ("mjData.efc_type", lambda: word(layout[3], ctypes.c_size_t) == data.efc_type.ctypes.data),
        ("mjData.efc_force", lambda: word(layout[4], ctypes.c_size_t) == data.efc_force.ctypes.data),
        ("sizeof(mjContact)", lambda: contact.pos.strides[0] == layout[5]),
        ("mjContact.pos", lambda: contact.pos.ctypes.data - dist == layout[6]),
        ("mjContact.frame", lambda: contact.frame.ctypes.data - dist == layout[7]),
        ("mjContact.geom1", lambda: contact.geom1.ctypes.data - dist == layout[8]),
        ("mjContact.geom2", lambda: contact.geom2.ctypes.data - dist == layout[9]),
        ("mjContact.efc_address", lambda: contact.efc_address.ctypes.data - dist == layout[10]),
    )
    for what, check in checks:
        if not check():
            raise fail(f"{what} is not where mujoco.introspect puts it")
    model.opt.timestep = 0.0123
    if ctypes.c_double.from_address(model._address + int(layout[11])).value != 0.0123:
        raise fail("mjModel.opt.timestep is not where mujoco.introspect puts it")
    return layout


def _loader(nbtype):
    @intrinsic
    def load(typingctx, addr):
        if not isinstance(addr, types.Integer):
            return None

        def codegen(context, builder, signature, args):
            pointer = builder.inttoptr(args[0], context.get_value_type(nbtype).as_pointer())
            return builder.load(pointer)

        return nbtype(addr), codegen

    return load


_load_i32 = _loader(types.int32)
_load_i64 = _loader(types.int64)
_load_f64 = _loader(types.float64)
