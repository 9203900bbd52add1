"""Version-1 scores of a suite's result rows: operating points chosen on the validation split, detection on
observable collisions, harm in the closed loop, paired intervals and ties, breakdowns.

Definitions (stated once, here; the matching rules are in `bdob_gym.benchmark.matching`):

- **Operating point** at a false-alarm budget B (per hour of collision-free motion; ``BUDGETS``): the
  smallest threshold scale (of ``runner.SCALES``, 0.5x-64x in 2^(1/8) steps) whose pooled false-alarm rate
  on the validation episodes is within B (`stats.scale_for_budget`). Every figure ``*_at_<B>fah`` is
  measured on the test episodes at that scale. "Not met" only where no scale up to 64x meets B;
  ``val_silencing_scale`` then gives the scale above which validation has no false alarm at all.
  ``held_<B>fah``: the test rate is within B; ``exceeded_<B>fah``: the lower end of its Garwood interval is
  above B.
- **False alarms** are counted on collision-free episodes (contacts ``off``) where a split has them
  (`free_motion`): nothing touches the arm there. Suites without such episodes count the collision-free
  time of every episode.
- **Detection rate**: detected observable collisions / observable collisions (base and unobservable
  collisions are counted apart and left out).
- **Delay**: median over detected observable collisions, ms from the first touch.
- **Partial AUC** (``pauc_10fah``): `stats.partial_auc` of the test trade-off curve over 0-10 per hour.
- **Harm** (closed loop, the arm stopped from the first alarm on, quasi-static collisions, i.e. pushes and
  clamps, that are observable): the force at detection, the peak force after detection, the time and the
  impulse above the body region's ISO/TS 15066 quasi-static limit. In a suite with a stop budget
  (``standard-v1.1``) the closed loop runs at that budget's operating point, under ``brake_hold`` and
  ``HEADLINE_REACTION``; otherwise at the calibrated thresholds.
  **Safety score** = 1 - (impulse above the limit with the stop) / (impulse above the limit without a stop,
  the open-loop recording), summed over those collisions: the share of the excess impulse that detection
  and reaction removed (1: all of it; 0: the stop changed nothing; negative: the stop made it worse, as
  the stiff brake-and-hold does against a clamp). A stop that was no collision's alarm (a false alarm, a
  fault stop, a consequence) is never credited: its collisions count with their open-loop excess, and
  such stops are counted beside the score; ``made_worse`` counts the collisions a stop left with more
  excess than no stop. Transient impact peaks come before
  any stop can act: they are reported apart, by impact speed, and credited to no detector.
- **Intervals**: 95 %, stratified two-stage bootstrap over physical robots and episodes (`stats`); the
  validation split is resampled as well, and each draw chooses its own operating point.
- **Intervals**: 95 %, stratified two-stage bootstrap over physical robots and episodes (`stats`).
- **Ranking**: by ``detection_rate_at_10fah``; a row is marked tied when the paired interval of its
  difference to the row above contains 0. Suites without a validation split rank by version 0's
  ``safety_score``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np

from bdob_gym.benchmark import stats

BUDGETS = (1.0, 10.0)
ZERO_EVENT_BOUND = -math.log(0.05)
"""-ln(0.05): zero false alarms in T hours bound the rate below 3.0 / T per hour (one-sided 95 %,
`bdob_gym.benchmark.stats.rate_upper_bound`). A budget B is resolvable where both the validation split,
which chooses its scale, and the test split, which reports it, hold at least 3.0 / B hours of
collision-free motion; otherwise its column is withheld and says how many hours it needs."""
MIN_HARM_COLLISIONS = 10
"""Fewest quasi-static collisions on which a safety score is shown; below it the figure is withheld."""
PAUC_MAX_PER_HOUR = 10.0
TAU_RATIO_BINS = (0.0, 0.5, 1.0, 2.0, 5.0, math.inf)
"""Bins of the true peak external torque relative to the detector's threshold at the operating point."""
SPEED_BINS = (0.0, 0.2, 0.35, math.inf)
"""Bins of the impact speed (m/s) for the transient-impact table."""
QUASI_STATIC = ("push", "clamp")
WORSE_NS = 1e-3
"""A stop made a collision worse than no stop when it left more impulse above the limit, by more than this
(N s: 1 N above the limit for a millisecond)."""
DEFAULT_REACTION = "brake_hold"
"""The closed loop's stop reaction where a row names none (`runner.DEFAULT_REACTION`)."""
HEADLINE_REACTION = "reflex"
"""The reaction of the headline's safety score where the rows were scored with it (reactions-v1: it
releases a clamp, 0 N 0.5 s after the stop on keti7 and panda); ``brake_hold`` is reported beside it."""
EPISODE_FACTORS = ("robot", "model_error", "sensors")
COLLISION_FACTORS = ("kind", "region", "link")


