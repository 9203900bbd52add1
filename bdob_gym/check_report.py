"""The result types of the readiness checks of a robot (`bdob_gym.robot_check`) and of a detector
(`bdob_gym.detectors.check`): `CheckResult` (one check) and `CheckReport` (a subject's checks). Plain data:
below both, importing nothing of bdob_gym."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Literal

Status = Literal["pass", "fail", "skip"]


@dataclass(frozen=True)
class CheckResult:
    """One check: ``status`` ``"pass"``, ``"fail"`` or ``"skip"``; ``detail``: what was measured, or why
    it failed, in one line; ``value`` and ``limit``: the worst measured value and its bound, where the
    check measures one (units in ``detail``)."""

    name: str
    status: Status
    detail: str
    value: float | None = None
    limit: float | None = None

    @property
    def passed(self) -> bool:
        return self.status == "pass"


@dataclass(frozen=True)
class CheckReport:
    """The checks of one subject (a robot or a detector); passed when none failed."""

    subject: str
    checks: tuple[CheckResult, ...]

    @property
    def passed(self) -> bool:
        return all(c.status != "fail" for c in self.checks)

    @property
    def failures(self) -> tuple[CheckResult, ...]:
        return tuple(c for c in self.checks if c.status == "fail")

    def __getitem__(self, name: str) -> CheckResult:
        for check in self.checks:
            if check.name == name:
                return check
        raise KeyError(f"no check named {name!r}; checks: {', '.join(c.name for c in self.checks)}")

    def to_dict(self) -> dict:
        """Plain data (JSON-ready: a value that is not finite becomes None)."""
        rows = []
        for check in self.checks:
            row = asdict(check)
            for key in ("value", "limit"):
                if row[key] is not None and not math.isfinite(row[key]):
                    row[key] = None
            rows.append(row)
        return {"subject": self.subject, "passed": self.passed, "checks": rows}

    def __str__(self) -> str:
        counts = {s: sum(c.status == s for c in self.checks) for s in ("pass", "fail", "skip")}
        head = (
            f"{self.subject}: {'passed' if self.passed else 'FAILED'} "
            f"({counts['pass']} passed, {counts['fail']} failed, {counts['skip']} skipped)"
        )
        width = max((len(c.name) for c in self.checks), default=0)
        lines = [f"  {c.status.upper():4}  {c.name:{width}}  {c.detail}" for c in self.checks]
        return "\n".join([head, *lines])


def one_line(exc: BaseException) -> str:
    """An exception as one line: its type when it has no message."""
    return " ".join(str(exc).split()) or type(exc).__name__


__all__ = ["CheckReport", "CheckResult", "Status", "one_line"]
