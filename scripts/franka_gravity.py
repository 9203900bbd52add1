"""Nominal gravity of the catalogue's two Pandas against a real Panda standing still: the RMS per joint of
tau_J - G(q) on the label-free rows of the franka-touch logs, for ``panda`` (robosuite's inertials) and
``franka_panda`` (Gaz et al.'s identified inertials and the Franka Hand).

    python scripts/franka_gravity.py DATA_FOLDER

DATA_FOLDER holds the gzipped CSV logs (``*.csv.gz``) of a Panda holding one pose while it is touched,
200 Hz, with the columns ``time`` (s), ``tau_J0..6`` (measured link-side joint torque, N m), ``q0..6``
(rad) and ``label`` (1 during a touch). A row counts as at rest when its label is 0 and it lies at least
0.5 s from every label-1 row of its file; G(q) is `bdob_gym.nominal.NominalModel`'s gravity at q' = 0.
"""

from __future__ import annotations

import argparse
import csv
import gzip
from pathlib import Path

import numpy as np

from bdob_gym import robots
from bdob_gym.nominal import NominalModel

ARMS = ("panda", "franka_panda")
GUARD_S = 0.5  # s kept clear of every touch
N_JOINTS = 7


def rest_rows(path: Path, guard_s: float = GUARD_S) -> tuple[np.ndarray, np.ndarray]:
    """(q, tau_J) of the rows of one log that are label-free and ``guard_s`` away from every touch."""
    with gzip.open(path, "rt", newline="") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    if not rows:
        return np.zeros((0, N_JOINTS)), np.zeros((0, N_JOINTS))
    t = np.array([float(r["time"]) for r in rows])
    label = np.array([int(float(r["label"])) for r in rows])
    q = np.array([[float(r[f"q{j}"]) for j in range(N_JOINTS)] for r in rows])
    tau = np.array([[float(r[f"tau_J{j}"]) for j in range(N_JOINTS)] for r in rows])
    keep = label == 0
    touched = np.sort(t[label == 1])
    if len(touched):
        # distance of each row to the nearest touched row
        i = np.searchsorted(touched, t)
        before = np.abs(t - touched[np.clip(i - 1, 0, len(touched) - 1)])
        after = np.abs(touched[np.clip(i, 0, len(touched) - 1)] - t)
        keep &= np.minimum(before, after) >= guard_s
    return q[keep], tau[keep]


def load_rest(folder: Path) -> tuple[np.ndarray, np.ndarray, int]:
    """The rest rows of every ``*.csv.gz`` in ``folder``, stacked, and the number of files."""
    files = sorted(folder.glob("*.csv.gz"))
    if not files:
        raise FileNotFoundError(f"{folder} holds no *.csv.gz logs")
    parts = [rest_rows(f) for f in files]
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]), len(files)


def gravity_rms(robot_name: str, q: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """RMS over the rows of tau_J - G(q) per joint, N m, with ``robot_name``'s nominal model."""
    nominal = NominalModel(robots.resolve(robot_name))
    zero = np.zeros(nominal.dof)
    G = np.array([nominal.terms(row, zero).G for row in q])
    return np.sqrt(np.mean((tau - G) ** 2, axis=0))


def table(rms: dict[str, np.ndarray]) -> str:
    """The side-by-side table: one row per joint, then the mean over the joints."""
    names = list(rms)
    lines = ["joint  " + "  ".join(f"{n:>14s}" for n in names), "-" * (7 + 16 * len(names))]
    for j in range(N_JOINTS):
        lines.append(f"{j + 1:5d}  " + "  ".join(f"{rms[n][j]:14.3f}" for n in names))
    lines.append(" mean  " + "  ".join(f"{rms[n].mean():14.3f}" for n in names))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("data", type=Path, help="folder of the gzipped CSV logs (*.csv.gz)")
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        parser.error(f"{args.data} is not a folder")
    try:
        q, tau, n_files = load_rest(args.data)
    except FileNotFoundError as exc:
        parser.error(str(exc))
    if not len(q):
        parser.error(f"no rest rows in {args.data}")
    print(
        f"{len(q)} rest rows (label 0, >= {GUARD_S:g} s from a touch) of {n_files} files; "
        "RMS of tau_J - G(q) per joint, N m"
    )
    print(table({name: gravity_rms(name, q, tau) for name in ARMS}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