def _tag(budget: float) -> str:
    return f"{budget:g}fah"


class SuiteData:
    """The ok rows of one suite, aligned by episode across detectors (the episodes every detector scored)."""

    def __init__(self, rows: list[dict]) -> None:
        ok = [r for r in rows if r["status"] == "ok"]
        self.detectors = sorted({r["detector"] for r in ok})
        by_detector: dict[str, dict[str, dict]] = {d: {} for d in self.detectors}
        for r in ok:
            by_detector[r["detector"]][r["key"]] = r
        common = set.intersection(*(set(v) for v in by_detector.values())) if by_detector else set()
        self.by_detector = by_detector
        split = {k: next(iter(by_detector.values()))[k].get("split", "test") for k in common}
        self.test_keys = sorted(k for k in common if split[k] == "test")
        self.val_keys = sorted(k for k in common if split[k] == "val")
        scenario = {k: next(iter(by_detector.values()))[k]["scenario"] for k in self.test_keys}
        self.scenarios = [scenario[k] for k in self.test_keys]
        self.weights = stats.resample_weights(
            [s["robot"] for s in self.scenarios], [f"{s['robot']}|{s['plant_seed']}" for s in self.scenarios]
        )
        val_scenarios = [by_detector[self.detectors[0]][k]["scenario"] for k in self.val_keys]
        self.val_weights = stats.resample_weights(
            [s["robot"] for s in val_scenarios],
            [f"{s['robot']}|{s['plant_seed']}" for s in val_scenarios],
            seed=1,
        )
        """(draws, validation episodes): the validation split resampled alike, independently of the test
        split, so that each draw chooses its own operating point (`operating_points`)."""

    def rows(self, detector: str, keys: list[str]) -> list[dict]:
        return [self.by_detector[detector][k] for k in keys]


def _collisions(rows: list[dict], scale_index: int | None):
    """Per observable collision: (episode index, detected, delay_ms, collision dict, row) at a scale index
    of the sweep (None: the calibrated thresholds)."""
    for e, row in enumerate(rows):
        for i, c in enumerate(row["collisions"]):
            if not c.get("observable", True):
                continue
            if scale_index is None:
                detected, delay = c["detected"], c["delay_ms"]
            else:
                detected = row["sweep"]["detected"][scale_index][i]
                delay = row["sweep"]["delay_ms"][scale_index][i]
            yield e, bool(detected), delay, c, row


def free_motion(rows: list[dict]) -> np.ndarray:
    """(E,) bool: the episodes whose false alarms and free time count. Where a split holds collision-free
    episodes (contacts ``off``), those only: the seconds between contacts of a contact episode are not
    where nothing touches the arm (the arm and the filters are still recovering, the next contact is
    near). A split without any counts every episode's collision-free time (version 1)."""
    off = np.array([r["scenario"].get("contacts") == "off" for r in rows], dtype=bool)
    return off if off.any() else np.ones(len(rows), dtype=bool)


