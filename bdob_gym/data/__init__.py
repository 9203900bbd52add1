"""Data shipped with bdob-gym: real robots' logs (each folder holds its source and licence).

- `FRANKA_TOUCH`: the franka-touch development logs (a real Franka Panda at 200 Hz, standing, touched;
  MIT), read with ``--format franka``; the suite ``real-v0`` scores them.
"""

from pathlib import Path

FRANKA_TOUCH = Path(__file__).parent / "franka_touch"
"""Folder of the eight franka-touch logs (``*.csv.gz``), their README and LICENSE."""
