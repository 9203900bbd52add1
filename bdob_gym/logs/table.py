"""Reading a log file into float columns: delimited text (plain or gzip, UTF-8 with or without a BOM) or
Parquet. Rows are named as a text editor counts lines (the header is line 1)."""

from __future__ import annotations

import csv
import gzip
import io
from pathlib import Path

import numpy as np

from bdob_gym.logs.columns import Column, ColumnMap
from bdob_gym.logs.errors import LogError

MAX_LOG_BYTES = 4 * 2**30
"""Largest log file read, bytes (uncompressed): a 1 kHz 7-DOF log of about 3 h."""


class Table:
    """A log's columns: ``names`` (the header, or None) and ``data`` rows read on demand by `floats`."""

    def __init__(self, path: Path, names: list[str] | None, text: str | None, frame=None, cmap=None):
        self.path, self.names, self._text, self._frame, self._map = path, names, text, frame, cmap

    @property
    def header_rows(self) -> int:
        return 1 if self.names is not None and self._frame is None else 0

    def index(self, column: Column, what: str) -> int:
        """The 0-based position of ``column`` (a name or an index); one line naming it if absent."""
        if isinstance(column, int):
            width = len(self.names) if self.names is not None else self._width()
            if column >= width:
                raise LogError(f"{self.path}: {what} is column {column}, but the file has {width} columns")
            return column
        assert self.names is not None
        hits = [k for k, n in enumerate(self.names) if n == column]
        if not hits:
            raise LogError(f"{self.path}: missing column {column} ({what})")
        if len(hits) > 1:
            raise LogError(f"{self.path}: column name {column!r} appears {len(hits)} times in the header")
        return hits[0]

    def has(self, column: Column) -> bool:
        if isinstance(column, int):
            return column < (len(self.names) if self.names is not None else self._width())
        return self.names is not None and column in self.names

    def _width(self) -> int:
        first = next((line for line in self._text.splitlines() if line.strip()), "")
        return len(_split(first, self._map.delimiter))

    def floats(self, indices: list[int], labels: list[str]) -> np.ndarray:
        """The columns at ``indices`` as one float64 array (rows x columns); a field that is not a number
        is named by row and column (``labels``)."""
        if self._frame is not None:
            return _frame_floats(self.path, self._frame, indices, labels)
        delimiter = None if self._map.delimiter == " " else self._map.delimiter
        try:
            # numpy's C parser: a 10^6-row log in seconds, one float64 array
            data = np.loadtxt(
                io.StringIO(self._text),
                delimiter=delimiter,
                skiprows=self.header_rows,
                usecols=indices,
                ndmin=2,
                comments=None,
                quotechar='"' if delimiter else None,
            )
        except ValueError as exc:
            self._locate_bad_field(indices, labels)
            raise LogError(f"{self.path}: {exc}") from None
        return data

    def _locate_bad_field(self, indices: list[int], labels: list[str]) -> None:
        """Raise the `LogError` naming the first field the fast parser refused (the slow, exact scan)."""
        width = len(self.names) if self.names is not None else None
        for number, line in enumerate(self._text.splitlines(), 1):
            if number <= self.header_rows or not line.strip():
                continue
            row = _split(line, self._map.delimiter)
            if width is not None and len(row) != width:
                raise LogError(f"{self.path}: row {number} has {len(row)} fields, the header {width}")
            for c, i in zip(labels, indices, strict=True):
                if i >= len(row):
                    raise LogError(f"{self.path}: row {number} has {len(row)} fields, column {c} is missing")
                try:
                    float(row[i])
                except ValueError:
                    raise LogError(
                        f"{self.path}: row {number}, column {c}: {row[i]!r} is not a number"
                    ) from None


def _split(line: str, delimiter: str) -> list[str]:
    if delimiter == " ":
        return line.split()
    return next(csv.reader([line], delimiter=delimiter))


def _frame_floats(path: Path, frame, indices: list[int], labels: list[str]) -> np.ndarray:
    import pandas as pd

    out = []
    for i, c in zip(indices, labels, strict=True):
        column = frame.iloc[:, i]
        values = pd.to_numeric(column, errors="coerce")
        bad = np.flatnonzero(values.isna().to_numpy() & column.notna().to_numpy())
        if len(bad):
            raise LogError(f"{path}: row {bad[0] + 2}, column {c}: {column.iloc[bad[0]]!r} is not a number")
        out.append(values.to_numpy(dtype=float))
    return np.column_stack(out) if out else np.zeros((len(frame), 0))


def _read_parquet(path: Path):
    try:
        import pandas as pd
    except ImportError:
        raise LogError(
            f"{path}: reading Parquet needs pandas and pyarrow: pip install pandas pyarrow"
        ) from None
    try:
        return pd.read_parquet(path)
    except ImportError:
        raise LogError(f"{path}: reading Parquet needs pyarrow: pip install pyarrow") from None
    except Exception as exc:  # a damaged file: pyarrow's own error types
        raise LogError(f"{path}: not a readable Parquet file ({type(exc).__name__}: {exc})") from None


def _text(path: Path) -> str:
    raw = path.read_bytes() if path.stat().st_size <= MAX_LOG_BYTES else None
    if raw is None:
        raise LogError(f"{path}: larger than {MAX_LOG_BYTES / 2**30:g} GiB; split the log")
    if raw[:2] == b"\x1f\x8b":  # gzip, whatever the file is called
        try:
            with gzip.GzipFile(fileobj=io.BytesIO(raw)) as f:
                raw = f.read(MAX_LOG_BYTES + 1)
        except (OSError, EOFError) as exc:
            raise LogError(f"{path}: a damaged gzip file ({exc})") from None
        if len(raw) > MAX_LOG_BYTES:
            raise LogError(f"{path}: larger than {MAX_LOG_BYTES / 2**30:g} GiB uncompressed; split the log")
    if raw[:4] == b"PAR1":
        raise LogError(f"{path}: a Parquet file; name it *.parquet")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise LogError(
            f"{path}: not UTF-8 text (byte {exc.start}, line {line}); save the log as UTF-8"
        ) from None


def open_table(path: str | Path, cmap: ColumnMap) -> Table:
    """Open a log for ``cmap``: its header (when the map says it has one) and its text or frame."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"log file {str(path)!r} does not exist")
    if path.suffix.lower() in (".parquet", ".pq"):
        frame = _read_parquet(path)
        return Table(path, [str(c) for c in frame.columns], None, frame, cmap)
    text = _text(path)
    if not text.strip():
        raise LogError(f"{path}: the file is empty")
    names = None
    if cmap.header:
        first = text.split("\n", 1)[0].rstrip("\r")
        names = [h.strip() for h in _split(first, cmap.delimiter)]
    return Table(path, names, text, None, cmap)