def _episode_arrays(rows: list[dict], scale_index: int, select: Callable[[dict, dict], bool] | None = None):
    """Per episode: observable collisions, detected ones, false alarms, free hours (on `free_motion`
    episodes; 0 elsewhere); and the delays with their episode index (collisions filtered by
    ``select(collision, row)``)."""
    E = len(rows)
    n_obs, n_det = np.zeros(E), np.zeros(E)
    delays, delay_episode = [], []
    for e, detected, delay, c, row in _collisions(rows, scale_index):
        if select is not None and not select(c, row):
            continue
        n_obs[e] += 1
        if detected:
            n_det[e] += 1
            delays.append(delay)
            delay_episode.append(e)
    counted = free_motion(rows)
    fa = np.array([r["sweep"]["false_alarms"][scale_index] for r in rows], dtype=float) * counted
    hours = np.array([r["free_time_s"] for r in rows]) / 3600.0 * counted
    return n_obs, n_det, fa, hours, np.array(delays, dtype=float), np.array(delay_episode, dtype=int)


def _point(value: float, draws: np.ndarray) -> dict:
    return {"value": value, "ci": stats.interval(draws)}


def _counted_validation(data: SuiteData, detector: str) -> tuple[list[dict], np.ndarray]:
    """The validation rows whose false alarms count (`free_motion`), and that mask over all of them."""
    every = data.rows(detector, data.val_keys)
    counted = free_motion(every)
    return [r for r, c in zip(every, counted, strict=True) if c], counted


def _validation(data: SuiteData, detector: str) -> tuple[list[float], list[float], float]:
    """The scales, the pooled false alarms at each on the validation episodes, and their free hours."""
    val, _ = _counted_validation(data, detector)
    scales = val[0]["sweep"]["scales"]
    val_hours = sum(r["free_time_s"] for r in val) / 3600.0
    val_fa = [sum(r["sweep"]["false_alarms"][i] for r in val) for i in range(len(scales))]
    return scales, val_fa, val_hours


def validation_scale(data: SuiteData, detector: str, budget: float) -> tuple[float, bool]:
    """The operating point of ``budget`` (per hour): the smallest scale whose pooled validation false-alarm
    rate is within it, and whether one is (`stats.scale_for_budget`)."""
    scales, val_fa, val_hours = _validation(data, detector)
    return stats.scale_for_budget(scales, val_fa, val_hours, budget)


def stop_scales(rows: list[dict], budget: float) -> dict[tuple[str, str], float]:
    """(sensor preset, detector) -> the scale of ``budget``'s operating point, chosen on that preset's
    validation episodes (`validation_scale`): where the closed loop stops the arm in a suite with a stop
    budget, the same point as the preset's detection columns."""
    out: dict[tuple[str, str], float] = {}
    for preset in sorted({r["scenario"]["sensors"] for r in rows}):
        data = SuiteData([r for r in rows if r["scenario"]["sensors"] == preset])
        if not data.val_keys or not data.test_keys:
            continue
        for detector in data.detectors:
            out[(preset, detector)] = validation_scale(data, detector, budget)[0]
    return out


def _drawn_scales(data: SuiteData, detector: str, budget: float) -> np.ndarray:
    """(draws,) index of the scale each bootstrap draw of the validation split chooses for ``budget``: the
    validation choice is part of the interval (a choice that rests on few validation hours varies)."""
    val, counted = _counted_validation(data, detector)
    Wv = data.val_weights[:, counted]
    fa = np.array([r["sweep"]["false_alarms"] for r in val], dtype=float)  # (Ev, S)
    hours = np.array([r["free_time_s"] for r in val]) / 3600.0
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = (Wv @ fa) / (Wv @ hours)[:, None]
    order = np.argsort(val[0]["sweep"]["scales"])
    within = rate[:, order] <= budget
    first = np.where(within.any(axis=1), within.argmax(axis=1), len(order) - 1)
    return order[first]


