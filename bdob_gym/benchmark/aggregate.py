"""Aggregates over arms by rliable's method: interquartile mean, stratified bootstrap, probability of
improvement and performance profiles.

Method of R. Agarwal, M. Schwarzer, P. S. Castro, A. Courville and M. G. Bellemare, "Deep Reinforcement
Learning at the Edge of the Statistical Precipice", NeurIPS 2021, as its package ``rliable`` (1.2)
implements it in ``rliable.metrics`` and ``rliable.library``. The definitions are restated and computed
here so that the base install needs no rliable; ``tests/test_aggregate.py`` checks every figure against
rliable's own functions.

**Units.** rliable's *task* is an arm (``scenario["robot"]``); its *runs* are that arm's physical robots
(``plant_seed``: each its own model error and sensor offsets). The score of one arm-run is the detection
rate on observable collisions of that physical robot's test episodes, at the 10/h operating point (the
threshold scale chosen on the validation split) where the free time resolves that budget, else at the
calibrated thresholds (1x); `arm_run_scores` says which. A physical robot without an observable collision
has no score and is left out (the same for every detector: collisions are labels of the recording).

Scores of one detector are given per arm, ``scores[m]`` of shape (runs_m,), or as rliable's matrix of
shape (runs, arms). Arms may have different numbers of runs; with equal numbers every figure is rliable's.

- **Interquartile mean** (``metrics.aggregate_iqm``, ``scipy.stats.trim_mean(scores, 0.25, axis=None)``):
  sort the N arm-run scores pooled over arms, drop floor(N/4) at each end, average the rest.
- **Stratified bootstrap** (``library.StratifiedBootstrap``, ``task_bootstrap=False``): a draw resamples,
  within each arm, that arm's runs with replacement; the arms stay. The interval is that of repeating
  the benchmark on other physical robots of the same arms. 95 % percentile intervals
  (``library.get_interval_estimates(..., method="percentile")``; rliable's default of 50 000 draws).
- **Probability of improvement** (``metrics.probability_of_improvement``): per arm m,
  P(X_m > Y_m) = U_m / (n_x n_y), with U_m the Mann-Whitney statistic of X's runs over Y's (the pairs
  of runs with x > y, ties counted half), averaged over arms. rliable draws X's runs and Y's
  independently (``library.StratifiedIndependentBootstrap``; ``paired=False`` here). Two detectors of a
  leaderboard are scored on the same physical robots, so the report draws one set of robots for both
  (``paired=True``): the runs stay paired as the data are.
- **Performance profile** (``library.create_performance_profile``, score distributions): for each tau,
  the fraction of arm-run scores above tau, with pointwise intervals (rliable's default of 2000 draws).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from bdob_gym.benchmark import scoring

LEVEL = 0.95
IQM_REPS = 50_000
"""Bootstrap draws of the IQM and probability-of-improvement intervals (rliable's
``get_interval_estimates`` default)."""
PROFILE_REPS = 2000
"""Bootstrap draws of the performance-profile bands (rliable's ``create_performance_profile`` default)."""
PROFILE_TAUS = np.linspace(0.0, 1.0, 101)
"""Thresholds tau of the performance profile: detection rates 0 to 1 in steps of 0.01."""
MIN_PROFILE_ARMS = 2
MIN_PROFILE_RUNS = 3
"""Fewest arms, and fewest physical robots in every arm, for which the performance profile is drawn;
below either the figure is withheld (one line in the report says so)."""
BUDGET = 10.0
"""The false-alarm budget (per hour) whose operating point scores an arm-run, where it is resolvable."""

Scores = Sequence[np.ndarray] | np.ndarray
"""One detector's scores: per arm an array (runs_m,), or rliable's matrix (runs, arms)."""


class IndexSource(Protocol):
    """What draws the bootstrap's run indices: ``integers(n, size=(reps, n))`` as `numpy.random.Generator`
    has it (a test can replay rliable's own draws through it)."""

    def integers(self, high: int, size: tuple[int, int]) -> np.ndarray: ...


def columns(scores: Scores) -> list[np.ndarray]:
    """Per-arm score arrays of ``scores`` (a (runs, arms) matrix is split into its columns), checked: every
    arm has at least one run, and every score is finite."""
    if isinstance(scores, np.ndarray) and scores.ndim == 2:
        arms = [np.asarray(scores[:, m], dtype=float) for m in range(scores.shape[1])]
    else:
        arms = [np.asarray(a, dtype=float) for a in scores]
    if not arms:
        raise ValueError("scores hold no arm")
    for m, a in enumerate(arms):
        if a.ndim != 1 or not len(a):
            raise ValueError(f"arm {m}: scores must be a non-empty 1-D array of runs, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"arm {m}: scores must be finite (leave runs without a score out)")
    return arms


def interquartile_mean(scores: Scores) -> float:
    """rliable's ``aggregate_iqm``: the 25 % trimmed mean of all arm-run scores pooled."""
    return float(_iqm_rows(np.concatenate(columns(scores))[None, :])[0])


def probability_of_improvement(scores_x: Scores, scores_y: Scores) -> float:
    """rliable's ``probability_of_improvement``: P(X_m > Y_m) per arm (Mann-Whitney U / (n_x n_y), ties
    half), averaged over arms."""
    x, y = _pair_columns(scores_x, scores_y, paired=False)
    per_arm = [
        _u_statistic(xm, ym, np.ones((1, len(xm))), np.ones((1, len(ym))))[0] / (len(xm) * len(ym))
        for xm, ym in zip(x, y, strict=True)
    ]
    return float(np.mean(per_arm))


def performance_profile(scores: Scores, taus: Sequence[float] = PROFILE_TAUS) -> np.ndarray:
    """rliable's score distribution: for each tau (T,), the fraction of arm-run scores above it."""
    pooled = np.concatenate(columns(scores))
    return (pooled[:, None] > np.asarray(taus, dtype=float)[None, :]).mean(axis=0)


def resample(runs: Sequence[int], reps: int, rng: IndexSource) -> list[np.ndarray]:
    """Run indices of a stratified bootstrap: per arm m, (reps, runs[m]) indices into its runs, drawn
    with replacement within the arm (arm by arm, in order)."""
    return [np.asarray(rng.integers(n, size=(reps, n))) for n in runs]


def iqm_estimate(scores: Scores, reps: int = IQM_REPS, rng: IndexSource | int = 0) -> dict:
    """The interquartile mean with its 95 % stratified-bootstrap percentile interval:
    ``{"value", "ci": [low, high]}``."""
    arms = columns(scores)
    draws = _iqm_rows(
        np.concatenate(
            [a[i] for a, i in zip(arms, resample([len(a) for a in arms], reps, _rng(rng)), strict=True)],
            axis=1,
        )
    )
    return {"value": interquartile_mean(arms), "ci": _interval(draws)}


def improvement_estimate(
    scores_x: Scores,
    scores_y: Scores,
    paired: bool = True,
    reps: int = IQM_REPS,
    rng: IndexSource | int = 0,
) -> dict:
    """P(X > Y) (`probability_of_improvement`) with its 95 % stratified-bootstrap percentile interval:
    ``{"value", "ci": [low, high], "paired"}``. ``paired``: one draw of runs for both (run i of X and of
    Y is the same physical robot); else X and Y drawn independently, as rliable does."""
    x, y = _pair_columns(scores_x, scores_y, paired)
    source = _rng(rng)
    draws_x = resample([len(a) for a in x], reps, source)
    draws_y = draws_x if paired else resample([len(a) for a in y], reps, source)
    per_arm = []
    for xm, ym, ix, iy in zip(x, y, draws_x, draws_y, strict=True):
        per_arm.append(_u_statistic(xm, ym, _counts(ix, len(xm)), _counts(iy, len(ym))) / (len(xm) * len(ym)))
    draws = np.mean(per_arm, axis=0)
    return {"value": probability_of_improvement(x, y), "ci": _interval(draws), "paired": paired}


def profile_estimate(
    scores: Scores,
    taus: Sequence[float] = PROFILE_TAUS,
    reps: int = PROFILE_REPS,
    rng: IndexSource | int = 0,
) -> dict:
    """The performance profile with pointwise 95 % stratified-bootstrap percentile intervals:
    ``{"taus" (T,), "value" (T,), "ci" (2, T)}``."""
    arms = columns(scores)
    taus = np.asarray(taus, dtype=float)
    total = sum(len(a) for a in arms)
    above = np.zeros((reps, len(taus)))
    for a, i in zip(arms, resample([len(a) for a in arms], reps, _rng(rng)), strict=True):
        # how often each run was drawn, times whether it lies above each tau
        above += _counts(i, len(a)) @ (a[:, None] > taus[None, :]).astype(float)
    return {"taus": taus, "value": performance_profile(arms, taus), "ci": _interval(above / total)}


def arm_run_scores(data: scoring.SuiteData, points: dict[str, dict]) -> dict:
    """Per detector and arm, the arm-run scores (module docstring) of a suite's test split:

    ``{"basis", "arms" (names), "runs" (per arm, the plant seeds kept), "left_out" (physical robots
    without an observable collision), "scores": {detector: [array (runs_m,) per arm]}}``. ``points``:
    `scoring.operating_points` of each detector (its ``scale_10fah`` and ``resolvable_10fah``)."""
    tag = f"{BUDGET:g}fah"
    resolvable = bool(points) and all(p.get(f"resolvable_{tag}", False) for p in points.values())
    basis = (
        f"at the {BUDGET:g}/h operating point (threshold scale chosen on the validation split)"
        if resolvable
        else f"at the calibrated thresholds (1x; the {BUDGET:g}/h budget is not resolvable here)"
    )
    runs: dict[tuple[str, object], list[int]] = {}  # (arm, plant seed) -> its test episodes
    for e, s in enumerate(data.scenarios):
        runs.setdefault((s["robot"], s["plant_seed"]), []).append(e)
    arms = sorted({arm for arm, _ in runs}, key=str)
    per_detector: dict[str, list[np.ndarray]] = {}
    kept: list[list] = []
    for detector in data.detectors:
        rows = data.rows(detector, data.test_keys)
        n_obs, n_det = np.zeros(len(rows)), np.zeros(len(rows))
        index = rows[0]["sweep"]["scales"].index(points[detector][f"scale_{tag}"]) if resolvable else None
        for e, detected, _, _, _ in scoring._collisions(rows, index):
            n_obs[e] += 1
            n_det[e] += detected
        if not kept:  # observability is a label of the recording: the same runs for every detector
            kept = [
                [
                    seed
                    for seed in sorted((s for a, s in runs if a == arm), key=str)
                    if n_obs[runs[(arm, seed)]].sum()
                ]
                for arm in arms
            ]
        per_detector[detector] = [
            np.array([n_det[runs[(arm, seed)]].sum() / n_obs[runs[(arm, seed)]].sum() for seed in seeds])
            for arm, seeds in zip(arms, kept, strict=True)
        ]
    with_runs = [m for m, seeds in enumerate(kept) if seeds]
    return {
        "basis": basis,
        "at_operating_point": resolvable,
        "arms": [arms[m] for m in with_runs],
        "runs": [kept[m] for m in with_runs],
        "left_out": len(runs) - sum(len(k) for k in kept),
        "scores": {d: [s[m] for m in with_runs] for d, s in per_detector.items()},
    }


def over_arms(table: dict, order: Sequence[str], reps: int = IQM_REPS, seed: int = 0) -> dict:
    """The report's aggregate section for detectors in ranking ``order`` (best first): per detector the
    IQM [95 %], and P(it > the next row) [95 %], paired. ``table``: `arm_run_scores`."""
    scores = table["scores"]
    rows = []
    ranked = [d for d in order if d in scores and table["arms"]]
    for i, detector in enumerate(ranked):
        entry: dict = {"detector": detector, "iqm": iqm_estimate(scores[detector], reps, seed)}
        if i + 1 < len(ranked):
            below = ranked[i + 1]
            entry["improvement_over_next"] = {
                "vs": below,
                **improvement_estimate(scores[detector], scores[below], paired=True, reps=reps, rng=seed),
            }
        rows.append(entry)
    runs = [len(r) for r in table["runs"]]
    return {
        "basis": table["basis"],
        "at_operating_point": table["at_operating_point"],
        "arms": table["arms"],
        "runs_per_arm": runs,
        "left_out": table["left_out"],
        "reps": reps,
        "rows": rows,
        "profile_withheld": profile_withheld(runs),
    }


def profile_withheld(runs_per_arm: Sequence[int]) -> str | None:
    """Why the performance profile is not drawn (too few arms or runs), or None."""
    arms, fewest = len(runs_per_arm), min(runs_per_arm, default=0)
    if arms >= MIN_PROFILE_ARMS and fewest >= MIN_PROFILE_RUNS:
        return None
    return (
        f"Performance profile withheld: {arms} arm(s), {fewest} physical robot(s) in the smallest; it needs "
        f"at least {MIN_PROFILE_ARMS} arms and {MIN_PROFILE_RUNS} physical robots in each."
    )


def suite_scores(rows: list[dict], suite: str) -> dict | None:
    """`arm_run_scores` of one suite from its episode rows (None without a validation and a test split)."""
    data = scoring.SuiteData([r for r in rows if r.get("suite", "?") == suite])
    if not data.test_keys or not data.val_keys:
        return None
    return arm_run_scores(data, {d: scoring.operating_points(data, d) for d in data.detectors})


def _rng(rng: IndexSource | int) -> IndexSource:
    return np.random.default_rng(rng) if isinstance(rng, (int, np.integer)) else rng


def _iqm_rows(values: np.ndarray) -> np.ndarray:
    """The 25 % trimmed mean of each row of ``values`` (reps, N), as scipy's ``trim_mean``."""
    n = values.shape[1]
    cut = int(0.25 * n)
    return np.sort(values, axis=1)[:, cut : n - cut].mean(axis=1)


def _counts(indices: np.ndarray, n: int) -> np.ndarray:
    """(reps, n) how often each of n runs was drawn, from (reps, k) indices."""
    reps = len(indices)
    flat = (indices + n * np.arange(reps)[:, None]).ravel()
    return np.bincount(flat, minlength=reps * n).reshape(reps, n).astype(float)


def _u_statistic(x: np.ndarray, y: np.ndarray, count_x: np.ndarray, count_y: np.ndarray) -> np.ndarray:
    """Mann-Whitney U of X over Y per draw: sum over run pairs of count_x[i] count_y[j] s(x_i, y_j), with
    s = 1 for x > y, 1/2 for a tie, 0 otherwise."""
    s = (x[:, None] > y[None, :]) + 0.5 * (x[:, None] == y[None, :])
    return ((count_x @ s) * count_y).sum(axis=1)


def _pair_columns(scores_x: Scores, scores_y: Scores, paired: bool) -> tuple[list, list]:
    x, y = columns(scores_x), columns(scores_y)
    if len(x) != len(y):
        raise ValueError(f"X has {len(x)} arms and Y {len(y)}: they must be scored on the same arms")
    if paired and any(len(a) != len(b) for a, b in zip(x, y, strict=True)):
        raise ValueError("paired: X and Y must have the same runs (physical robots) in every arm")
    return x, y


def _interval(draws: np.ndarray) -> list:
    """95 % percentile interval of bootstrap ``draws`` (reps,) or per column of (reps, T): [low, high]."""
    alpha = (1.0 - LEVEL) / 2
    low, high = np.percentile(draws, [100 * alpha, 100 * (1 - alpha)], axis=0)
    if np.ndim(low) == 0:
        return [float(low), float(high)]
    return [low, high]
