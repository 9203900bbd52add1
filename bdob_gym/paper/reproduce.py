"""Reproduce Jung et al. 2014 (docs/paper.md): the simulation case, the experiment case and Table 1,
each number beside the paper's, with the targets checked and said plainly when missed.

    bdob-gym reproduce --out docs/reproduction        (full)
    bdob-gym reproduce --quick --out runs/repro       (CI-sized: fewer seeds and cycles)

Writes ``paper.json`` (every measured number), ``REPRODUCTION.md`` (the table: paper, ours, target, met;
the measured reasons of every target missed, `bdob_gym.paper.diagnosis`; the ablation of item 5,
`bdob_gym.paper.ablation`) and PNG figures (``fig2_simulation.png``, ``fig5_experiment.png``,
``table1_spectrum.png``, ``ablation_sweeps.png``, ``ablation_tradeoff.png``).
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bdob_gym import analysis, detectors, reactions
from bdob_gym.benchmark.episodes import Episode, run_env
from bdob_gym.benchmark.runner import write_atomic
from bdob_gym.contacts import ContactSpec
from bdob_gym.detectors import StopRule
from bdob_gym.envs.policy import DetectorPolicy
from bdob_gym.envs.stop_signal import StopSignalEnv
from bdob_gym.nominal import NominalModel
from bdob_gym.paper import ablation, ablation_report, diagnosis, reduction, reduction_report
from bdob_gym.robots import catalogue

PAPER_SIM_THRESHOLDS = (0.02, 0.01)  # N m, joint 1 and 2 (paper section 4.1)
PAPER_EXP_THRESHOLD = 1.0  # N m (paper section 4.2)
SIM_U_VALUES = (2.0, 20.0, 100.0)  # rad/s: BdDOB's corner at standstill, default first (the paper gives none)


@dataclass(frozen=True)
class Setup:
    """The conditions of one column of the scorecard: ``controller_model`` of the simulation case
    (`bdob_gym.simulation.ArmSimulation`), ``sensors`` of the experiment case
    (`bdob_gym.simulation.sensors`)."""

    name: str
    label: str
    controller_model: str
    sensors: str
    description: str


SETUPS = (
    Setup(
        "ours",
        "ours (realistic)",
        "nominal",
        "realistic",
        "the simulation's controller knows only the nominal model, as a real one does; the experiment's "
        "joint velocity comes from the drive with 0.002 rad/s noise (sensor preset `realistic`)",
    ),
    Setup(
        "paper_likely",
        "ours (paper's likely setup)",
        "true",
        "motor_encoder",
        "the simulation's controller runs on the true model and only the observer's model is wrong, as "
        "simulation studies often set it up; the experiment's joint velocity comes from differencing a "
        "motor-side encoder of 2^17 counts behind a 100:1 gear at 1 kHz (sensor preset `motor_encoder`, "
        "4.8e-4 rad/s resolution)",
    ),
)


def _record(env: StopSignalEnv, seed: int, plant_seed: int | None = None) -> Episode:
    return run_env(env, seed, plant_seed)


# -- simulation case (section 4.1, Figs. 1-2) -------------------------------------------------------------
def simulation_case(seeds: list[int], controller_model: str = "nominal") -> tuple[dict, list]:
    """The paper's simulation case (planar2 holding its pose, a 5 kg unmodelled payload, one impact on
    link 1), with the controller on the nominal or the true model (``controller_model``). Beside it, the
    same seeds with the exact model: what BdDOB shows outside the collision when there is no model error
    at all (its band's own response to the impact) is the floor of the ratio target."""
    robot = catalogue.make("planar2")
    nominal = NominalModel(robot)
    env, exact_env = (
        StopSignalEnv(
            robot,
            task="hold",
            model_error=error,
            sensors="ideal",
            contacts="paper_sim",
            default_steps=2000,
            controller_model=controller_model,
        )
        for error in ("paper_sim", "exact")
    )
    rob_fluct, ratio, false_alarms, detected, delays = [], [], 0, 0, []
    by_U: dict[float, dict] = {}
    figure = None
    for seed in seeds:
        run = _record(env, seed)
        rec = run.recording
        terms = nominal.terms_batch(rec.q, rec.dq)
        rob = detectors.make("rob", robot, nominal=nominal).evaluate(rec, terms).signal
        bdob_det = detectors.make(
            "bdob", robot, nominal=nominal, stop=StopRule(thresholds=PAPER_SIM_THRESHOLDS)
        )
        out = bdob_det.evaluate(rec, terms)
        c = run.contacts[0]
        t = rec.t
        inside = (t >= c.onset) & (t <= c.end + 0.1)
        after = t > c.end + 0.05
        static = rob[t < c.onset].mean(axis=0)  # the unmodelled payload's static torque
        rob_fluct.append(0.5 * (rob[after].max(axis=0) - rob[after].min(axis=0)))
        rob_outside = np.sqrt(np.mean((rob[~inside] - static) ** 2, axis=0))
        bdob_outside = np.sqrt(np.mean(out.signal[~inside] ** 2, axis=0))
        ratio.append(bdob_outside / rob_outside)
        twin = _record(exact_env, seed)
        twin_t, twin_c = twin.recording.t, twin.contacts[0]
        twin_inside = (twin_t >= twin_c.onset) & (twin_t <= twin_c.end + 0.1)
        for U in SIM_U_VALUES:  # the same recordings with other corners at standstill
            entry = by_U.setdefault(
                U, {"ratio": [], "false_alarms": 0, "exact_ratio": [], "exact_false_alarms": 0}
            )
            for record, outside, tag in ((rec, ~inside, ""), (twin.recording, ~twin_inside, "exact_")):
                y = detectors.make(
                    "bdob", robot, nominal=nominal, U=U, stop=StopRule(thresholds=PAPER_SIM_THRESHOLDS)
                ).evaluate(record)
                entry[tag + "ratio"].append(np.sqrt(np.mean(y.signal[outside] ** 2, axis=0)) / rob_outside)
                entry[tag + "false_alarms"] += int(np.any(y.alarm & outside))
        false_alarms += int(np.any(out.alarm & ~inside))
        hits = np.flatnonzero(out.alarm & inside)
        if len(hits):
            detected += 1
            delays.append((t[hits[0]] - c.onset) * 1e3)
        if figure is None:
            figure = [t, rob, out.signal, c]
    result = {
        "seeds": len(seeds),
        "controller_model": controller_model,
        "rob_fluctuation_after_collision_nm": np.mean(rob_fluct, axis=0).tolist(),
        "bdob_over_rob_rms_outside_collision": np.mean(ratio, axis=0).tolist(),
        "bdob_over_rob_rms_outside_collision_exact_model": np.mean(
            by_U[SIM_U_VALUES[0]]["exact_ratio"], axis=0
        ).tolist(),
        "bdob_false_alarm_episodes_exact_model": by_U[SIM_U_VALUES[0]]["exact_false_alarms"],
        "by_U": [
            {
                "U": U,
                "bdob_over_rob_rms_outside_collision": np.mean(e["ratio"], axis=0).tolist(),
                "bdob_false_alarm_episodes": e["false_alarms"],
                "exact_model_bdob_over_rob_rms_outside_collision": np.mean(e["exact_ratio"], axis=0).tolist(),
                "exact_model_bdob_false_alarm_episodes": e["exact_false_alarms"],
            }
            for U, e in by_U.items()
        ],
        "bdob_false_alarm_episodes": false_alarms,
        "bdob_detected": detected,
        "bdob_delay_ms_median": float(np.median(delays)) if delays else None,
    }
    return result, figure


# -- experiment case (section 4.2, Figs. 3-5, Table 2) --------------------------------------------------
def experiment_case(
    robots_instances: list[int],
    free_cycles: int,
    collisions_per_robot: int,
    reaction_names: tuple[str, ...] | None = None,
    sensors: str = "realistic",
) -> tuple[dict, list]:
    """The paper's experiment case (keti7 on its cycle, sensor preset ``sensors``); ``reaction_names``:
    the stop reactions the stop-on-detection row runs (default every one, `bdob_gym.reactions.names`).

    Contacts land on every link. Each collision is labelled from the physics: the link that took the
    largest share of the impulse, whether only the fixed base took force, whether its true external joint
    torque rose above the observable floor (`bdob_gym.benchmark.matching`); detection is reported on all
    of them and on the links beyond the first two joints, each miss with its reason."""
    robot = catalogue.make("keti7")
    nominal = NominalModel(robot)
    cycle_s = 4.0
    free_env = StopSignalEnv(
        robot,
        task="paper_cycle",
        model_error="paper",
        sensors=sensors,
        contacts="off",
        default_steps=int(free_cycles * cycle_s * 1000),
    )
    hit_spec = ContactSpec(
        rate_per_s=0.5,
        mix={"transient": 1.0},
        first_onset_s=0.7,
        first_jitter_s=1.5,
        separation_s=1.0,
        regions=("hand", "lower_arm", "upper_arm", "chest"),
        run_into_share=0.5,
    )
    hit_env = StopSignalEnv(
        robot,
        task="paper_cycle",
        model_error="paper",
        sensors=sensors,
        contacts=hit_spec,
        default_steps=int(cycle_s * 1000),
    )
    rob_fa, bdob_fa, bdob_cal_fa, delays = 0, 0, 0, []
    cycles, bdob_thresholds, swing = 0, [], []
    labelled: list[dict] = []  # every collision: its physics labels, detected or not, why not
    figure = None
    # closed loop: stop delay from the first collision (ms); its (open, closed, limit) force, N
    stops, forces, first_detected, detected_not_stopped = [], [], 0, 0
    stopped_before: list[float] = []  # the stop times (s from the episode's start) of runs stopped early
    by_reaction: dict[str, list[float]] = {}  # reaction -> the first collision's peak force per run, N
    for plant in robots_instances:
        calib = _record(free_env, seed=10_000 + plant, plant_seed=plant)
        test = _record(free_env, seed=20_000 + plant, plant_seed=plant)
        cycles += free_cycles
        cal_terms = nominal.terms_batch(calib.recording.q, calib.recording.dq)
        terms = nominal.terms_batch(test.recording.q, test.recording.dq)
        rob1 = detectors.make("rob", robot, nominal=nominal, stop=StopRule(thresholds=PAPER_EXP_THRESHOLD))
        rob_out = rob1.evaluate(test.recording, terms)
        rob_fa += _events(test.recording.t, rob_out.alarm)
        bdob1 = detectors.make("bdob", robot, nominal=nominal, stop=StopRule(thresholds=PAPER_EXP_THRESHOLD))
        bdob_out = bdob1.evaluate(test.recording, terms)
        bdob_fa += _events(test.recording.t, bdob_out.alarm)
        calibrated = detectors.make("bdob", robot, nominal=nominal)
        rule = detectors.calibrate(calibrated, [(calib.recording, cal_terms)])
        bdob_thresholds.append(np.asarray(rule.thresholds, dtype=float))
        bdob_cal_fa += _events(test.recording.t, calibrated.evaluate(test.recording, terms).alarm)
        moving = test.recording.t > 0.5
        swing.append([float(rob_out.signal[moving].min()), float(rob_out.signal[moving].max())])
        for k in range(collisions_per_robot):
            run = _record(hit_env, seed=30_000 + 100 * plant + k, plant_seed=plant)
            hits = [c for c in run.contacts if c.collision]
            if not hits:
                continue
            t = run.recording.t
            out = calibrated.evaluate(run.recording)
            for c in hits:
                window = (t >= c.onset) & (t <= min(c.end + 0.1, c.onset + 1.0))
                alarm = np.flatnonzero(out.alarm & window)
                peak = np.abs(out.signal[window]).max(axis=0) / rule.thresholds
                labelled.append(
                    {
                        "region": c.region,
                        "link": c.link,
                        "distal": c.link in ablation.DISTAL_LINKS,
                        "peak_force_n": c.peak_force,
                        "tau_ext_peak_nm": float(np.max(np.abs(c.tau_ext_peak)))
                        if len(c.tau_ext_peak)
                        else None,
                        "signal_over_threshold": float(peak.max()),
                        "detected": bool(len(alarm)),
                        "miss": None if len(alarm) else miss_reason(c),
                    }
                )
                if len(alarm) and labelled[-1]["distal"]:
                    delays.append((t[alarm[0]] - c.onset) * 1e3)
            # the same episode with the calibrated BdDOB stopping the arm on its alarm (item 3: stop on
            # detection): the brake within 0.2 s, then hold; the first collision's force with and without
            stopper = detectors.make(
                "bdob", robot, nominal=nominal, stop=StopRule(thresholds=rule.thresholds)
            )
            closed = run_env(hit_env, 30_000 + 100 * plant + k, plant, policy=DetectorPolicy(stopper))
            first = hits[0]
            closed_first = next((c for c in closed.contacts if c.collision), None)
            window_end = min(first.end + 0.1, first.onset + 1.0)
            stopped = closed.stop_time is not None and closed.stop_time >= first.onset
            if stopped:
                stops.append((closed.stop_time - first.onset) * 1e3)
            if closed.stop_time is not None and closed.stop_time < first.onset:  # a false alarm first
                stopped_before.append(closed.stop_time)
            window = (t >= first.onset) & (t <= window_end)
            if np.any(out.alarm & window):
                first_detected += 1
                # the arm must be stopped by the end of the detection window, by this alarm or an earlier one
                detected_not_stopped += closed.stop_time is None or closed.stop_time > window_end
            if closed_first is not None:
                forces.append((first.peak_force, closed_first.peak_force, first.limit))
            # the same stop with every other reaction (item 5 of the reactions issue), fed BdDOB's estimate
            for name in reaction_names or reactions.names():
                if name == reactions.DEFAULT:
                    peak = None if closed_first is None else closed_first.peak_force
                else:
                    hit_env.sim.controller.set_reaction(name)
                    stopper = detectors.make(
                        "bdob", robot, nominal=nominal, stop=StopRule(thresholds=rule.thresholds)
                    )
                    other = run_env(hit_env, 30_000 + 100 * plant + k, plant, policy=DetectorPolicy(stopper))
                    hit_env.sim.controller.set_reaction(reactions.DEFAULT)
                    peak = next((c.peak_force for c in other.contacts if c.collision), None)
                if peak is not None:
                    by_reaction.setdefault(name, []).append(peak)
            # the figure (the paper's Fig. 5): the first detected collision on a distal link
            shown = [
                c for c, r in zip(hits, labelled[-len(hits) :], strict=True) if r["detected"] and r["distal"]
            ]
            if figure is None and shown:
                rob_sig = detectors.make("rob", robot, nominal=nominal).evaluate(run.recording).signal
                figure = [t, run.recording.tau, rob_sig, out.signal, rule.thresholds, shown[0]]
    standstill = _standstill_offsets(robot, nominal, robots_instances)
    result = {
        "robots": len(robots_instances),
        "collision_free_cycles": cycles,
        "rob_false_alarms_at_1nm": rob_fa,
        "bdob_false_alarms_at_1nm": bdob_fa,
        "bdob_calibrated_threshold_nm_max": float(np.max(bdob_thresholds)),
        "bdob_calibrated_threshold_nm_min": float(np.min(bdob_thresholds)),
        "bdob_calibrated_threshold_lowest_joint": int(np.argmin(np.min(bdob_thresholds, axis=0))) + 1,
        "bdob_false_alarms_calibrated": bdob_cal_fa,
        **_detection(labelled),
        "bdob_delay_ms_median": float(np.median(delays)) if delays else None,
        "bdob_delay_ms_p95": float(np.percentile(delays, 95)) if delays else None,
        "rob_swing_nm": [min(a for a, _ in swing), max(b for _, b in swing)],
        "stop_runs": sum(1 for _ in forces),
        "stopped_runs": len(stops),
        "first_collision_detected_runs": first_detected,
        "detected_not_stopped_runs": detected_not_stopped,
        "stopped_before_first_collision_runs": len(stopped_before),
        "stopped_before_first_collision_at_s": stopped_before,
        "stop_delay_ms_median": float(np.median(stops)) if stops else None,
        "first_collision_peak_n_median_open_closed": (
            [float(np.median([f[0] for f in forces])), float(np.median([f[1] for f in forces]))]
            if forces
            else None
        ),
        "first_collision_within_limit_open_closed": [
            sum(f[0] <= f[2] for f in forces),
            sum(f[1] <= f[2] for f in forces),
        ],
        "standstill_offset_rob_nm": standstill[0],
        "standstill_offset_bdob_nm": standstill[1],
        "first_collision_peak_n_no_stop": _median_ci([f[0] for f in forces]),
        "first_collision_peak_n_by_reaction": {name: _median_ci(v) for name, v in by_reaction.items()},
    }
    return result, figure


def miss_reason(contact) -> str:
    """Why a joint-torque detector missed ``contact`` (its physics labels, `bdob_gym.truth.Contact`):
    ``base`` (only bodies that no joint moves took force), ``unobservable`` (the true external joint
    torque stayed below `bdob_gym.benchmark.matching.OBSERVABLE_FLOOR_NM`), else ``below threshold``."""
    from bdob_gym.benchmark import matching

    if matching.is_base(contact):
        return "base"
    if not matching.is_observable(contact):
        return "unobservable"
    return "below threshold"


MISS_REASONS = ("base", "unobservable", "below threshold")


def _detection(labelled: list[dict]) -> dict:
    """Detection counts on the distal links (the paper's figure: ``collisions``, ``bdob_detected``,
    ``bdob_missed``) and on all links (``all_links``), with the misses counted by reason."""

    def counts(rows: list[dict]) -> dict:
        return {
            "collisions": len(rows),
            "detected": sum(r["detected"] for r in rows),
            "missed_by_reason": {k: sum(r["miss"] == k for r in rows) for k in MISS_REASONS},
        }

    distal = [r for r in labelled if r["distal"]]
    return {
        "collisions": len(distal),
        "bdob_detected": sum(r["detected"] for r in distal),
        "bdob_missed": [r for r in distal if not r["detected"]],
        "distal_links": counts(distal),
        "all_links": {**counts(labelled), "missed": [r for r in labelled if not r["detected"]]},
    }


def _median_ci(values: list[float], draws: int = 2000, seed: int = 0) -> dict:
    """Median of ``values`` with a 95 % percentile-bootstrap interval over the runs (seeded)."""
    if not values:
        return {"median": None, "ci": [None, None], "runs": 0}
    v = np.asarray(values, dtype=float)
    medians = np.median(np.random.default_rng(seed).choice(v, size=(draws, len(v))), axis=1)
    low, high = np.percentile(medians, [2.5, 97.5])
    return {"median": float(np.median(v)), "ci": [float(low), float(high)], "runs": len(v)}


def _events(t: np.ndarray, alarm: np.ndarray) -> int:
    from bdob_gym.benchmark.matching import alarm_events

    return len(alarm_events(t, alarm))


def _standstill_offsets(robot, nominal, plants: list[int]) -> tuple[float, float]:
    """Mean |signal| of ROB and BdDOB over the last second of 3 s at rest (home pose, sensor offsets)."""
    env = StopSignalEnv(
        robot, task="hold", model_error="paper", sensors="realistic", contacts="off", default_steps=3000
    )
    rob, bdob = [], []
    for plant in plants:
        run = _record(env, seed=40_000 + plant, plant_seed=plant)
        late = run.recording.t > 2.0
        terms = nominal.terms_batch(run.recording.q, run.recording.dq)
        for name, store in (("rob", rob), ("bdob", bdob)):
            signal = detectors.make(name, robot, nominal=nominal).evaluate(run.recording, terms).signal
            store.append(np.mean(np.abs(signal[late])))
    return float(np.mean(rob)), float(np.mean(bdob))


# -- Table 1 -----------------------------------------------------------------------------------------------
def table1(duration_s: float) -> list[dict]:
    rows = []
    for n in range(2, 8):
        report = analysis.boundary_check(
            analysis.roll_pitch_chain(n), model_error="paper", w_max=1.0, duration_s=duration_s, seed=n
        )
        rows.append(
            {
                "n": n,
                "paper_bound_w_max": 2 * (n - 1),
                "fraction_below": report.fraction_below,
                "highest_99_9_w_max": report.highest,
            }
        )
    return rows


# -- report --------------------------------------------------------------------------------------------------
def _targets(
    sim: dict, exp: dict, red: dict, min_collisions: int = 20
) -> list[tuple[str, str, str, str, bool]]:
    """(quantity, paper, ours, target, met); ``red``: `bdob_gym.paper.reduction.by_cause` under the
    setup's sensors; ``min_collisions``: 20, fewer in the quick variant."""
    alone, _, both, _ = red["rows"]
    f1, f2 = sim["rob_fluctuation_after_collision_nm"]
    r1, r2 = sim["bdob_over_rob_rms_outside_collision"]
    delay = exp["bdob_delay_ms_median"]
    return [
        (
            "Sim: ROB model-error fluctuation after the collision (N m, j1 / j2)",
            "~0.4 / ~0.2",
            f"{f1:.2f} / {f2:.2f}",
            "same order (0.1-2 / 0.05-1)",
            0.1 <= f1 <= 2.0 and 0.05 <= f2 <= 1.0,
        ),
        (
            "Sim: BdDOB RMS outside the collision / ROB's (j1 / j2)",
            "BdDOB leaves only the collision",
            f"{r1:.3f} / {r2:.3f}",
            "< 0.10",
            r1 < 0.1 and r2 < 0.1,
        ),
        (
            "Sim: BdDOB at 0.02 / 0.01 N m: episodes with a false alarm",
            "0",
            f"{sim['bdob_false_alarm_episodes']} of {sim['seeds']}",
            "0",
            sim["bdob_false_alarm_episodes"] == 0,
        ),
        (
            "Sim: BdDOB at 0.02 / 0.01 N m: collisions detected",
            "detected",
            f"{sim['bdob_detected']} of {sim['seeds']}",
            "all",
            sim["bdob_detected"] == sim["seeds"],
        ),
        (
            "Exp: ROB at 1 N m, alarms on collision-free cycles",
            "false-alarms (swings -10..+2 N m)",
            f"{exp['rob_false_alarms_at_1nm']} on {exp['collision_free_cycles']} cycles",
            "> 0",
            exp["rob_false_alarms_at_1nm"] > 0,
        ),
        (
            "Exp: BdDOB at 1 N m, false alarms on collision-free cycles",
            "0",
            f"{exp['bdob_false_alarms_at_1nm']} on {exp['collision_free_cycles']} cycles",
            "0",
            exp["bdob_false_alarms_at_1nm"] == 0,
        ),
        (
            "Exp: BdDOB median delay from contact onset (ms)",
            "5",
            "-" if delay is None else f"{delay:.1f}",
            "<= 5",
            delay is not None and delay <= 5.0,
        ),
        (
            "Exp: collisions on the links beyond the first two joints detected by BdDOB (calibrated "
            "thresholds); misses by reason",
            "detected",
            _detected(exp["distal_links"]),
            f">= {min_collisions} collisions, all detected",
            exp["collisions"] >= min_collisions and exp["bdob_detected"] == exp["collisions"],
        ),
        (
            "Exp: collisions on every link detected by BdDOB (calibrated thresholds); misses by reason",
            "detected",
            _detected(exp["all_links"]),
            f">= {min_collisions} collisions, all observable ones detected",
            exp["all_links"]["collisions"] >= min_collisions
            and exp["all_links"]["missed_by_reason"]["below threshold"] == 0,
        ),
        (
            "Exp: stop on detection, calibrated BdDOB in the loop: runs stopped; median delay onset -> stop;"
            " first collision's peak force without / with the stop (median N; within the ISO limit)",
            "the arm stops",
            (
                f"{exp['stopped_runs']} of {exp['stop_runs']}"
                + (
                    f" (and {exp['stopped_before_first_collision_runs']} before it, on a false alarm)"
                    if exp.get("stopped_before_first_collision_runs")
                    else ""
                )
                + "; "
                + ("-" if exp["stop_delay_ms_median"] is None else f"{exp['stop_delay_ms_median']:.0f} ms")
                + "; "
                + (
                    "-"
                    if exp["first_collision_peak_n_median_open_closed"] is None
                    else "{:.0f} / {:.0f} N".format(*exp["first_collision_peak_n_median_open_closed"])
                )
                + " ({} / {} within)".format(*exp["first_collision_within_limit_open_closed"])
            ),
            "every run whose first collision is detected is stopped by the end of its detection window",
            exp["first_collision_detected_runs"] > 0 and exp["detected_not_stopped_runs"] == 0,
        ),
        _reaction_target(exp),
        (
            "Exp: model-error effect removed by BdDOB, model error alone (1 - RMS(BdDOB) / RMS(ROB), exact "
            "sensors) [95 % interval]",
            "~90 %",
            _pct_ci(alone, "rms_removed"),
            ">= 90 %",
            alone["rms_removed"] >= 0.9,
        ),
        (
            "Exp: the paper's Fig. 5 reading, ROB's fluctuation band over the cycle (max - min) removed by "
            "BdDOB, model error and the setup's sensors [95 % interval]",
            "~90 % (ROB -10 .. +2 N m, BdDOB within about +-1 N m)",
            f"{_pct_ci(both, 'band_removed')} (ROB's band {both['rob_band_nm']:.2f} N m per joint)",
            ">= 90 %",
            both["band_removed"] >= 0.9,
        ),
        (
            "Exp: torque-sensor offset at standstill (mean abs(signal), N m): ROB / BdDOB",
            "~2 / removed",
            f"{exp['standstill_offset_rob_nm']:.2f} / {exp['standstill_offset_bdob_nm']:.3f}",
            "BdDOB < 10 % of ROB",
            exp["standstill_offset_bdob_nm"] < 0.1 * exp["standstill_offset_rob_nm"],
        ),
    ]


def _pct_ci(row: dict, key: str) -> str:
    low, high = row[key + "_ci"]
    return f"{100 * row[key]:.0f} % [{100 * low:.0f}, {100 * high:.0f}]"


def _detected(counts: dict) -> str:
    reasons = ", ".join(f"{k} {v}" for k, v in counts["missed_by_reason"].items() if v)
    return f"{counts['detected']} of {counts['collisions']}" + (f" (missed: {reasons})" if reasons else "")


def _figures(out: Path, sim_fig, exp_fig, table) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    onset_style = dict(color="r", lw=0.8)
    threshold_style = dict(color="k", ls=":", lw=0.9)
    t, rob, bdob, c = sim_fig
    fig, axes = plt.subplots(2, 2, figsize=(9, 5.4), sharex=True)
    for j in range(2):
        axes[0, j].plot(t, rob[:, j], lw=0.8)
        axes[0, j].set_title(f"ROB, joint {j + 1}")
        axes[1, j].plot(t, bdob[:, j], lw=0.8, color="C1")
        axes[1, j].axhline(PAPER_SIM_THRESHOLDS[j], **threshold_style)
        axes[1, j].axhline(-PAPER_SIM_THRESHOLDS[j], **threshold_style)
        axes[1, j].set_title(f"BdDOB, joint {j + 1} (threshold {PAPER_SIM_THRESHOLDS[j]} N m)")
        for ax in axes[:, j]:
            ax.axvline(c.onset, **onset_style)
            ax.set_ylabel("N m")
        axes[1, j].set_xlabel("time (s)")
    fig.suptitle("Simulation case (paper Fig. 2): planar2, 5 kg unmodelled payload, contact on link 1")
    fig.legend(
        [
            Line2D([], [], color="C0", lw=0.8),
            Line2D([], [], color="C1", lw=0.8),
            Line2D([], [], **threshold_style),
            Line2D([], [], **onset_style),
        ],
        ["ROB residual", "BdDOB estimate", "BdDOB threshold, ±", f"contact onset ({c.onset:.3f} s)"],
        loc="upper center",
        ncol=4,
        fontsize=8,
        frameon=False,
        bbox_to_anchor=(0.5, 0.95),
    )
    fig.tight_layout(rect=(0, 0, 1, 0.92))
    fig.savefig(out / "fig2_simulation.png", dpi=110)
    plt.close(fig)
    if exp_fig is not None:
        t, tau, rob, bdob, th, c = exp_fig
        j = int(np.argmax(np.abs(bdob[(t >= c.onset) & (t < c.onset + 0.05)]).max(axis=0)))
        fig, axes = plt.subplots(4, 1, figsize=(8, 8.4))
        for ax, y, title in zip(
            axes[:3], (tau[:, j], rob[:, j], bdob[:, j]), ("torque sensor", "ROB", "BdDOB"), strict=True
        ):
            ax.plot(t, y, lw=0.7)
            ax.axvline(c.onset, **onset_style)
            ax.set_ylabel(f"{title} (N m)")
        axes[2].axhline(th[j], **threshold_style)
        axes[2].axhline(-th[j], **threshold_style)
        fig.legend(
            [
                Line2D([], [], color="C0", lw=0.7),
                Line2D([], [], **threshold_style),
                Line2D([], [], **onset_style),
            ],
            [
                f"joint {j + 1} signal",
                f"BdDOB threshold, ±{th[j]:.2f} N m (calibrated)",
                f"contact onset ({c.onset:.3f} s)",
            ],
            loc="upper center",
            ncol=3,
            fontsize=8,
            frameon=False,
            bbox_to_anchor=(0.5, 0.955),
        )
        zoom = (t > c.onset - 0.03) & (t < c.onset + 0.05)
        axes[3].plot(t[zoom], bdob[zoom, j], color="C1", label="BdDOB")
        axes[3].plot(t[zoom], rob[zoom, j] - rob[zoom, j][0], color="C0", label="ROB (shifted)")
        axes[3].axhline(th[j], **threshold_style, label="threshold, ±")
        axes[3].axhline(-th[j], **threshold_style)
        axes[3].axvline(c.onset, **onset_style, label="contact onset")
        axes[3].legend(fontsize=7)
        axes[3].set_xlabel("time (s)")
        axes[3].set_title("zoom on the onset", fontsize=9)
        fig.suptitle(f"Experiment case (paper Fig. 5): keti7, joint {j + 1}, {c.region} contact on {c.link}")
        fig.tight_layout(rect=(0, 0, 1, 0.94))
        fig.savefig(out / "fig5_experiment.png", dpi=110)
        plt.close(fig)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ns = [row["n"] for row in table]
    ax.plot(ns, [row["paper_bound_w_max"] for row in table], "k--", label="paper: 2(n-1) w_max")
    ax.plot(
        ns, [row["highest_99_9_w_max"]["tau_err"] for row in table], "o-", label="measured, 99.9 % of tau_err"
    )
    ax.plot(ns, [row["highest_99_9_w_max"]["M"] for row in table], "s-", label="measured, 99.9 % of dM")
    ax.set(xlabel="DOF n", ylabel="frequency / w_max", title="Table 1: frequency boundary")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "table1_spectrum.png", dpi=110)
    plt.close(fig)