def operating_points(data: SuiteData, detector: str) -> dict:
    """Scale per budget (chosen on validation) and the test figures at it, with bootstrap draws in which
    the validation split is resampled too and chooses its own scale (`_drawn_scales`; the delay's draws
    keep the point's scale)."""
    test = data.rows(detector, data.test_keys)
    scales, val_fa, val_hours = _validation(data, detector)
    out: dict = {"draws": {}}
    W = data.weights
    per_scale = [_episode_arrays(test, i) for i in range(len(scales))]
    n_obs = per_scale[0][0]
    detected = W @ np.stack([a[1] for a in per_scale], axis=1)  # (draws, S)
    alarms = W @ np.stack([a[2] for a in per_scale], axis=1)
    observed, free_hours = W @ n_obs, W @ per_scale[0][3]
    rows_of = np.arange(len(W))
    for budget in BUDGETS:
        tag = _tag(budget)
        scale, met = stats.scale_for_budget(scales, val_fa, val_hours, budget)
        i = scales.index(scale)
        _, n_det, fa, hours, delays, delay_ep = per_scale[i]
        chosen = _drawn_scales(data, detector, budget)
        with np.errstate(invalid="ignore", divide="ignore"):
            rate = np.where(
                observed > 0, detected[rows_of, chosen] / np.where(observed > 0, observed, 1), np.nan
            )
            fa_rate = np.where(
                free_hours > 0, alarms[rows_of, chosen] / np.where(free_hours > 0, free_hours, 1), np.nan
            )
        delay = stats.weighted_median(W, delays, delay_ep)
        out[f"scale_{tag}_ci"] = stats.interval(np.asarray(scales)[chosen])
        out[f"scale_{tag}"] = scale
        out[f"budget_met_{tag}"] = met
        out[f"val_false_alarms_per_hour_{tag}"] = val_fa[i] / val_hours
        out[f"detection_rate_at_{tag}"] = _point(_safe(n_det.sum(), n_obs.sum()), rate)
        out[f"false_alarms_per_hour_at_{tag}"] = _point(_safe(fa.sum(), hours.sum()), fa_rate)
        events, test_hours = round(float(fa.sum())), float(hours.sum())
        out[f"false_alarms_at_{tag}"] = events
        out[f"false_alarms_per_hour_at_{tag}_garwood"] = (
            list(stats.garwood(events, test_hours)) if test_hours > 0 else [None, None]
        )
        needed = ZERO_EVENT_BOUND / budget
        out[f"needs_hours_{tag}"] = needed
        out[f"resolvable_{tag}"] = bool(test_hours >= needed and val_hours >= needed)
        # Did the validation rate hold on test? "held": the test rate is within the budget; "exceeded":
        # even the lower end of its exact interval is above it (more than chance on the test hours).
        low = out[f"false_alarms_per_hour_at_{tag}_garwood"][0]
        out[f"held_{tag}"] = bool(test_hours > 0 and events / test_hours <= budget)
        out[f"exceeded_{tag}"] = bool(low is not None and low > budget)
        out[f"delay_ms_median_at_{tag}"] = _point(
            float(np.median(delays)) if len(delays) else math.nan, delay
        )
        out[f"masked_at_{tag}"] = int(
            sum(
                r["sweep"]["masked"][i][j]
                for r in test
                for j, c in enumerate(r["collisions"])
                if c.get("observable", True)
            )
        )
        out["draws"][f"detection_rate_at_{tag}"] = rate
    curve = []
    for i, s in enumerate(scales):
        n_obs, n_det, fa, hours, _, _ = per_scale[i]
        curve.append(
            {
                "scale": s,
                "test_false_alarms_per_hour": _safe(fa.sum(), hours.sum()),
                "test_detection_rate": _safe(n_det.sum(), n_obs.sum()),
                "val_false_alarms_per_hour": val_fa[i] / val_hours,
            }
        )
    out["curve"] = curve
    out["pauc_10fah"] = stats.partial_auc(
        [p["test_false_alarms_per_hour"] for p in curve],
        [p["test_detection_rate"] for p in curve],
        PAUC_MAX_PER_HOUR,
    )
    out["free_hours_test"] = float(per_scale[0][3].sum())
    out["free_hours_val"] = val_hours
    silencing = [r.get("free_ratio_max") for r in _counted_validation(data, detector)[0]]
    # the scale above which the validation motion raises no false alarm at all (rows that record it)
    out["val_silencing_scale"] = max(silencing) if silencing and None not in silencing else None
    return out


def _safe(num: float, den: float) -> float:
    return float(num / den) if den else math.nan


