"""The two learned models as data: their architecture, their weights in a model file, and their forward
passes, offline (numpy, a whole segment at once) and online (compiled, one sample), which agree to rounding.

**learned_cnn** (after CollisionNet, Heo et al., RA-L 2019, and MAD-CNN, 2023): a causal 1-D dilated
convolution stack over the standardised features of one joint (`bdob_gym.learn.features`), the same
weights for every joint, so that one model runs on arms with any number of joints:

    h_0 = x (F channels),   h_l[t] = relu(b_l + sum_k W_l[k] h_{l-1}[t - (K - 1 - k) d_l]),   l = 1..L
    z_i[t] = w_head . h_L[t] + b_head        (joint i's collision logit)
    score[t] = softplus(max_i z_i[t]) = -log(1 - p[t])     p: the arm's collision probability

Kernel K = 3, dilations (1, 2, 4, 8): a receptive field of 31 samples (31 ms at 1 kHz). Trained with the
cross-entropy of p against "a collision is in progress" (the arm-level label; the max over joints is a
multiple-instance pooling: the joints a collision does not load are not forced up). The score is
non-negative and grows with p, so that the benchmark's threshold ``(1 + margin) x`` its collision-free peak
applies to it as to a residual.

**learned_ae** (after Park et al., IEEE/ASME T-Mech 2022): a per-joint autoencoder over the last ``window``
samples (every ``stride``-th) of a subset of the features, trained on collision-free motion only:

    v = window of joint i,   v' = D(E(v)),   E: R^D -> R^H -> R^Z (relu, linear),   D: R^Z -> R^H -> R^D
    score_i[t] = sqrt(mean((v - v')^2))       (one channel per joint)

History before a segment's first sample is that sample repeated (the steady state of the base class).
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import zipfile
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
from numba import njit

from bdob_gym.learn import KINDS, npzfile
from bdob_gym.learn.features import N_FEATURES

FORMAT = "bdob-gym learned model"
FORMAT_VERSION = 1
WEIGHTS_DIR = Path(__file__).parent / "weights"


MAX_HISTORY = 65_536
"""The longest model window accepted, samples (65 s at 1 kHz; the shipped models use 31): the online
forward passes keep a ring buffer of this many samples per layer and joint."""
MAX_MODEL_BYTES = 64 * 2**20
"""The largest model a model file may hold, bytes of float64 weights (the shipped ones hold 8 and 80 kB)."""
MAX_HEADER_BYTES = 4 * 2**20
"""The longest JSON header of a model file accepted, bytes (it holds the training history and cards)."""


def _positive_int(config, name: str) -> None:
    value = getattr(config, name)
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    object.__setattr__(config, name, int(value))


def _int_tuple(config, name: str, low: int, high: int | None = None) -> None:
    """``config.name`` as a non-empty tuple of integers in [low, high] (a list, as JSON gives it, too)."""
    value = getattr(config, name)
    items = tuple(value) if isinstance(value, (tuple, list)) else ()
    integers = all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in items)
    if not items or not integers or not all(low <= v and (high is None or v <= high) for v in items):
        bound = f"in [{low}, {high}]" if high is not None else f">= {low}"
        raise ValueError(f"{name} must be a non-empty list of integers {bound}, got {value!r}")
    object.__setattr__(config, name, tuple(int(v) for v in items))


def _bounded_history(config) -> None:
    if config.history > MAX_HISTORY:
        raise ValueError(f"the model window is {config.history} samples, more than {MAX_HISTORY}")


def _positive_finite(value, name: str, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a finite number > 0 {unit}, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0 {unit}, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class CnnConfig:
    """Architecture of learned_cnn: ``channels`` per hidden layer, ``kernel`` taps, one ``dilations``
    entry per layer."""

    channels: int = 16
    kernel: int = 3
    dilations: tuple[int, ...] = (1, 2, 4, 8)

    def __post_init__(self) -> None:
        _positive_int(self, "channels")
        _positive_int(self, "kernel")
        _int_tuple(self, "dilations", low=1)
        _bounded_history(self)

    @property
    def history(self) -> int:
        """Receptive field, samples (the current one included)."""
        return 1 + (self.kernel - 1) * sum(self.dilations)


@dataclass(frozen=True)
class AeConfig:
    """Architecture of learned_ae: feature ``inputs`` (indices into `features.FEATURES`), ``window``
    samples every ``stride``-th, ``hidden`` and ``code`` widths."""

    inputs: tuple[int, ...] = (0, 1, 3, 4)
    window: int = 16
    stride: int = 2
    hidden: int = 32
    code: int = 8

    def __post_init__(self) -> None:
        _int_tuple(self, "inputs", low=0, high=N_FEATURES - 1)
        if len(set(self.inputs)) != len(self.inputs):
            raise ValueError(f"inputs must name each feature once, got {self.inputs}")
        for name in ("window", "stride", "hidden", "code"):
            _positive_int(self, name)
        _bounded_history(self)

    @property
    def history(self) -> int:
        return (self.window - 1) * self.stride + 1

    @property
    def dim(self) -> int:
        return len(self.inputs) * self.window


@dataclass(frozen=True)
class Model:
    """A trained model: ``kind`` (``learned_cnn`` or ``learned_ae``), its architecture, the feature
    standardisation (``mean``, ``std`` per feature), its weight arrays, the ROB gain its residual feature
    uses (1/s), the control step it was trained at (s), and ``meta``: how it was trained."""

    kind: str
    config: CnnConfig | AeConfig
    mean: np.ndarray
    std: np.ndarray
    arrays: dict[str, np.ndarray]
    rob_gain: float = 50.0
    dt: float = 1e-3
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"model kind must be one of {KINDS}, got {self.kind!r}")
        config_type = CnnConfig if self.kind == "learned_cnn" else AeConfig
        if not isinstance(self.config, config_type):
            raise ValueError(f"a {self.kind} model needs a {config_type.__name__}, got {self.config!r}")
        # a dt of 0 or NaN would make the warm-up (history x dt) zero or NaN: no warm-up at all
        object.__setattr__(self, "dt", _positive_finite(self.dt, "dt", "s"))
        object.__setattr__(self, "rob_gain", _positive_finite(self.rob_gain, "rob_gain", "1/s"))
        if not isinstance(self.meta, dict):
            raise ValueError(f"meta must be a dict, got {type(self.meta).__name__}")
        expected = _shapes(self.kind, self.config)
        for name, shape in expected.items():
            array = self.arrays.get(name)
            if array is None or array.shape != shape:
                got = None if array is None else array.shape
                raise ValueError(f"{self.kind} model: array {name} has shape {got}, expected {shape}")
        for name in ("mean", "std"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (N_FEATURES,) or not np.all(np.isfinite(value)):
                raise ValueError(f"{self.kind} model: {name} must be {N_FEATURES} finite numbers")
        if np.any(np.asarray(self.std) <= 0):
            raise ValueError(f"{self.kind} model: std must be positive")
        if not all(np.all(np.isfinite(a)) for a in self.arrays.values()):
            raise ValueError(f"{self.kind} model: weights are not finite")

    @property
    def history(self) -> int:
        return self.config.history

    @property
    def inv_std(self) -> np.ndarray:
        return np.ascontiguousarray(1.0 / np.asarray(self.std, dtype=float))


def _shapes(kind: str, config) -> dict[str, tuple[int, ...]]:
    if kind == "learned_cnn":
        C, K = config.channels, config.kernel
        shapes = {}
        for layer in range(len(config.dilations)):
            shapes[f"conv{layer}_w"] = (C, N_FEATURES if layer == 0 else C, K)
            shapes[f"conv{layer}_b"] = (C,)
        shapes["head_w"], shapes["head_b"] = (C,), (1,)
        return shapes
    D, H, Z = config.dim, config.hidden, config.code
    return {
        "enc1_w": (H, D),
        "enc1_b": (H,),
        "enc2_w": (Z, H),
        "enc2_b": (Z,),
        "dec1_w": (H, Z),
        "dec1_b": (H,),
        "dec2_w": (D, H),
        "dec2_b": (D,),
    }


# -- model files --------------------------------------------------------------------------------------------
def shipped_path(kind: str) -> Path:
    """Where the package keeps the trained weights of ``kind``."""
    return WEIGHTS_DIR / f"{kind}.npz"


def save(model: Model, path: Path | str) -> Path:
    """Write ``model`` as an NPZ file (float64 arrays, the rest as JSON), byte for byte the same for the
    same model (fixed zip time stamps), through a temporary file and a rename."""
    import os

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "kind": model.kind,
        "config": asdict(model.config),
        "rob_gain": model.rob_gain,
        "dt": model.dt,
        "meta": model.meta,
    }
    arrays = {"header": np.array(json.dumps(header, sort_keys=True)), "mean": model.mean, "std": model.std}
    arrays.update(model.arrays)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name in sorted(arrays):
            buffer = io.BytesIO()
            value = arrays[name]
            value = value if value.dtype.kind == "U" else np.ascontiguousarray(value, dtype=np.float64)
            np.lib.format.write_array(buffer, value, allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(info, buffer.getvalue())
    os.replace(tmp, path)
    return path


def load(path: Path | str) -> Model:
    """The model in ``path`` (cached while the file is unchanged); a wrong file raises ``ValueError`` in
    one line."""
    path = Path(path)
    try:
        stat = path.stat()
    except OSError as exc:
        raise ValueError(f"model file {str(path)!r} cannot be read ({exc.strerror or exc})") from None
    return _load(str(path.resolve()), stat.st_mtime_ns, stat.st_size)


@lru_cache(maxsize=16)
def _load(path: str, mtime_ns: int, size: int) -> Model:
    try:
        npz = npzfile.Npz(path)
    except npzfile.NpzError as exc:
        reason = str(exc).removeprefix(f"{path}: ")
        raise npzfile.NpzError(f"{path} is not a learned-detector model file ({reason})") from None
    with npz:
        if "header" not in npz.names:
            raise npzfile.NpzError(f"{path} is not a learned-detector model file (it holds no header array)")
        kind, config, rob_gain, dt, meta = _read_header(npz, path)
        expected = {"mean": (N_FEATURES,), "std": (N_FEATURES,), **_shapes(kind, config)}
        total = sum(8 * math.prod(shape) for shape in expected.values())
        if total > MAX_MODEL_BYTES:
            raise npzfile.NpzError(
                f"{path}: model header key 'config' describes {total} bytes of weights, more than "
                f"{MAX_MODEL_BYTES}"
            )
        for name in npz.names:
            if name != "header" and name not in expected:
                raise npzfile.NpzError(f"{path}: array {name!r} is not part of a {kind} model")
        arrays = {}
        for name, shape in expected.items():  # every header is checked before any data is read
            header = npz.header(name)
            if header.shape != shape or header.dtype.kind != "f":
                raise npzfile.NpzError(
                    f"{path}: array {name!r} has {header.describe()}, expected shape {shape} float64"
                )
        for name, shape in expected.items():
            arrays[name] = npz.read(name, max_bytes=8 * math.prod(shape)).astype(np.float64)
    mean, std = arrays.pop("mean"), arrays.pop("std")
    try:
        return Model(kind, config, mean, std, arrays, rob_gain=rob_gain, dt=dt, meta=meta)
    except ValueError as exc:
        raise npzfile.NpzError(f"{path}: {exc}") from None


def _read_header(npz: npzfile.Npz, path: str) -> tuple[str, CnnConfig | AeConfig, float, float, dict]:
    """The header of a model file, every key checked (one line naming the file and the key)."""
    stated = npz.header("header")
    if stated.shape != () or stated.dtype.kind != "U":
        raise npzfile.NpzError(f"{path}: the 'header' array is not one string (it has {stated.describe()})")
    text = str(npz.read("header", max_bytes=MAX_HEADER_BYTES))
    try:
        header = json.loads(text)
    except ValueError as exc:
        raise npzfile.NpzError(f"{path}: the 'header' is not JSON ({exc})") from None
    if not isinstance(header, dict):
        raise npzfile.NpzError(f"{path}: the 'header' must be a JSON object, got {type(header).__name__}")
    if header.get("format") != FORMAT or header.get("version") != FORMAT_VERSION:
        raise npzfile.NpzError(
            f"{path} is not a version-{FORMAT_VERSION} learned-detector model file (header keys 'format' "
            f"{header.get('format')!r}, 'version' {header.get('version')!r})"
        )

    def bad(key: str, text: str) -> npzfile.NpzError:
        return npzfile.NpzError(f"{path}: model header key {key!r} {text}")

    for key in ("kind", "config", "rob_gain", "dt"):
        if key not in header:
            raise bad(key, "is missing")
    kind = header["kind"]
    if kind not in KINDS:
        raise bad("kind", f"must be one of {KINDS}, got {kind!r}")
    config_type = CnnConfig if kind == "learned_cnn" else AeConfig
    fields = {f.name for f in dataclasses.fields(config_type)}
    config = header["config"]
    if not isinstance(config, dict):
        raise bad("config", f"must be an object of {sorted(fields)}, got {type(config).__name__}")
    unknown, missing = sorted(set(config) - fields), sorted(fields - set(config))
    if unknown or missing:
        what = f"has the unknown field {unknown[0]!r}" if unknown else f"lacks the field {missing[0]!r}"
        raise bad("config", f"{what} (a {kind} model has {', '.join(sorted(fields))})")
    try:
        config = config_type(**config)
    except ValueError as exc:
        raise bad("config", f"is invalid: {exc}") from None
    numbers = {}
    for key, unit in (("rob_gain", "1/s"), ("dt", "s")):
        try:
            numbers[key] = _positive_finite(header[key], key, unit)
        except ValueError:
            raise bad(key, f"must be a finite number > 0 {unit}, got {header[key]!r}") from None
    meta = header.get("meta", {})
    if not isinstance(meta, dict):
        raise bad("meta", f"must be an object, got {type(meta).__name__}")
    return kind, config, numbers["rob_gain"], numbers["dt"], meta


# -- offline forward passes (numpy, float64) ----------------------------------------------------------------
def pad_history(x: np.ndarray, history: int) -> np.ndarray:
    """``x`` (T, ...) with ``history - 1`` copies of its first row in front (the steady state)."""
    return np.concatenate([np.repeat(x[:1], history - 1, axis=0), x], axis=0)


def softplus(z: np.ndarray) -> np.ndarray:
    """log(1 + e^z), stable for any z."""
    return np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z)))


def cnn_logits(model: Model, x: np.ndarray, chunk: int = 16384) -> np.ndarray:
    """Joint logits z (T, n) of standardised features ``x`` (T, n, F) of one segment."""
    config = model.config
    padded = pad_history(x, config.history)
    T = len(x)
    out = np.empty(x.shape[:2])
    for start in range(0, T, chunk):  # bounded memory: each chunk carries its receptive field
        stop = min(T, start + chunk)
        out[start:stop] = _cnn_chunk(model, padded[start : stop + config.history - 1])
    return out


def _cnn_chunk(model: Model, h: np.ndarray) -> np.ndarray:
    config, a = model.config, model.arrays
    K = config.kernel
    for layer, d in enumerate(config.dilations):
        w, b = a[f"conv{layer}_w"], a[f"conv{layer}_b"]
        length = len(h) - (K - 1) * d
        y = np.broadcast_to(b, (length, h.shape[1], len(b))).copy()
        for k in range(K):
            y += h[k * d : k * d + length] @ w[:, :, k].T
        h = np.maximum(y, 0.0)
    return h @ a["head_w"] + a["head_b"][0]


def cnn_score(model: Model, x: np.ndarray) -> np.ndarray:
    """The arm's score softplus(max_i z_i), (T, 1)."""
    return softplus(np.max(cnn_logits(model, x), axis=1))[:, None]