ABLATION_FULL = {"plants": 3, "calibration_episodes": 2, "test_episodes": 2, "duration_s": 8.0}
ABLATION_QUICK = {"plants": 1, "calibration_episodes": 1, "test_episodes": 1, "duration_s": 4.0}
ABLATION_ROBOTS = ("keti7", "panda")  # the paper's arm and one robosuite arm


def _fmt_median(entry: dict) -> str:
    if entry["median"] is None:
        return "-"
    low, high = entry["ci"]
    return f"{entry['median']:.0f} [{low:.0f}, {high:.0f}] N ({entry['runs']})"


def _reaction_target(exp: dict) -> tuple[str, str, str, str, bool]:
    """The stop-on-detection row with each reaction: a reaction whose median first-collision peak force
    is not above the no-stop run's (a goal of ours, not a figure of the paper)."""
    no_stop = exp["first_collision_peak_n_no_stop"]
    by = exp["first_collision_peak_n_by_reaction"]
    ours = f"no stop {_fmt_median(no_stop)}; " + "; ".join(f"{k} {_fmt_median(v)}" for k, v in by.items())
    met = no_stop["median"] is not None and any(
        v["median"] is not None and v["median"] <= no_stop["median"] for v in by.values()
    )
    return (
        "Exp: stop on detection with each reaction: first collision's peak force, median [95 % interval] "
        "(runs)",
        "-",
        ours,
        "some reaction's median not above the no-stop run's",
        met,
    )