def closed_of(row: dict, reaction: str | None = None) -> dict:
    """A result row's closed loop under ``reaction`` (None: the default reaction's, ``row["closed"]``). A
    row without that reaction's entry had no closed loop of its own (no collision, no alarm, or a stop
    that could not change a score): its ``closed`` fields, the same under every reaction, stand."""
    if reaction is not None and reaction in row.get("reactions", {}):
        return row["reactions"][reaction]
    return row.get("closed", {})


def reactions_of(data: SuiteData) -> list[str]:
    """The reactions a suite's rows were scored with (``bench --reactions``), in first-seen order."""
    seen: dict[str, None] = {}
    for by_key in data.by_detector.values():
        for row in by_key.values():
            seen.update(dict.fromkeys(row.get("reactions", {})))
    return list(seen)


def harm(data: SuiteData, detector: str, reaction: str | None = None) -> dict:
    """Closed-loop harm of the quasi-static observable collisions (see the module docstring), with the
    default stop reaction or ``reaction``: the safety score, and the medians of the force at detection,
    the peak after it and the force 0.5 s after it (what a reaction that releases a clamp lowers), and
    the means of the time and impulse above the limit; each with its bootstrap interval."""
    rows = data.rows(detector, data.test_keys)
    E = len(rows)
    closed_excess, open_excess = np.zeros(E), np.zeros(E)
    series: dict[str, tuple[list[float], list[int]]] = {
        k: ([], [])
        for k in ("force_at_detection_n", "peak_after_detection_n", "force_0p5s_after_detection_n")
    }
    time_above, impulse, episode = [], [], []
    made_worse = uncredited = 0
    stops = {"false": 0, "fault": 0, "consequence": 0, "interaction": 0}
    for e, row in enumerate(rows):
        entry = closed_of(row, reaction)
        closed = entry.get("collisions", [])
        kind = entry.get("stop_kind")
        quasi = [
            i
            for i, c in enumerate(row["collisions"])
            if c["kind"] in QUASI_STATIC and c.get("observable", True) and i < len(closed)
        ]
        if kind in stops and quasi:
            stops[kind] += 1
        for i in quasi:
            c, k = row["collisions"][i], closed[i]
            opened = c.get("open_impulse_above_limit_ns") or 0.0
            open_excess[e] += opened
            if kind not in (None, "collision"):
                # a stop that was no collision's alarm: charged (counted), never credited with harm
                uncredited += 1
                closed_excess[e] += opened
                continue
            closed_excess[e] += k.get("impulse_above_limit_ns") or 0.0
            made_worse += (k.get("impulse_above_limit_ns") or 0.0) > opened + WORSE_NS
            for name, (values, where) in series.items():
                if k.get(name) is not None:
                    values.append(k[name])
                    where.append(e)
            time_above.append(k.get("time_above_limit_s") or 0.0)
            impulse.append(k.get("impulse_above_limit_ns") or 0.0)
            episode.append(e)
    W = data.weights
    draws = {"safety_score": 1.0 - stats.ratio(W, closed_excess, open_excess)}
    pending = sum(bool(r.get("closed_pending")) for r in rows)
    if pending:  # closed loops not run yet: no harm figure rests on the open loop's placeholders
        closed_excess[:] = np.nan
    out = {
        "closed_pending": pending,
        "safety_score": _point(1.0 - _safe(closed_excess.sum(), open_excess.sum()), draws["safety_score"]),
        "quasi_static_collisions": len(time_above) + uncredited,
        "made_worse": made_worse,
        "uncredited": uncredited,
        **{f"{k}_stops_before_contact": v for k, v in stops.items()},
    }
    for name, (values, where) in series.items():
        draws[f"{name}_median"] = stats.weighted_median(W, np.array(values), np.array(where, dtype=int))
        out[f"{name}_median"] = _point(
            float(np.median(values)) if values else math.nan, draws[f"{name}_median"]
        )
    for name, values in (("time_above_limit_s", time_above), ("impulse_above_limit_ns", impulse)):
        per_episode = np.bincount(np.array(episode, dtype=int), weights=values, minlength=E)
        count = np.bincount(np.array(episode, dtype=int), minlength=E).astype(float)
        draws[f"{name}_mean"] = stats.ratio(W, per_episode, count)
        out[f"{name}_mean"] = _point(float(np.mean(values)) if values else math.nan, draws[f"{name}_mean"])
    out["open_impulse_above_limit_ns_total"] = float(open_excess.sum())
    out["draws"] = draws
    return out


