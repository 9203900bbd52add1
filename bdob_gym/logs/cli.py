"""The real-log commands: ``bdob-gym calibrate`` and ``bdob-gym score`` (the same detectors, matching and
intervals as the benchmark, on the logs that real arms write)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from bdob_gym.logs import clean, columns, scoring, thresholds
from bdob_gym.logs.read import Log, load
from bdob_gym.logs.vendor import NAME as VENDOR

EXAMPLES = """examples:
  bdob-gym calibrate --log free1.csv free2.csv --robot panda --out thresholds.json
  bdob-gym calibrate --log touches.csv.gz --format franka --robot franka_panda --guard-s 1 --out th.json
  bdob-gym score --log touches.csv.gz --format franka --robot franka_panda --thresholds th.json
  bdob-gym score --log my_arm.txt --columns my_arm.toml --robot my_arm.xml --thresholds th.json --sort
  bdob-gym score --log run.csv --robot panda --thresholds th.json --detector-param bdob.k_noise=80
"""


def _add_log_arguments(p: argparse.ArgumentParser, *, detectors: bool = True) -> None:
    p.add_argument("--log", required=True, nargs="+", help="log file(s): CSV/TSV (also gzipped) or Parquet")
    p.add_argument("--robot", required=True, help="robot name or MJCF path of the arm the logs come from")
    p.add_argument(
        "--format",
        choices=sorted(columns.formats()),
        help="a shipped log format (default bdob: t, q1..qn, dq1..dqn, tau1..taun [, contact])",
    )
    p.add_argument("--columns", help="a TOML column map for any other delimited file (see docs/real.md)")
    p.add_argument("--sort", action="store_true", help="sort rows by time stamp (and say how many moved)")
    p.add_argument(
        "--max-gap-s",
        type=float,
        default=clean.MAX_GAP_S,
        help="refuse a log whose t jumps by more than this, s: split it there",
    )
    p.add_argument(
        "--no-armature",
        action="store_true",
        help="leave the rotor inertia out of the nominal model: a link-side torque sensor (Franka's) "
        "measures the torque after the gear and does not see it",
    )
    if not detectors:
        return
    p.add_argument(
        "--detectors", help=f"comma-separated names or module:Class (default: all built-in, and {VENDOR})"
    )
    p.add_argument(
        "--detector-param",
        action="append",
        metavar="DET.KEY=VALUE",
        help="a detector parameter, e.g. bdob.k_noise=80 (repeatable; dt_max defaults to "
        f"{scoring.DT_MAX_FACTOR:g} x the log's median period)",
    )


def add_parsers(sub: argparse._SubParsersAction, **kw) -> None:
    """The ``calibrate`` and ``score`` subcommands."""
    cal = sub.add_parser(
        "calibrate",
        help="thresholds from collision-free logs (or the label-free stretches of labelled ones)",
        epilog=EXAMPLES,
        **kw,
    )
    _add_log_arguments(cal)
    cal.add_argument(
        "--guard-s",
        type=float,
        default=scoring.GUARD_S,
        help="leave out rows closer than this to any labelled row, s",
    )
    cal.add_argument(
        "--margin", type=float, default=0.25, help="thresholds this far above the collision-free peak"
    )
    cal.add_argument("--out", required=True, help="the thresholds file (JSON) to write")
    score = sub.add_parser(
        "score", help="score detectors on your own robot's logs (labelled touches)", epilog=EXAMPLES, **kw
    )
    _add_log_arguments(score)
    score.add_argument(
        "--thresholds",
        help="thresholds file from bdob-gym calibrate (or score --out); without it, each log's label-free "
        "stretches calibrate (and its false alarms are not reported)",
    )
    score.add_argument(
        "--label-tolerance-ms",
        type=float,
        default=0.0,
        help="an alarm up to this long before a labelled onset detects it (button and glove labels lag)",
    )
    score.add_argument(
        "--guard-s", type=float, default=scoring.GUARD_S, help="guard band of self-calibration, s"
    )
    score.add_argument("--out", help="write the results (and the thresholds used) as JSON here")


def add_model_parsers(sub: argparse._SubParsersAction, **kw) -> None:
    """The ``check-model`` and ``identify`` subcommands: the nominal model against collision-free logs."""
    model_examples = """examples:
  bdob-gym check-model --log free.csv --robot panda
  bdob-gym identify --log free1.csv free2.csv --robot panda --out panda_identified.xml
  bdob-gym score --log run.csv --robot panda_identified.xml --thresholds th.json
