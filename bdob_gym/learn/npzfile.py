"""Reading NPZ files (dataset shards, model files) as untrusted input: every ``.npy`` member's header
(magic, dtype, shape) is read and checked before a byte of its data, so that a small zip whose header
claims a huge array allocates nothing, and every failure is one `NpzError` line naming the file.

`numpy.load` reads an array's header and allocates the whole array in one step, and a truncated, empty or
bit-flipped file surfaces as ``BadZipFile``, ``EOFError`` or ``zlib.error`` with no file name; here
each is one line. The data of an array is read only after its caller checked its header (`Npz.header`)
and only up to the bytes that header states (`Npz.read`, ``max_bytes``); a member is read to its end, so
that zip's CRC check runs on every array read.
"""

from __future__ import annotations

import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

MAX_HEADER_BYTES = 10_000
"""The longest ``.npy`` header accepted (numpy's own default limit)."""
# what zipfile (a bad archive, a bad CRC, an unknown compression, an encrypted member), zlib and numpy's
# header parser raise on a damaged file
_READ_ERRORS = (
    OSError,
    EOFError,
    ValueError,
    zipfile.BadZipFile,
    zlib.error,
    NotImplementedError,
    RuntimeError,
)


class NpzError(ValueError):
    """An NPZ file that cannot be used, in one line naming it (a `ValueError`, so that the command line
    prints it as ``bdob-gym: error: ...`` and exits with 2)."""


@dataclass(frozen=True)
class ArrayHeader:
    """What an ``.npy`` header states: ``shape``, ``dtype``, ``fortran_order``, and the data's size."""

    shape: tuple[int, ...]
    dtype: np.dtype
    fortran_order: bool

    @property
    def nbytes(self) -> int:
        return int(np.prod(self.shape, dtype=object)) * self.dtype.itemsize

    def describe(self) -> str:
        return f"shape {self.shape} {self.dtype.str}"


class Npz:
    """An open NPZ file: ``names`` (members without ``.npy``), `header` and `read` of each.

    Use as a context manager; errors are `NpzError` naming ``what`` (default: the path)."""

    def __init__(self, path: Path | str, what: str | None = None) -> None:
        self.path = Path(path)
        self.what = what or str(path)
        try:
            self._zip = zipfile.ZipFile(self.path)
            infos = self._zip.infolist()
        except _READ_ERRORS as exc:
            raise self.error(f"not a readable NPZ file ({_reason(exc)})") from None
        self._infos: dict[str, zipfile.ZipInfo] = {}
        for info in infos:
            if not info.filename.endswith(".npy") or info.is_dir():
                self.close()
                raise self.error(f"member {info.filename!r} is not an .npy array")
            name = info.filename[: -len(".npy")]
            if name in self._infos:
                self.close()
                raise self.error(f"array {name!r} appears twice")
            self._infos[name] = info
        self._headers: dict[str, ArrayHeader] = {}

    def __enter__(self) -> Npz:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._zip.close()

    @property
    def names(self) -> list[str]:
        return list(self._infos)

    def error(self, text: str) -> NpzError:
        return NpzError(f"{self.what}: {text}")

    def header(self, name: str) -> ArrayHeader:
        """The header of array ``name`` (no data read); a missing or unreadable one raises."""
        if name not in self._infos:
            raise self.error(f"array {name!r} is missing")
        if name not in self._headers:
            try:
                with self._zip.open(self._infos[name]) as f:
                    header, _ = _read_header(f)
            except _READ_ERRORS as exc:
                raise self.error(f"array {name!r} has no readable .npy header ({_reason(exc)})") from None
            if any(s < 0 for s in header.shape):
                raise self.error(f"array {name!r} claims the negative shape {header.shape}")
            if header.dtype.hasobject or header.dtype.fields is not None or header.dtype.subdtype is not None:
                raise self.error(f"array {name!r} has dtype {header.dtype}, not a plain number or text type")
            self._headers[name] = header
        return self._headers[name]

    def read(self, name: str, max_bytes: int) -> np.ndarray:
        """The data of array ``name``, after its header states at most ``max_bytes`` of it."""
        header = self.header(name)
        if header.nbytes > max_bytes:
            raise self.error(
                f"array {name!r} claims {header.describe()} ({header.nbytes} bytes), more than the "
                f"{max_bytes} bytes an array of this file may hold"
            )
        info = self._infos[name]
        try:
            with self._zip.open(info) as f:
                _, offset = _read_header(f)
                if info.file_size != offset + header.nbytes:
                    raise self.error(
                        f"array {name!r}: its header states {header.nbytes} bytes of data, the archive "
                        f"{info.file_size - offset}"
                    )
                raw = f.read(header.nbytes)
                if len(raw) != header.nbytes or f.read(1):  # reading to the end checks the CRC
                    raise self.error(f"array {name!r} is truncated")
        except NpzError:
            raise
        except _READ_ERRORS as exc:
            raise self.error(f"array {name!r} cannot be read ({_reason(exc)})") from None
        array = np.frombuffer(raw, dtype=header.dtype)
        order = "F" if header.fortran_order else "C"
        return array.reshape(header.shape, order=order).copy(order="K")


def _read_header(f) -> tuple[ArrayHeader, int]:
    version = np.lib.format.read_magic(f)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(f, max_header_size=MAX_HEADER_BYTES)
    elif version == (2, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(f, max_header_size=MAX_HEADER_BYTES)
    else:
        raise ValueError(f".npy format version {version} is not supported (1.0 and 2.0 are)")
    return ArrayHeader(tuple(int(s) for s in shape), np.dtype(dtype), bool(fortran)), f.tell()  # data next


def _reason(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