def reaction_harm(data: SuiteData) -> list[dict]:
    """`harm` of every detector x reaction the rows were scored with (`reactions_of`), each with the paired
    bootstrap interval of its safety score minus the default reaction's (same detector, same episodes)."""
    table = []
    reactions = reactions_of(data)
    for detector in data.detectors:
        base = harm(data, detector)
        for reaction in [None, *reactions] if reactions else []:
            h = base if reaction is None else harm(data, detector, reaction)
            draws = h["draws"]
            h = {k: v for k, v in h.items() if k != "draws"}
            entry: dict = {"detector": detector, "reaction": reaction or DEFAULT_REACTION}
            for name, value in h.items():
                if isinstance(value, dict):
                    entry[name], entry[f"{name}_ci"] = value["value"], value["ci"]
                else:
                    entry[name] = value
            entry["safety_score_vs_default_ci"] = (
                [None, None]
                if reaction is None
                else stats.paired_difference(draws["safety_score"], base["draws"]["safety_score"])
            )
            table.append(entry)
    return table


def counts(data: SuiteData) -> dict:
    """Collisions of the test split by label (the same for every detector)."""
    rows = data.rows(data.detectors[0], data.test_keys)
    collisions = [c for r in rows for c in r["collisions"]]
    on_link = [c["link"] == c.get("intended_link", c["link"]) for c in collisions if not c.get("base")]
    return {
        "collisions": len(collisions),
        "base": sum(bool(c.get("base")) for c in collisions),
        "unobservable": sum(not c.get("base") and not c.get("observable", True) for c in collisions),
        "observable": sum(bool(c.get("observable", True)) for c in collisions),
        "on_intended_link_share": float(np.mean(on_link)) if on_link else math.nan,
        "episodes": len(rows),
        "free_hours": sum(r["free_time_s"] for r in rows) / 3600.0,
    }


def transient_impacts(data: SuiteData) -> list[dict]:
    """Open-loop transient impact peaks by speed bin (no detector's credit: they peak before a stop)."""
    rows = data.rows(data.detectors[0], data.test_keys)
    impacts = [c for r in rows for c in r["collisions"] if c["kind"] == "transient" and not c.get("base")]
    out = []
    for lo, hi in itertools.pairwise(SPEED_BINS):
        inside = [c for c in impacts if c.get("speed") is not None and lo <= c["speed"] < hi]
        out.append(
            {
                "speed_m_s": f"{lo:g}-{hi:g}" if math.isfinite(hi) else f">={lo:g}",
                "impacts": len(inside),
                "peak_force_n_median": float(np.median([c["open_peak_force"] for c in inside]))
                if inside
                else math.nan,
                "above_transient_limit_share": float(
                    np.mean([c["open_peak_force"] > c["limit"] for c in inside])
                )
                if inside
                else math.nan,
            }
        )
    return out


