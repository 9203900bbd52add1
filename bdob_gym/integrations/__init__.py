"""Bridges from bdob-gym to other simulation frameworks (imported on demand, never by ``import bdob_gym``).

A bridge needs its framework, an optional extra of bdob-gym (``pip install "bdob-gym[robosuite]"``); its
package calls `require` first, so that without the framework it fails with one line naming the extra.
"""

from __future__ import annotations

import importlib.util


class MissingExtraError(ModuleNotFoundError):
    """An optional dependency is not installed; the message names the pip extra that installs it."""


def require(module: str, extra: str, purpose: str) -> None:
    """Raise `MissingExtraError` unless ``module`` is importable (found without importing it)."""
    try:
        found = importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a finder that refuses the name, a module without a spec
        found = False
    if not found:
        raise MissingExtraError(
            f'{module} is not installed; {purpose} need it: pip install "bdob-gym[{extra}]"'
        )
