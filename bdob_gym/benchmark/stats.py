"""Statistics of the leaderboard: intervals, paired comparisons, operating points.

- **Resampling unit.** Episodes are not independent: those of one physical robot (``plant_seed``) share
  its model error and sensor offsets. `resample_weights` draws a stratified two-stage bootstrap (as
  rliable does for runs, Agarwal et al., NeurIPS 2021): within each stratum (robot), physical robots with
  replacement, then episodes of each drawn robot with replacement. A draw is a vector of episode
  weights (how often each episode was drawn), so every pooled statistic is a weighted sum.
- **Intervals** are 95 % percentile intervals over ``BOOTSTRAP`` draws.
- **Paired comparison.** Two detectors scored on the same episodes are compared with the *same* draws:
  the interval of the difference of their statistics. A row of the leaderboard is **tied** with the row
  above when that interval contains 0.
- **Operating points.** For a false-alarm budget (per hour of collision-free motion), the threshold scale
  is the smallest on the scale grid whose pooled false-alarm rate on the *validation* episodes is within
  the budget; the test episodes are then scored at that scale.
- **Partial AUC** of the trade-off curve (detection rate against false alarms per hour), over
  [0, ``max_per_hour``], of the curve's upper envelope (the best detection rate reachable within each
  false-alarm rate), divided by ``max_per_hour``: 1 is perfect detection with no false alarm.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

BOOTSTRAP = 1000
LEVEL = 0.95


def resample_weights(
    strata: Sequence, clusters: Sequence, draws: int = BOOTSTRAP, seed: int = 0
) -> np.ndarray:
    """(draws, E) episode weights of a stratified two-stage bootstrap.

    ``strata`` and ``clusters`` (E,) label each episode with its stratum (e.g. robot) and cluster (e.g.
    physical robot); the stratum and cluster sizes are kept in every draw."""
    strata, clusters = np.asarray(strata), np.asarray(clusters)
    if strata.shape != clusters.shape or strata.ndim != 1:
        raise ValueError("strata and clusters must be 1-D label arrays of the same length")
    rng = np.random.default_rng(seed)
    weights = np.zeros((draws, len(strata)))
    for stratum in sorted(set(strata.tolist()), key=str):
        in_stratum = np.flatnonzero(strata == stratum)
        labels = sorted(set(clusters[in_stratum].tolist()), key=str)
        members = [in_stratum[clusters[in_stratum] == c] for c in labels]
        picks = rng.integers(len(members), size=(draws, len(members)))
        times = np.stack([np.bincount(row, minlength=len(members)) for row in picks])
        for c, episodes in enumerate(members):
            # k draws of a cluster, each resampling its n episodes: multinomial(k n, uniform) in all
            n = len(episodes)
            weights[:, episodes] = rng.multinomial(times[:, c] * n, np.full(n, 1.0 / n))
    return weights


def interval(values: np.ndarray) -> list[float | None]:
    """Percentile interval of bootstrap ``values`` (NaN draws dropped), or [None, None]."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if not len(values):
        return [None, None]
    tail = 100 * (1 - LEVEL) / 2
    low, high = np.percentile(values, [tail, 100 - tail])
    return [float(low), float(high)]


def ratio(weights: np.ndarray, numerator: np.ndarray, denominator: np.ndarray) -> np.ndarray:
    """Pooled ratio sum(w num) / sum(w den) per draw (NaN where the denominator is 0)."""
    num, den = weights @ numerator, weights @ denominator
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


def weighted_median(weights: np.ndarray, values: np.ndarray, episode: np.ndarray) -> np.ndarray:
    """Median of ``values`` (one per event, event i belonging to episode ``episode[i]``) per draw, each
    event weighted by its episode's weight in the draw (NaN where a draw holds no event)."""
    if not len(values):
        return np.full(len(weights), np.nan)
    order = np.argsort(values, kind="stable")
    sorted_values = np.asarray(values, dtype=float)[order]
    w = weights[:, np.asarray(episode)[order]]
    cumulative = np.cumsum(w, axis=1)
    total = cumulative[:, -1]
    out = np.full(len(weights), np.nan)
    ok = total > 0
    # the lower and the upper median, averaged where they differ (as np.median of the repeated values)
    low = np.array(
        [np.searchsorted(c, t / 2, side="left") for c, t in zip(cumulative[ok], total[ok], strict=True)]
    )
    high = np.array(
        [np.searchsorted(c, t / 2, side="right") for c, t in zip(cumulative[ok], total[ok], strict=True)]
    )
    high = np.minimum(high, len(sorted_values) - 1)
    even = np.array([float(t) % 2 == 0 for t in total[ok]])
    out[ok] = np.where(even, 0.5 * (sorted_values[low] + sorted_values[high]), sorted_values[low])
    return out