def breakdowns(data: SuiteData, points: dict[str, dict], budget: float = 10.0) -> list[dict]:
    """Detection rate (and, for episode-level factors, false alarms per hour) per level of each factor,
    at the operating point of ``budget``, with intervals."""
    out = []
    tag = _tag(budget)
    for detector in data.detectors:
        rows = data.rows(detector, data.test_keys)
        i = rows[0]["sweep"]["scales"].index(points[detector][f"scale_{tag}"])
        scale = points[detector][f"scale_{tag}"]
        levels: dict[tuple[str, str], Callable[[dict, dict], bool]] = {}
        for factor in EPISODE_FACTORS:
            for level in sorted({s[factor] for s in data.scenarios}):
                levels[(factor, level)] = lambda c, r, f=factor, v=level: r["scenario"][f] == v
        for factor in COLLISION_FACTORS:
            for level in sorted(
                {c[factor] for r in rows for c in r["collisions"] if c.get("observable", True)}
            ):
                levels[(factor, level)] = lambda c, r, f=factor, v=level: c[f] == v
        for lo, hi in itertools.pairwise(TAU_RATIO_BINS):
            label = f"{lo:g}-{hi:g}" if math.isfinite(hi) else f">={lo:g}"
            levels[("tau_ratio", label)] = lambda c, r, lo=lo, hi=hi, scale=scale: (
                c.get("tau_ratio") is not None and lo <= c["tau_ratio"] / scale < hi
            )
        for (factor, level), select in levels.items():
            n_obs, n_det, fa, hours, _, _ = _episode_arrays(rows, i, select)
            entry = {
                "detector": detector,
                "factor": factor,
                "level": level,
                "budget_per_hour": budget,
                "collisions": int(n_obs.sum()),
                "detected": int(n_det.sum()),
                "detection_rate": _safe(n_det.sum(), n_obs.sum()),
                "detection_rate_ci": stats.interval(stats.ratio(data.weights, n_det, n_obs)),
            }
            if factor in EPISODE_FACTORS:
                inside = np.array([r["scenario"][factor] == level for r in rows], dtype=float)
                entry["false_alarms_per_hour"] = _safe((fa * inside).sum(), (hours * inside).sum())
                entry["false_alarms_per_hour_ci"] = stats.interval(
                    stats.ratio(data.weights, fa * inside, hours * inside)
                )
            out.append(entry)
    return out


def by_sensors(rows: list[dict]) -> list[dict]:
    """Operating points within each sensor preset: the scale for each budget chosen on that preset's
    validation episodes, the figures on its test episodes (a deployment knows its sensors; with faulty
    ones, undetected faults such as spikes and drifts look like collisions and set the false alarms)."""
    out = []
    for preset in sorted({r["scenario"]["sensors"] for r in rows}):
        data = SuiteData([r for r in rows if r["scenario"]["sensors"] == preset])
        if not data.test_keys or not data.val_keys:
            continue
        for det in data.detectors:
            op = operating_points(data, det)
            op.pop("draws")
            entry = {"sensors": preset, "detector": det}
            for budget in BUDGETS:
                tag = _tag(budget)
                entry[f"scale_{tag}"] = op[f"scale_{tag}"]
                entry[f"budget_met_{tag}"] = op[f"budget_met_{tag}"]
                for name in ("detection_rate_at", "false_alarms_per_hour_at", "delay_ms_median_at"):
                    entry[f"{name}_{tag}"] = op[f"{name}_{tag}"]["value"]
                    entry[f"{name}_{tag}_ci"] = op[f"{name}_{tag}"]["ci"]
            entry["pauc_10fah"] = op["pauc_10fah"]
            out.append(entry)
    return out


def rank_v1(table: list[dict], draws: dict[str, np.ndarray]) -> list[dict]:
    """Order by detection rate at 10 false alarms per hour; mark ties with the row above (paired)."""
    key = f"detection_rate_at_{_tag(10.0)}"

    def value(row):
        v = row[key]
        return v if v is not None and math.isfinite(v) else -1.0

    for row in table:
        row.setdefault(key, None)
    ordered = sorted(table, key=lambda r: (-value(r), r["detector"]))
    nothing = np.full(stats.BOOTSTRAP, np.nan)  # a detector that failed on every episode
    ties = stats.mark_ties(
        [r["detector"] for r in ordered], {r["detector"]: draws.get(r["detector"], nothing) for r in ordered}
    )
    for i, row in enumerate(ordered, 1):
        row["rank"] = i
        tie = ties[row["detector"]]
        row["tied_with_above"] = tie["tied"]
        row["difference_to_above_ci"] = tie["difference_ci"]
    return ordered


def _union_s(intervals: list[tuple[float, float]], lo: float, hi: float) -> float:
    """Length of the union of ``intervals`` clipped to [lo, hi], s."""
    total, end = 0.0, lo
    for a, b in sorted((max(a, lo), min(b, hi)) for a, b in intervals):
        if b <= end:
            continue
        total += b - max(a, end)
        end = b
    return total