"""
    check = sub.add_parser(
        "check-model",
        help="compare the nominal model's torque with collision-free logs: RMS per joint, gravity at "
        "standstill, the worst stretch",
        epilog=model_examples,
        **kw,
    )
    ident = sub.add_parser(
        "identify",
        help="fit the arm's inertial parameters and friction to collision-free logs (Pinocchio's regressor, "
        "physically consistent) and write an MJCF the other commands take",
        epilog=model_examples,
        **kw,
    )
    for p in (check, ident):
        _add_log_arguments(p, detectors=False)
        p.add_argument(
            "--guard-s",
            type=float,
            default=scoring.GUARD_S,
            help="leave out rows closer than this to any labelled row, s",
        )
    check.add_argument("--out", help="write the comparison as JSON here")
    ident.add_argument("--out", required=True, help="the identified MJCF to write")
    ident.add_argument(
        "--holdout",
        type=float,
        default=0.2,
        help="fraction of each log, at its end, held out to report the fit",
    )
    ident.add_argument("--no-friction", action="store_true", help="keep the catalogue friction")
    ident.add_argument("--report", help="write the fit and its held-out report as JSON here")


MIN_SPAN_RAD = 0.2
"""Smallest range of joint positions (rad, on some joint) over which `identify` is run: below it the logs
hold one pose, where gravity and torque offsets are one and the same column of the regressor."""


def _free_recordings(logs: list[Log], guard_s: float):
    """The collision-free stretches of ``logs`` as recordings (all of a log without labels)."""
    recs = [scoring.part(log.recording, s) for log in logs for s in scoring.stretches(log, guard_s)]
    if not recs:
        raise scoring.ScoreError(
            "no collision-free stretch in the logs (farther than --guard-s from every label): give "
            "collision-free logs"
        )
    return recs


def _check_model(args, robot, logs: list[Log]) -> int:
    from bdob_gym import identification

    report = identification.check_model(robot, _free_recordings(logs, args.guard_s))
    print(report.to_text())
    if args.out:
        thresholds.write(
            args.out, {"format": "bdob-gym check-model", "robot": robot.name, **report.to_dict()}
        )
    return 0


def _identify(args, robot, logs: list[Log]) -> int:
    from bdob_gym import identification

    _check_number("--holdout", args.holdout, 0.0, 0.9)
    recordings = _free_recordings(logs, args.guard_s)
    span = np.max([rec.q.max(axis=0) - rec.q.min(axis=0) for rec in recordings], axis=0)
    if np.all(span < MIN_SPAN_RAD):
        raise scoring.ScoreError(
            f"the logs hold one pose (q spans at most {span.max():.3g} rad on any joint): gravity and torque "
            "offsets cannot be told apart there; identify needs motion that excites the dynamics (the arm's "
            f"task cycle, or single-joint sweeps of at least {MIN_SPAN_RAD:g} rad)"
        )
    fit = identification.identify(robot, recordings, holdout=args.holdout, friction=not args.no_friction)
    print(fit.to_text())
    path = fit.write_mjcf(args.out)
    if args.report:
        thresholds.write(args.report, {"format": "bdob-gym identify", "robot": robot.name, **fit.to_dict()})
    print(f"identified model written to {path}: pass it as --robot {path}")
    return 0


def _names(args, logs: list[Log], given: dict | None) -> list[str]:
    if args.detectors:
        names = [n.strip() for n in args.detectors.split(",") if n.strip()]
        if not names:
            raise ValueError("--detectors names no detector")
        return names
    if given:
        return list(given)
    from bdob_gym.detectors.registry import BUILTIN

    vendor = [VENDOR] if all(log.tau_vendor is not None for log in logs) else []
    return list(BUILTIN) + vendor


def _load(args, robot) -> list[Log]:
    cmap = columns.column_map(args.format, args.columns)
    logs = [load(p, robot, cmap=cmap, sort=args.sort, max_gap_s=args.max_gap_s) for p in args.log]
    for log in logs:
        print(f"{log.path.name}: {log.time_line.describe()}")
    return logs


def without_armature(robot):
    """``robot`` with no rotor inertia in its nominal model (for a link-side torque sensor)."""
    import dataclasses

    return dataclasses.replace(robot, armature=np.zeros(robot.dof))


def _check_number(flag: str, value: float, low: float, high: float) -> None:
    if not (np.isfinite(value) and low <= value <= high):
        raise ValueError(f"{flag} must lie in [{low:g}, {high:g}], got {value!r}")


def run(args) -> int:
    from bdob_gym import robots

    _check_number("--max-gap-s", args.max_gap_s, 1e-4, 3600)
    _check_number("--guard-s", args.guard_s, 0, 60)
    if args.command == "calibrate":
        _check_number("--margin", args.margin, 0, 10)
    elif args.command == "score":
        _check_number("--label-tolerance-ms", args.label_tolerance_ms, 0, 1000)
    if args.out:
        out = Path(args.out)
        if out.is_dir():
            raise ValueError(f"--out {out} is a folder; give a file name")
        if not out.parent.is_dir():
            raise ValueError(f"--out {out}: folder {out.parent} does not exist")
    robot = robots.resolve(args.robot)
    if args.no_armature:
        robot = without_armature(robot)
    logs = _load(args, robot)
    commands = {"calibrate": _calibrate, "score": _score, "check-model": _check_model, "identify": _identify}
    return commands[args.command](args, robot, logs)


def _calibration_doc(robot, cals: list[scoring.Calibrated], summary: dict) -> dict:
    from bdob_gym.benchmark import stats

    hours = summary["free_time_s"] / 3600
    summary = summary | {
        "false_alarm_bound_per_hour": stats.rate_upper_bound(0, hours),
        "bound": "one-sided exact Poisson 95 % bound on the false-alarm rate, from 0 alarms in the free time "
        "(thresholds above every calibration peak); it holds for new data of the same conditions",
    }
    detectors = {
        c.spec: {
            "thresholds": c.thresholds.tolist(),
            "peak": c.peak.tolist(),
            "units": c.units,
            "class": c.class_path,
            "params": c.params,
            "overrides": c.overrides,
        }
        for c in cals
    }
    return thresholds.document(robot.name, detectors, summary)


def _calibrate(args, robot, logs: list[Log]) -> int:
    names = _names(args, logs, None)
    params = scoring.parse_params(args.detector_param or [], names)
    cals, summary = scoring.calibrate_logs(
        names, robot, logs, params=params, guard_s=args.guard_s, margin=args.margin
    )
    doc = _calibration_doc(robot, cals, summary)
    thresholds.write(args.out, doc)
    cal = doc["calibration"]
    print(
        f"calibrated on {cal['free_time_s']:.1f} s of collision-free data ({cal['stretches']} stretches, "
        f"{cal['rows']} rows, guard {args.guard_s:g} s around labels); 0 alarms in it bound the false-alarm "
        f"rate below {cal['false_alarm_bound_per_hour']:.3g} per hour (95 %, one-sided)"
    )
    width = max(len(c.spec) for c in cals)
    print(f"{'detector':<{width}} | units | thresholds per joint")
    for c in cals:
        print(f"{c.spec:<{width}} | {c.units} | {' '.join(f'{v:.3g}' for v in c.thresholds)}")
    if "franka" in doc:
        print("Franka's form (setCollisionBehavior, from vendor_estimate):")
        print(doc["franka"]["setCollisionBehavior"]["cpp"])
    print(f"thresholds written to {args.out}")
    return 0


def _score(args, robot, logs: list[Log]) -> int:
    from bdob_gym.detectors.base import StopRule

    given = thresholds.read(args.thresholds, robot.dof) if args.thresholds else None
    names = _names(args, logs, given)
    params = scoring.parse_params(args.detector_param or [], names)
    if given is not None:
        unset = [n for n in names if n not in given and not n.startswith(f"{VENDOR}@")]
        if unset:
            raise ValueError(
                f"{args.thresholds} has no thresholds for {', '.join(unset)} (it has {', '.join(given)}); "
                "name only those with --detectors, or calibrate them with bdob-gym calibrate"
            )
        for name in names:
            stored = given[name]["overrides"] if name in given else None
            if stored is not None:
                thresholds.check_overrides(args.thresholds, name, stored, params.get(name, {}))
                params[name] = stored | params.get(name, {})
    tolerance = args.label_tolerance_ms / 1e3
    per_log, table, used = [], {}, {}
    for log in logs:
        if given is None:
            if log.contact is None or not log.contact.any():
                raise scoring.ScoreError(
                    f"{log.path}: no contact labels and no --thresholds: there is nothing to score and "
                    "nothing to calibrate on apart from the log itself; calibrate on collision-free logs "
                    "with bdob-gym calibrate, then score with --thresholds"
                )
            cals, _ = scoring.calibrate_logs(names, robot, [log], params=params, guard_s=args.guard_s)
            rules = {c.spec: StopRule(thresholds=c.thresholds) for c in cals}
        else:
            rules = {n: StopRule(thresholds=given[n]["thresholds"]) for n in names if n in given}
        rows = []
        for name in names:
            if name == VENDOR:
                dets = scoring.vendor_rows(robot, rules[name])
            else:
                det = scoring.make_for_log(name, robot, log.period_s, params.get(name))
                if rules[name].thresholds.shape != (det.channels,):
                    raise ValueError(
                        f"{args.thresholds}: {name!r} needs {det.channels} thresholds (one per channel), "
                        f"got {len(rules[name].thresholds)}"
                    )
                det.stop = rules[name]
                dets = [det]
                used[name] = {
                    "thresholds": rules[name].thresholds.tolist(),
                    "class": f"{type(det).__module__}:{type(det).__qualname__}",
                    "params": scoring.effective_params(det),
                    "overrides": {
                        k: list(v) if isinstance(v, tuple) else v for k, v in params.get(name, {}).items()
                    },
                }
            for det in dets:
                row = scoring.score(
                    det, log, tolerance_s=tolerance, name=det.name if name == VENDOR else name
                )
                try:
                    scoring.check_result(row, log)
                except scoring.ScoreError:
                    for reason, count in scoring.summarise_faults(det, log)[:3]:
                        print(f"  {row['detector']}: {count} samples: {reason}", file=sys.stderr)
                    raise
                rows.append(row)
                table.setdefault(row["detector"], []).append(row)
                if det.name.startswith(VENDOR):
                    used[det.name] = {
                        "thresholds": row["thresholds"],
                        "class": "bdob_gym.logs.vendor:VendorEstimate",
                    }
        per_log.append({"log": str(log.path), "time_line": log.time_line.to_dict(), "results": rows})
    pooled = [scoring.pool(rows) for rows in table.values()]
    if given is None:
        for row in pooled:
            row["false_alarms_per_hour"] = row["false_alarms_per_hour_ci"] = None
            row["false_alarms_note"] = "not reported: thresholds calibrated on these logs' own free time"
    _refuse_all_zero(pooled, given is None)
    if args.out:
        thresholds.write(
            args.out,
            {
                "format": "bdob-gym score",
                "version": 2,
                "robot": robot.name,
                "label_tolerance_ms": args.label_tolerance_ms,
                "thresholds_from": args.thresholds or "self-calibration on each log's label-free stretches",
                "detectors": used,
                "results": pooled,
                "per_log": per_log,
            },
        )
    print(render(pooled, self_calibrated=given is None))
    return 0


def _refuse_all_zero(pooled: list[dict], self_calibrated: bool) -> None:
    if all(r["collisions"] == 0 for r in pooled) and all(r["free_time_s"] == 0 for r in pooled):
        raise scoring.ScoreError(
            "the logs hold neither a labelled collision nor collision-free time: nothing to score"
        )
    if any(r["collisions"] for r in pooled) and all(
        r["detected"] == 0 and r["false_alarms"] == 0 for r in pooled
    ):
        raise scoring.ScoreError(
            f"no detector raised a single alarm on {pooled[0]['collisions']} labelled collisions: thresholds "
            "lie above everything in these logs (wrong robot, wrong units, or thresholds of another arm?)"
        )


def _interval(value, ci, fmt: str) -> str:
    if value is None:
        return "n/a"
    text = format(value, fmt)
    return f"{text} [{format(ci[0], fmt)}, {format(ci[1], fmt)}]" if ci else text


def render(rows: list[dict], *, self_calibrated: bool = False) -> str:
    """The table a user reads: detections with their exact interval, false alarms on the free time with
    theirs, delay, fault stops, time in fault and on alarm."""
    header = [
        "detector",
        "detected / collisions",
        "fault-stopped",
        "det. rate [95 % CI]",
        "false alarms (free s)",
        "FA/h [95 % CI]",
        "delay ms (median, p95)",
        "fault stops",
        "in fault s",
        "on alarm s",
    ]
    lines = [" | ".join(header), " | ".join("---" for _ in header)]
    for r in rows:
        delay = (
            "n/a" if r["delay_ms_median"] is None else f"{r['delay_ms_median']:.0f}, {r['delay_ms_p95']:.0f}"
        )
        lines.append(
            " | ".join(
                [
                    r["detector"],
                    f"{r['detected']} / {r['collisions']}",
                    str(r["fault_stopped"]),
                    _interval(r["detection_rate"], r["detection_rate_ci"], ".3f"),
                    f"{r['false_alarms']} ({r['free_time_s']:.1f})",
                    _interval(r["false_alarms_per_hour"], r["false_alarms_per_hour_ci"], ".3g"),
                    delay,
                    str(r["fault_stops"]),
                    f"{r['fault_time_s']:.2f}",
                    f"{r['alarm_time_s']:.2f}",
                ]
            )
        )
    if self_calibrated:
        lines.append(
            "thresholds calibrated on these logs' own label-free stretches: false alarms per hour are not "
            "reported (calibrate on other logs with bdob-gym calibrate, then score with --thresholds)"
        )
    free = rows[0]["free_time_s"] if rows else 0.0
    if rows and not self_calibrated and 0 < free < 3 * 3600:
        lines.append(
            f"collision-free time {free:.1f} s: 0 false alarms bound the rate only below "
            f"{3.0 / (free / 3600):.3g} per hour (95 %)"
        )
    return "\n".join(lines)