def ae_windows(config: AeConfig, padded: np.ndarray, start: int, stop: int) -> np.ndarray:
    """Windows (stop - start, n, D) ending at rows ``start..stop-1`` of the unpadded segment, oldest sample
    first, features innermost."""
    span = config.history
    rows = np.arange(start, stop)[:, None] + np.arange(0, span, config.stride)[None, :]
    sub = padded[rows][..., list(config.inputs)]  # (m, W, n, F_ae)
    return np.ascontiguousarray(np.transpose(sub, (0, 2, 1, 3))).reshape(stop - start, padded.shape[1], -1)


def ae_reconstruct(model: Model, v: np.ndarray) -> np.ndarray:
    a = model.arrays
    h = np.maximum(v @ a["enc1_w"].T + a["enc1_b"], 0.0)
    z = h @ a["enc2_w"].T + a["enc2_b"]
    h = np.maximum(z @ a["dec1_w"].T + a["dec1_b"], 0.0)
    return h @ a["dec2_w"].T + a["dec2_b"]


def ae_score(model: Model, x: np.ndarray, chunk: int = 8192) -> np.ndarray:
    """Per-joint reconstruction error (T, n) of standardised features ``x`` (T, n, F) of one segment."""
    config = model.config
    padded = pad_history(x, config.history)
    out = np.empty(x.shape[:2])
    for start in range(0, len(x), chunk):
        stop = min(len(x), start + chunk)
        v = ae_windows(config, padded, start, stop)
        err = v - ae_reconstruct(model, v)
        out[start:stop] = np.sqrt(np.mean(err * err, axis=-1))
    return out