def sensor_faults(rows: list[dict], budget: float = 10.0) -> list[dict]:
    """The sensor-fault test of one sensor preset's rows (one entry per detector, ``NAME+monitor`` ones
    included), at ``budget``'s operating point chosen on that preset's validation episodes:

    - ``faults``, ``flagged``, ``flagged_share`` (Clopper-Pearson interval) and ``flag_delay_ms_median``:
      the injected faults of the test episodes, those the detector reported as sensor faults from their
      first sample to `runner.FAULT_FLAG_S` after their end, and the delay to the report; also per kind;
    - ``false_alarms_in_faults`` by kind: unflagged alarm events (false alarms) that began in a fault's
      window (its samples and `runner.FAULT_TAIL_S` after); ``false_alarms_outside_per_hour``: the others
      over the collision-free time outside every fault window (Garwood interval);
    - ``detected_during_fault`` / ``collisions_during_fault`` and the same outside: observable collisions
      whose first touch lies in a fault's window, and the others."""
    from bdob_gym.benchmark.runner import FAULT_TAIL_S

    data = SuiteData(rows)
    if not data.test_keys or not data.val_keys:
        return []
    out = []
    for detector in data.detectors:
        test = data.rows(detector, data.test_keys)
        scale, met = validation_scale(data, detector, budget)
        i = test[0]["sweep"]["scales"].index(scale)
        faults = [f for r in test for f in r.get("faults", [])]
        kinds = sorted({f["kind"] for f in faults})
        flagged = [f for f in faults if f["flagged"]]
        delays = [f["flag_delay_ms"] for f in flagged if f["flag_delay_ms"] is not None]
        in_faults: dict[str, int] = {}
        outside = 0
        outside_s = 0.0
        counted_test = free_motion(test)
        for r, counted in zip(test, counted_test, strict=True):
            if not counted:
                continue
            inside = r["sweep"].get("false_alarms_in_fault", [{}] * (i + 1))[i]
            for kind, n in inside.items():
                in_faults[kind] = in_faults.get(kind, 0) + n
            outside += r["sweep"]["false_alarms"][i] - sum(inside.values())
            windows = [(f["start"], f["end"] + FAULT_TAIL_S) for f in r.get("faults", [])]
            duration = r["scenario"]["duration_s"]
            outside_s += max(0.0, r["free_time_s"] - _union_s(windows, 0.0, duration))
        during = [0, 0]
        clear = [0, 0]
        for r in test:
            for j, c in enumerate(r["collisions"]):
                if not c.get("observable", True):
                    continue
                into = during if c.get("during_fault") else clear
                into[0] += 1
                into[1] += bool(r["sweep"]["detected"][i][j])
        hours = outside_s / 3600.0
        entry = {
            "sensors": test[0]["scenario"]["sensors"],
            "detector": detector,
            "scale": scale,
            "budget_met": met,
            "faults": len(faults),
            "flagged": len(flagged),
            "flagged_share": _safe(len(flagged), len(faults)),
            "flagged_share_ci": list(stats.clopper_pearson(len(flagged), len(faults)))
            if faults
            else [None, None],
            "flag_delay_ms_median": float(np.median(delays)) if delays else math.nan,
            "flagged_by_kind": {
                k: [sum(f["flagged"] for f in faults if f["kind"] == k), sum(f["kind"] == k for f in faults)]
                for k in kinds
            },
            "false_alarms_in_faults": in_faults,
            "false_alarms_outside": int(outside),
            "hours_outside_faults": hours,
            "false_alarms_outside_per_hour": _safe(outside, hours),
            "false_alarms_outside_per_hour_garwood": list(stats.garwood(int(outside), hours))
            if hours > 0
            else [None, None],
            "collisions_during_fault": during[0],
            "detected_during_fault": during[1],
            "collisions_outside_fault": clear[0],
            "detected_outside_fault": clear[1],
            "fault_stops_per_hour_1x": _safe(
                sum(r.get("fault_stops", 0) for r, c in zip(test, counted_test, strict=True) if c),
                sum(r["free_time_s"] for r, c in zip(test, counted_test, strict=True) if c) / 3600.0,
            ),
        }
        out.append(entry)
    return out
