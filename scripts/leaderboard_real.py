"""Regenerate the "Real robot" section of LEADERBOARD.md and the results of docs/real.md from the suite
``real-v0`` (the shipped franka-touch logs; about 2 min here).

    python scripts/leaderboard_real.py [--out runs/real]

Each file holds the section between the markers ``<!-- real-v0:start -->`` and ``<!-- real-v0:end -->``;
only that part is replaced (``scripts/leaderboard.py`` keeps it when it rewrites the simulation tables).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from bdob_gym.benchmark import real
from bdob_gym.detectors.registry import BUILTIN

ROOT = Path(__file__).resolve().parents[1]
START, END = "<!-- real-v0:start -->", "<!-- real-v0:end -->"


def replace_section(path: Path, body: str, heading: str | None = None) -> None:
    """Put ``body`` between the markers of ``path`` (appended, under ``heading``, where they are absent)."""
    text = path.read_text()
    block = f"{START}\n{body.rstrip()}\n{END}"
    if START in text and END in text:
        head, rest = text.split(START, 1)
        text = head + block + rest.split(END, 1)[1]
    else:
        text = text.rstrip() + "\n\n" + (f"{heading}\n\n" if heading else "") + block + "\n"
    path.write_text(text)


def kept_section(text: str) -> str:
    """The marked section of a file's text (with its markers), or "" (for `scripts/leaderboard.py`)."""
    if START in text and END in text:
        return START + text.split(START, 1)[1].split(END, 1)[0] + END
    return ""


def main() -> None:
    raw = argparse.RawDescriptionHelpFormatter
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=raw)
    parser.add_argument("--out", default="runs/real", help="run folder")
    args = parser.parse_args()
    real.run(real.REAL_V0, list(BUILTIN), args.out)
    body = (Path(args.out) / "real.md").read_text()
    body += "\nCommand: `python scripts/leaderboard_real.py` (as `bdob-gym bench --suite real-v0`).\n"
    replace_section(ROOT / "LEADERBOARD.md", body, "## Real robot: Franka Panda touch logs (real-v0)")
    replace_section(ROOT / "docs" / "real.md", body)
    print(body)


if __name__ == "__main__":
    main()
