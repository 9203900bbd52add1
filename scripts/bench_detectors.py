"""Detector cost: microseconds per online update and offline samples per second.

    python scripts/bench_detectors.py [--seconds 10]

For keti7 and panda on a recorded 10 s of the paper's cycle (paper model error, realistic sensors):
- each detector online, given the shared nominal terms (what it adds to a control step);
- all built-in detectors together through a DetectorBank (one evaluation of M, C, G for all), and the
  nominal terms alone;
- each detector offline (``evaluate``) on the recording with precomputed terms, samples per second;
- each cost also as a ratio to the bare nominal-terms cost it rides on ("/ terms"): online, to one
  evaluation of the terms per step; offline, to the batch of terms of the whole recording
  (``terms_batch``), which a replay computes once and shares between all detectors. A ratio is measured
  against a cost timed in the same run, so it varies less with the machine's load than a rate;
- two variants of bdob that take another offline path (``VARIANTS``: the Butterworth low-pass, order 2,
  and the model-free dob base), likewise, after the built-ins;
- the learned detectors (``learned_cnn``, ``learned_ae``) likewise, after the bank.
Timings are the fastest of 5 repetitions (the usual estimator of a cost on a noisy machine, as ``timeit``
advises; medians on this shared 2-core machine vary by up to 2x between runs), side by side in one run.
"""

from __future__ import annotations

import argparse
from functools import partial

import numpy as np
from timing import best_time  # scripts/timing.py

from bdob_gym import detectors, robots
from bdob_gym.control import PointToPoint
from bdob_gym.detectors import DetectorBank, Recording
from bdob_gym.detectors.registry import BUILTIN, LEARNED
from bdob_gym.nominal import NominalModel
from bdob_gym.simulation import ArmSimulation

MOVE_DEG = np.array([0, -30, -30, 30, -30, -30, 30])
VARIANTS = {"bdob order=2": ("bdob", {"order": 2}), "bdob base=dob": ("bdob", {"base": "dob"})}
"""Non-default parameters with their own offline path, timed beside the built-ins (not in the bank)."""


def recording(name: str, seconds: float) -> Recording:
    robot = robots.make(name)
    trajectory = PointToPoint(
        np.array([robot.home, robot.home + np.deg2rad(MOVE_DEG[: robot.dof])]), (2.0, 2.0), cycle=True
    )
    sim = ArmSimulation(robot, model_error="paper", sensors="realistic", trajectory=trajectory)
    samples = [sim.reset(seed=0)] + [sim.step() for _ in range(int(seconds / sim.control_dt))]
    return Recording(
        t=np.array([s.signals.t for s in samples]),
        q=np.array([s.signals.q for s in samples]),
        dq=np.array([s.signals.dq for s in samples]),
        tau=np.array([s.signals.tau for s in samples]),
        tau_cmd=np.array([s.signals.tau_cmd for s in samples]),
    )


def run_online(det, rec: Recording, terms: list) -> None:
    det.reset(rec.t[0], rec.q[0], rec.dq[0], rec.tau[0], terms=terms[0])
    for k in range(1, len(rec)):
        det.update(rec.t[k], rec.q[k], rec.dq[k], rec.tau[k], rec.tau_cmd[k], terms=terms[k])


def run_bank(bank: DetectorBank, rec: Recording) -> None:
    bank.reset(rec.t[0], rec.q[0], rec.dq[0], rec.tau[0])
    for k in range(1, len(rec)):
        bank.update(rec.t[k], rec.q[k], rec.dq[k], rec.tau[k], rec.tau_cmd[k])


def run_terms(nominal: NominalModel, rec: Recording) -> None:
    for k in range(len(rec)):
        nominal.terms(rec.q[k], rec.dq[k])


def row(t_on: float, t_terms: float, rate: float, off_ratio: float) -> str:
    """One table row: online us/update and its ratio to the terms, offline samples/s and its ratio."""
    return f"{t_on * 1e6:17.1f} {t_on / t_terms:8.2f} {rate:18,.0f} {off_ratio:8.3f}"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seconds", type=float, default=10.0, help="recorded seconds per robot")
    args = parser.parse_args()
    names = list(BUILTIN)
    for robot_name in ("keti7", "panda"):
        rec = recording(robot_name, args.seconds)
        robot = robots.make(robot_name)
        nominal = NominalModel(robot)
        T = len(rec)
        batch = nominal.terms_batch(rec.q, rec.dq)
        terms = [batch.at(k, rec.q[k], rec.dq[k]) for k in range(T)]
        print(f"\n{robot_name} ({robot.dof} DOF), {T} samples")
        t_terms = best_time(partial(run_terms, nominal, rec)) / T
        t_batch = best_time(partial(nominal.terms_batch, rec.q, rec.dq))
        print(f"  nominal terms (M, C, G, p, C^T q', friction, U_g), once per step: {t_terms * 1e6:6.1f} us")
        print(f"  nominal terms for a replay (terms_batch): {T / t_batch:,.0f} samples/s")
        print(f"  {'detector':18s} {'online us/update':>17s}  / terms {'offline samples/s':>18s}  / terms")
        total = 0.0
        for name in names:
            det = detectors.make(name, robot, nominal=nominal)
            t_on = best_time(partial(run_online, det, rec, terms)) / T
            t_off = best_time(partial(det.evaluate, rec, batch))
            total += t_on
            print(f"  {name:18s} {row(t_on, t_terms, T / t_off, t_off / t_batch)}")
        for label, (name, params) in VARIANTS.items():
            det = detectors.make(name, robot, nominal=nominal, **params)
            t_on = best_time(partial(run_online, det, rec, terms)) / T
            t_off = best_time(partial(det.evaluate, rec, batch))
            print(f"  {label:18s} {row(t_on, t_terms, T / t_off, t_off / t_batch)}   (variant)")
        print(f"  sum of the {len(names)} single updates (terms given): {total * 1e6:.1f} us")
        bank = DetectorBank([detectors.make(n, robot, nominal=nominal) for n in names], nominal)
        t_bank = best_time(partial(run_bank, bank, rec)) / T
        print(
            f"  all {len(names)} in one DetectorBank: {t_bank * 1e6:.1f} us per control step with the terms, "
            f"{(t_bank - t_terms) * 1e6:.1f} us without"
        )
        for name in LEARNED:  # the learned detectors (bdob_gym.learn), terms given, not in the bank
            det = detectors.make(name, robot, nominal=nominal)
            t_on = best_time(partial(run_online, det, rec, terms)) / T
            t_off = best_time(partial(det.evaluate, rec, batch))
            cost = row(t_on, t_terms, T / t_off, t_off / t_batch)
            print(f"  {name:18s} {cost}   (learned, shipped weights)")


if __name__ == "__main__":
    main()