# -- online forward passes (compiled, one sample) -----------------------------------------------------------
def ring_size(history: int) -> int:
    """Length of the ring buffers: a power of two holding ``history`` samples."""
    return 1 << max(1, math.ceil(math.log2(history)))


@dataclass
class CnnPacked:
    """learned_cnn's weights laid out for `cnn_step` (hidden widths padded to one size)."""

    w: np.ndarray  # (L, C, Cmax, K)
    b: np.ndarray  # (L, C)
    c_in: np.ndarray  # (L,)
    dilations: np.ndarray  # (L,)
    head_w: np.ndarray  # (C,)
    head_b: float
    width: int

    @classmethod
    def of(cls, model: Model) -> CnnPacked:
        config, a = model.config, model.arrays
        L, C, K = len(config.dilations), config.channels, config.kernel
        width = max(C, N_FEATURES)
        w = np.zeros((L, C, width, K))
        c_in = np.zeros(L, dtype=np.int64)
        for layer in range(L):
            weights = a[f"conv{layer}_w"]
            w[layer, :, : weights.shape[1]] = weights
            c_in[layer] = weights.shape[1]
        b = np.stack([a[f"conv{layer}_b"] for layer in range(L)])
        return cls(
            w,
            b,
            c_in,
            np.asarray(config.dilations, dtype=np.int64),
            a["head_w"].copy(),
            float(a["head_b"][0]),
            width,
        )


