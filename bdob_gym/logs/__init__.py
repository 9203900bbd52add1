"""Bring your own log: a real robot's logs, as its logger wrote them, scored with the benchmark's
detectors, matching and intervals.

- `load` reads a log through a column map (`bdob_gym.logs.columns`: the native format, a shipped format
  such as ``franka``, or a user's TOML map) into the `Recording` the simulation gives, with its labels and
  the robot's own external-torque estimate; `bdob_gym.logs.clean` handles repeated rows, stamps out of
  order, jitter and gaps.
- `bdob_gym.logs.scoring`: timing from the log (``dt_max``), calibration on collision-free stretches,
  scoring (a fault alarm is never a detection; time in fault and on alarm reported).
- `bdob_gym.logs.thresholds`: the file ``bdob-gym calibrate`` writes and ``score --thresholds`` reads,
  with Franka's ``setCollisionBehavior`` form.
- `bdob_gym.logs.vendor`: the robot's own estimate as a baseline row.

The native format (CSV, also gzipped, or Parquet), one row per control step, SI units::

    t, q1..qn, dq1..dqn, tau1..taun [, tau_cmd1..tau_cmdn] [, contact] [, interaction]
"""

from bdob_gym.logs.clean import CONTROL_DT_S, MAX_GAP_S, TimeLine
from bdob_gym.logs.columns import NATIVE, ColumnMap, column_map, formats, load_map
from bdob_gym.logs.errors import LogError
from bdob_gym.logs.read import Log, load, read_log
from bdob_gym.logs.scoring import ScoreError, calibrate_logs, contacts_from_labels, make_for_log, score
from bdob_gym.logs.thresholds import read as read_thresholds
from bdob_gym.logs.vendor import VendorEstimate

__all__ = [
    "CONTROL_DT_S",
    "MAX_GAP_S",
    "NATIVE",
    "ColumnMap",
    "Log",
    "LogError",
    "ScoreError",
    "TimeLine",
    "VendorEstimate",
    "calibrate_logs",
    "column_map",
    "contacts_from_labels",
    "formats",
    "load",
    "load_map",
    "make_for_log",
    "read_log",
    "read_thresholds",
    "score",
]