def _stop_note(exp: dict) -> list[str]:
    """What stopping on detection does to the first collision's force (measured, stated either way)."""
    forces = exp["first_collision_peak_n_median_open_closed"]
    if forces is None:
        return []
    open_n, closed_n = forces
    within_open, within_closed = exp["first_collision_within_limit_open_closed"]
    text = (
        f"**Stop on detection.** With the calibrated BdDOB in the loop, {exp['stopped_runs']} of "
        f"{exp['stop_runs']} collision runs stopped (median {exp['stop_delay_ms_median']:.0f} ms from the "
        f"first collision's onset to the stop). BdDOB detects the first collision of "
        f"{exp['first_collision_detected_runs']} runs in the open-loop replay, and "
        f"{exp['first_collision_detected_runs'] - exp['detected_not_stopped_runs']} of those are stopped in "
        "the loop by the end of its detection window"
        + (
            f" ({exp['stopped_before_first_collision_runs']} runs stopped before their first collision, on a "
            "false alarm)"
            if exp.get("stopped_before_first_collision_runs")
            else ""
        )
        + "; the other runs stop on a later collision or not at all (the misses of the detection row). "
        "The first collision's peak force has a median of "
        f"{closed_n:.0f} N with the stop against {open_n:.0f} N without it "
        f"({within_closed} and {within_open} of {exp['stop_runs']} within the body region's ISO/TS 15066 "
        "limit). "
    )
    if closed_n > open_n:
        text += (
            "The stiff stop (`brake_hold`) raises it: it brakes and then holds the arm at a stiff position "
            "gain (100 rad/s), so a person still moving into the arm meets a braced link, where the running "
            "arm's tracking loop (30 rad/s) gives way. "
        )
    else:
        text += "The stop lowers it or leaves it: the transient peak comes before the brake can act. "
    by = exp.get("first_collision_peak_n_by_reaction") or {}
    if by:
        text += (
            "With each stop reaction on the same runs (the row above; `bdob_gym.reactions`), the medians "
            "are " + "; ".join(f"`{k}` {_fmt_median(v)}" for k, v in by.items()) + ". "
        )
        no_stop = exp["first_collision_peak_n_no_stop"]
        held = [v["ci"][0] <= no_stop["median"] <= v["ci"][1] for v in by.values() if v["median"] is not None]
        if no_stop["median"] is not None and held and all(held):
            text += (
                "Every interval holds the no-stop median: on these transient impacts, whose peak comes "
                "within milliseconds of the touch, no reaction is told apart from no stop. "
            )
        text += (
            "On pushes and clamps, where a reaction has time to act, the benchmark's `reactions-v1` suite "
            "separates them (README, Reactions)."
        )
    return [text, ""]