def paired_difference(a: np.ndarray, b: np.ndarray) -> list[float | None]:
    """Interval of ``a - b`` over the same bootstrap draws (both arrays indexed by draw)."""
    return interval(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))


def mark_ties(
    order: Sequence[str], draws: dict[str, np.ndarray], higher_is_better: bool = True
) -> dict[str, dict]:
    """For each name in ranking ``order`` (best first), the paired interval of its difference to the row
    above (above minus it, in the better direction) and whether it is tied with that row (the interval
    contains 0)."""
    out: dict[str, dict] = {}
    sign = 1.0 if higher_is_better else -1.0
    for above, name in itertools.pairwise(order):
        ci = paired_difference(sign * draws[above], sign * draws[name])
        tied = ci[0] is None or ci[0] <= 0.0
        out[name] = {"vs": above, "difference_ci": ci, "tied": bool(tied)}
    if order:
        out[order[0]] = {"vs": None, "difference_ci": [None, None], "tied": False}
    return out


def scale_for_budget(
    scales: Sequence[float], false_alarms: Sequence[float], free_hours: float, per_hour: float
) -> tuple[float, bool]:
    """The smallest scale whose pooled false-alarm rate (``false_alarms[i]`` at ``scales[i]`` over
    ``free_hours`` of collision-free motion) is within ``per_hour``, and whether any scale met it (if
    none does, the largest scale)."""
    if free_hours <= 0:
        raise ValueError("free_hours must be positive: the validation split has no collision-free time")
    order = np.argsort(scales)
    for i in order:
        if false_alarms[i] / free_hours <= per_hour:
            return float(scales[i]), True
    return float(scales[order[-1]]), False


def partial_auc(per_hour: Sequence[float], detection: Sequence[float], max_per_hour: float) -> float:
    """Normalised area under the upper envelope of (false alarms per hour, detection rate) points over
    [0, max_per_hour] (see the module docstring)."""
    if max_per_hour <= 0:
        raise ValueError("max_per_hour must be positive")
    x = np.asarray(per_hour, dtype=float)
    y = np.asarray(detection, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    grid = np.linspace(0.0, max_per_hour, 2001)
    envelope = np.array([y[x <= g].max() if np.any(x <= g) else 0.0 for g in grid])
    return float(np.trapezoid(envelope, grid) / max_per_hour)


def garwood(events: int, hours: float, confidence: float = 0.95) -> tuple[float, float]:
    """Exact Poisson (Garwood 1936) interval of a rate, per hour, for ``events`` in ``hours``:

        [chi2.ppf(a/2, 2k) / 2, chi2.ppf(1 - a/2, 2k + 2) / 2] / T,   a = 1 - confidence

    (the lower end is 0 for k = 0). Zero events in T hours bound the rate below about 3.7/T at 95 %
    two-sided (3.0/T one-sided)."""
    from scipy.stats import chi2

    if hours <= 0:
        raise ValueError(f"hours must be positive, got {hours!r}")
    a = 1.0 - confidence
    low = 0.0 if events == 0 else float(chi2.ppf(a / 2, 2 * events) / 2)
    high = float(chi2.ppf(1 - a / 2, 2 * events + 2) / 2)
    return low / hours, high / hours


def clopper_pearson(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact binomial (Clopper-Pearson 1934) interval of a proportion:
    [Beta.ppf(a/2, k, n - k + 1), Beta.ppf(1 - a/2, k + 1, n - k)], the ends 0 and 1 at k = 0 and k = n."""
    from scipy.stats import beta

    if trials <= 0:
        raise ValueError(f"trials must be positive, got {trials!r}")
    a = 1.0 - confidence
    low = 0.0 if successes == 0 else float(beta.ppf(a / 2, successes, trials - successes + 1))
    high = 1.0 if successes == trials else float(beta.ppf(1 - a / 2, successes + 1, trials - successes))
    return low, high


def rate_upper_bound(events: int, hours: float, confidence: float = 0.95) -> float:
    """One-sided exact Poisson upper bound of a rate, per hour: chi2.ppf(confidence, 2k + 2) / (2 T);
    for k = 0 at 95 %: -ln(0.05) / T = 3.0 / T."""
    from scipy.stats import chi2

    if hours <= 0:
        raise ValueError(f"hours must be positive, got {hours!r}")
    return float(chi2.ppf(confidence, 2 * events + 2) / 2) / hours