@njit(cache=True)
def cnn_step(x, ring, tick, fill, w, b, c_in, dil, head_w, head_b):  # pragma: no cover - compiled
    """Push the features ``x`` (n, F) of one sample through the stack; returns max_i z_i. ``ring``
    (L + 1, R, n, width) holds each layer's recent outputs (layer 0: the features); ``tick`` [0] counts
    samples. ``fill``: the first sample: every slot of every layer is set to its steady state."""
    L, C, _, K = w.shape
    R = ring.shape[1]
    n, F = x.shape
    mask = R - 1
    if not fill:
        tick[0] += 1
    pos = tick[0] & mask
    slots = R if fill else 1
    for s in range(slots):
        p = (pos + s) & mask
        for j in range(n):
            for f in range(F):
                ring[0, p, j, f] = x[j, f]
    out = np.empty(C)
    for layer in range(L):
        d = dil[layer]
        for j in range(n):
            for o in range(C):
                acc = b[layer, o]
                for k in range(K):
                    src = (pos - (K - 1 - k) * d) & mask
                    for i in range(c_in[layer]):
                        acc += w[layer, o, i, k] * ring[layer, src, j, i]
                out[o] = acc if acc > 0.0 else 0.0
            for s in range(slots):
                p = (pos + s) & mask
                for o in range(C):
                    ring[layer + 1, p, j, o] = out[o]
    best = -np.inf
    for j in range(n):
        z = head_b
        for o in range(C):
            z += head_w[o] * ring[L, pos, j, o]
        if z > best:
            best = z
    return best