def _met(targets: list, min_collisions: int) -> dict:
    keys = (
        "sim_fluctuation",
        "sim_ratio",
        "sim_false_alarms",
        "sim_detected",
        "rob_false_alarms",
        "exp_false_alarms",
        "exp_delay",
        "exp_detected",
        "exp_detected_all_links",
        "exp_stop",
        "exp_reactions",
        "exp_removed",
        "exp_band",
        "exp_offset",
    )
    return {**{k: t[4] for k, t in zip(keys, targets, strict=True)}, "min_collisions": min_collisions}


def setup_notes(setups: dict[str, dict]) -> list[str]:
    """What the paper's likely setup changes (measured in this run, stated either way)."""
    if "paper_likely" not in setups:
        return []
    ours, likely = setups["ours"], setups["paper_likely"]
    sim_o, sim_l = ours["simulation"], likely["simulation"]
    exp_o, exp_l = ours["experiment"], likely["experiment"]
    r_o, r_l = sim_o["bdob_over_rob_rms_outside_collision"], sim_l["bdob_over_rob_rms_outside_collision"]
    floor = sim_l["bdob_over_rob_rms_outside_collision_exact_model"]
    floor_o = sim_o["bdob_over_rob_rms_outside_collision_exact_model"]
    f_o, f_l = sim_o["rob_fluctuation_after_collision_nm"], sim_l["rob_fluctuation_after_collision_nm"]
    text = [
        "## The paper's likely setup beside ours",
        "",
        f"- **Simulation, controller on the true model.** ROB's fluctuation after the collision is "
        f"{f_l[0]:.2f} / {f_l[1]:.2f} N m (ours {f_o[0]:.2f} / {f_o[1]:.2f}). BdDOB's RMS outside the "
        f"collision over ROB's is {r_l[0]:.3f} / {r_l[1]:.3f} (ours {r_o[0]:.3f} / {r_o[1]:.3f}), and "
        f"{sim_l['bdob_false_alarm_episodes']} of {sim_l['seeds']} episodes false-alarm at 0.02 / 0.01 N m "
        f"(ours {sim_o['bdob_false_alarm_episodes']}; with the exact model "
        f"{sim_l['bdob_false_alarm_episodes_exact_model']}). The same seeds with the exact model, where "
        f"there is no model error at all, give {floor[0]:.3f} / {floor[1]:.3f} of that ROB RMS (ours "
        f"{floor_o[0]:.3f} / {floor_o[1]:.3f}): the band's own response to the impact (a first-order "
        "high-pass leaves a tail that decays with its corner, U = 2 rad/s at rest, a 0.5 s time "
        "constant), which lies outside the 0.1 s after the contact that the target's window excludes. "
        + f"On joint 1 the exact-model run carries about {100 * _tail_share(floor, r_l):.0f} % of the energy "
        f"BdDOB shows outside the collision here, {100 * _tail_share(floor_o, r_o):.0f} % in ours."
        + " The ratio target therefore mixes the model error with the impact's own tail.",
        f"- **Experiment, motor-side encoder velocity.** BdDOB at 1 N m false-alarms on "
        f"{exp_l['bdob_false_alarms_at_1nm']} of {exp_l['collision_free_cycles']} collision-free cycles "
        f"(ours {exp_o['bdob_false_alarms_at_1nm']}), ROB on {exp_l['rob_false_alarms_at_1nm']} (ours "
        f"{exp_o['rob_false_alarms_at_1nm']}). The calibrated thresholds lie between "
        f"{exp_l['bdob_calibrated_threshold_nm_min']:.2f} and "
        f"{exp_l['bdob_calibrated_threshold_nm_max']:.2f} N m (ours "
        f"{exp_o['bdob_calibrated_threshold_nm_min']:.2f} to "
        f"{exp_o['bdob_calibrated_threshold_nm_max']:.2f}; the lowest on joint "
        f"{exp_l['bdob_calibrated_threshold_lowest_joint']}), and BdDOB detects "
        f"{exp_l['bdob_detected']} of {exp_l['collisions']} collisions on the distal links (ours "
        f"{exp_o['bdob_detected']} of {exp_o['collisions']}) and {exp_l['all_links']['detected']} of "
        f"{exp_l['all_links']['collisions']} on every link (ours {exp_o['all_links']['detected']} of "
        f"{exp_o['all_links']['collisions']}).",
    ]
    early = exp_l.get("stopped_before_first_collision_at_s") or []
    if early:
        text.append(
            f"- In the loop, {len(early)} of {exp_l['stop_runs']} collision runs stopped before their first "
            f"collision, on a false alarm, at {min(early):.3f} to {max(early):.3f} s after the episode's "
            f"start (ours: {exp_o['stopped_before_first_collision_runs']}). Each collision run starts the "
            "motion afresh while the thresholds were calibrated on one collision-free episode per robot, "
            "with one start in it: thresholds this tight (the sensor noise they sit above is low) leave "
            "the start's transient too little room."
        )
    U_rows = sim_l["by_U"]
    text.append(
        "- The corner at standstill in the simulation with the true-model controller (the paper gives no "
        "U): "
        + "; ".join(
            f"U = {r['U']:g} rad/s: BdDOB / ROB outside the collision "
            + " / ".join(f"{x:.2f}" for x in r["bdob_over_rob_rms_outside_collision"])
            + f" (exact model {r['exact_model_bdob_over_rob_rms_outside_collision'][0]:.2f} / "
            f"{r['exact_model_bdob_over_rob_rms_outside_collision'][1]:.2f}), false alarms in "
            f"{r['bdob_false_alarm_episodes']} of {sim_l['seeds']} episodes (exact model "
            f"{r['exact_model_bdob_false_alarm_episodes']})"
            for r in U_rows
        )
        + "."
    )
    return [*text, ""]


