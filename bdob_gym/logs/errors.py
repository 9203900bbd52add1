"""The one error a malformed log, column map or thresholds file raises."""


class LogError(ValueError):
    """A malformed log; the message names the file, the column or the row."""
