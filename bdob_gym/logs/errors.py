"""The one error a malformed log, column map or thresholds file raises, and the reading of a small text
file that both of the latter share."""

from pathlib import Path


class LogError(ValueError):
    """A malformed log; the message names the file, the column or the row."""


def read_small_text(path: str | Path, what: str, max_bytes: int) -> str:
    """The UTF-8 text (a byte-order mark allowed) of the ``what`` at ``path``; one line naming it when it is
    missing, larger than ``max_bytes`` or not UTF-8."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"{what} {str(path)!r} does not exist")
    if path.stat().st_size > max_bytes:
        raise LogError(f"{what} {path}: larger than {max_bytes / 1e6:g} MB, not a {what}")
    try:
        return path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise LogError(f"{what} {path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