def _tail_share(floor: list[float], ratio: list[float]) -> float:
    """The share of BdDOB's energy outside the collision (joint 1) that its exact-model twin also shows:
    (floor / ratio)^2, both relative to the same ROB RMS, capped at 1."""
    return min(1.0, (floor[0] / ratio[0]) ** 2) if ratio[0] > 0 else float("nan")


def scorecard(setups: dict[str, dict]) -> list[dict]:
    """One row per target: the quantity, the paper's figure, the target, and per setup (`SETUPS`) our
    figure and whether it meets the target. ``setups`` maps a setup's name to its ``targets`` (tuples of
    `_targets`); every setup states the same targets in the same order."""
    names = list(setups)
    first = setups[names[0]]["targets"]
    if any(len(setups[n]["targets"]) != len(first) for n in names):
        raise ValueError("every setup must state the same targets")
    rows = []
    for i, (quantity, paper, _, target, _) in enumerate(first):
        rows.append(
            {
                "quantity": quantity,
                "paper": paper,
                "target": target,
                **{n: {"ours": setups[n]["targets"][i][2], "met": setups[n]["targets"][i][4]} for n in names},
            }
        )
    return rows


def scorecard_markdown(card: list[dict]) -> list[str]:
    """The scorecard as a markdown table: target, paper, our figure under each setup, met under each."""
    labels = {s.name: s.label for s in SETUPS}
    names = [k for k in card[0] if k not in ("quantity", "paper", "target")] if card else []
    head = [
        "quantity",
        "paper",
        *(labels.get(n, n) for n in names),
        "target",
        "met (" + " / ".join(labels.get(n, n) for n in names) + ")",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in card:
        met = " / ".join("yes" if row[n]["met"] else "**no**" for n in names)
        cells = [row["quantity"], row["paper"], *(row[n]["ours"] for n in names), row["target"], met]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


class _Stages:
    """One line on stderr as each stage of the reproduction starts, with the time the last one took."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled, self.done, self.started = total, enabled, 0, None

    def __call__(self, what: str) -> None:
        now = time.perf_counter()
        if self.enabled:
            took = f" (previous stage {now - self.started:.0f} s)" if self.started is not None else ""
            print(f"reproduce [{self.done + 1}/{self.total}] {what}{took}", file=sys.stderr, flush=True)
        self.done, self.started = self.done + 1, now


def reproduce(out: Path | str, quick: bool = False, ablate: bool = True, progress: bool = False) -> dict:
    """Run the cases under each setup of `SETUPS`, the measurements behind the misses and (``ablate``)
    the ablation of item 5, and write ``paper.json``, ``REPRODUCTION.md`` and the figures into ``out``;
    ``progress`` prints a line as each stage starts."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sim_seeds = list(range(1, 3 if quick else 11))
    plants = list(range(1, 3 if quick else 6))
    stage = _Stages(3 * len(SETUPS) + (7 if ablate else 5), progress)
    red_plants, red_cycles = ([1, 2, 3], 2) if quick else (list(range(1, 9)), 3)
    min_collisions = 10 if quick else 20
    setups: dict[str, dict] = {}
    sim_fig = exp_fig = None
    for setup in SETUPS:
        first = setup is SETUPS[0]
        stage(f"{setup.label}: simulation case, planar2, {len(sim_seeds)} seeds")
        sim, fig = simulation_case(sim_seeds, controller_model=setup.controller_model)
        sim_fig = fig if first else sim_fig
        stage(f"{setup.label}: experiment case, keti7, {len(plants)} physical robots")
        exp, fig = experiment_case(
            plants,
            free_cycles=2 if quick else 4,
            collisions_per_robot=6,
            reaction_names=(reactions.DEFAULT, "reflex") if quick else None,
            sensors=setup.sensors,
        )
        exp_fig = fig if first else exp_fig
        stage(f"{setup.label}: model-error reduction by cause, {len(red_plants)} physical robots")
        red = reduction.by_cause(red_plants, red_cycles, sensors=setup.sensors)
        setups[setup.name] = {
            **dataclasses.asdict(setup),
            "simulation": sim,
            "experiment": exp,
            "reduction": red,
            "targets": _targets(sim, exp, red, min_collisions),
        }
    ours = setups[SETUPS[0].name]
    sim, exp, targets = ours["simulation"], ours["experiment"], ours["targets"]
    stage("Table 1: frequency boundary, n = 2..7")
    table = table1(20.0 if quick else 60.0)
    stage("diagnosis of the simulation case")
    sim_gap = diagnosis.simulation_gap(sim_seeds)
    stage("diagnosis of the experiment case")
    exp_gap = diagnosis.experiment_gap(plants[:1] if quick else plants[:3], cycles=1 if quick else 2)
    stage(f"where BdDOB leaves model error, {len(red_plants)} physical robots")
    where = reduction.where_it_stays(red_plants, red_cycles)
    rows, datasets = [], []
    if ablate:
        setup = ABLATION_QUICK if quick else ABLATION_FULL
        stage(f"ablation: recording {', '.join(ABLATION_ROBOTS)}")
        datasets = [ablation.record(robot, **setup) for robot in ABLATION_ROBOTS]
        stage("ablation: the grid of band parameters")
        rows = ablation.run(datasets, ablation.QUICK_GRID if quick else ablation.Grid())
    stage("figures and REPRODUCTION.md")
    card = scorecard(setups)
    for entry in setups.values():
        entry["targets"] = [
            {"quantity": q, "paper": p, "ours": o, "target": tg, "met": m}
            for q, p, o, tg, m in entry["targets"]
        ]
    result = {
        "quick": quick,
        "setups": setups,
        "scorecard": card,
        "table1": table,
        "diagnosis": {"simulation": sim_gap, "experiment": exp_gap},
        "where_model_error_stays": where,
        "ablation": rows,
    }
    write_atomic(out / "paper.json", json.dumps(result, indent=1))
    _figures(out, sim_fig, exp_fig, table)
    figures = ["fig2_simulation.png", "fig5_experiment.png", "table1_spectrum.png"]
    figures.append(reduction_report.plot(out, where).name)
    if rows:
        figures += [p.name for p in ablation_report.plots(out, rows)]
    command = f"bdob-gym reproduce{' --quick' if quick else ''} --out {out}"
    lines = [
        "# Reproduction of Jung et al. 2014",
        "",
        f"`{command}` (cases and numbers: docs/paper.md; every number below is measured by this command).",
        "",
    ]
    lines += scorecard_markdown(card)
    lines += [
        "",
        f"Simulation: {len(sim_seeds)} seeds (contact region, point and speed on link 1). Experiment: "
        f"{len(plants)} physical robots (model-error and sensor-offset draws), "
        f"{exp['collision_free_cycles']} collision-free cycles, {exp['all_links']['collisions']} collisions "
        f"during motion on every link, {exp['collisions']} of them on the links beyond the first two joints "
        f"({', '.join(ablation.DISTAL_LINKS)}; the link is the one that took the largest share of the "
        "impulse, from the physics), thresholds calibrated on collision-free cycles of the same robot. "
        "A miss is `base` when only the fixed base took force, `unobservable` when the true external "
        "joint torque stayed below the benchmark's observable floor, else `below threshold`.",
        "",
        "Setups: " + "; ".join(f"**{s.label}**: {s.description}" for s in SETUPS) + ".",
        "",
    ]
    lines += setup_notes(setups)
    lines += diagnosis.notes(sim, exp, _met(targets, min_collisions), sim_gap, exp_gap)
    lines += _stop_note(exp)
    lines += reduction_report.notes(ours["reduction"], where)
    lines += [
        "## Table 1: frequency boundary (model error `paper`, constant joint speeds, w_max = 1 rad/s)",
        "",
        "| n | paper: max frequency | measured: share of tau_err energy below it | measured: 99.9 % of "
        "tau_err below | of dM below |",
        "|---|---|---|---|---|",
    ]
    for row in table:
        lines.append(
            f"| {row['n']} | {row['paper_bound_w_max']} w_max | {row['fraction_below']['tau_err']:.4f} | "
            f"{row['highest_99_9_w_max']['tau_err']:.2f} w_max | {row['highest_99_9_w_max']['M']:.2f} w_max |"
        )
    lines.append("")
    if rows:
        lines += ablation_report.markdown(rows, datasets)
    lines += ["## Figures", ""] + [f"![{name}]({name})" for name in figures] + [""]
    write_atomic(out / "REPRODUCTION.md", "\n".join(lines))
    return result