@njit(cache=True)
def ae_step(
    x, ring, tick, fill, inputs, window, stride, w1, b1, w2, b2, w3, b3, w4, b4, out
):  # pragma: no cover
    """Push ``x`` (n, F) into the feature ring (R, n, F) and write each joint's reconstruction error of its
    window into ``out`` (n,)."""
    R = ring.shape[0]
    n, F = x.shape
    mask = R - 1
    if not fill:
        tick[0] += 1
    pos = tick[0] & mask
    slots = R if fill else 1
    for s in range(slots):
        p = (pos + s) & mask
        for j in range(n):
            for f in range(F):
                ring[p, j, f] = x[j, f]
    n_in = inputs.shape[0]
    D = window * n_in
    H, Z = w1.shape[0], w2.shape[0]
    v = np.empty(D)
    h = np.empty(H)
    z = np.empty(Z)
    for j in range(n):
        for m in range(window):
            src = (pos - (window - 1 - m) * stride) & mask
            for f in range(n_in):
                v[m * n_in + f] = ring[src, j, inputs[f]]
        for o in range(H):
            acc = b1[o]
            for i in range(D):
                acc += w1[o, i] * v[i]
            h[o] = acc if acc > 0.0 else 0.0
        for o in range(Z):
            acc = b2[o]
            for i in range(H):
                acc += w2[o, i] * h[i]
            z[o] = acc
        for o in range(H):
            acc = b3[o]
            for i in range(Z):
                acc += w3[o, i] * z[i]
            h[o] = acc if acc > 0.0 else 0.0
        total = 0.0
        for o in range(D):
            acc = b4[o]
            for i in range(H):
                acc += w4[o, i] * h[i]
            e = v[o] - acc
            total += e * e
        out[j] = math.sqrt(total / D)
