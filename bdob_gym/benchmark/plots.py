"""PNG plots of a benchmark run: ROC curves, delay distributions, false alarms against delay, and a sample
collision per detector (signal, threshold, contact onset, alarm; like the paper's Fig. 5)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from bdob_gym import detectors
from bdob_gym.benchmark import episodes
from bdob_gym.benchmark.suites import Scenario
from bdob_gym.detectors.base import StopRule
from bdob_gym.nominal import NominalModel
from bdob_gym.robots import catalogue


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


# One look per detector, in table order, so that curves lying on one another stay apart: later ones are
# drawn thinner, dashed and on top, with open markers of another shape.
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
LINESTYLES = ("-", "--", "-.", ":", (0, (6, 2, 1, 2, 1, 2)), (0, (1, 1)), (0, (8, 3)), (0, (3, 1, 3, 4)))


def styles(names: list[str]) -> dict[str, dict]:
    """Matplotlib keyword arguments (colour, marker, line style and width, z-order) of each detector."""
    out = {}
    for i, name in enumerate(names):
        out[name] = dict(
            color=f"C{i % 10}",
            marker=MARKERS[i % len(MARKERS)],
            ls=LINESTYLES[i % len(LINESTYLES)],
            lw=max(2.4 - 0.35 * i, 0.8),
            ms=max(7.0 - 0.6 * i, 3.5),
            mfc="none",
            zorder=2 + i,
        )
    return out


def roc(out: Path, table: list[dict]) -> None:
    look = styles([row["detector"] for row in table])
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for row in table:
        points = sorted((p["false_positive_rate"], p["detection_rate"]) for p in row["roc"])
        xs, ys = zip(*[(0.0, 0.0), *points, (1.0, 1.0)], strict=True)
        ax.plot(xs, ys, label=f"{row['detector']} (AUC {row['roc_auc']:.2f})", **look[row["detector"]])
    ax.set(
        xlabel="false-positive rate (1 s collision-free windows)",
        ylabel="detection rate",
        title="Version 0 ROC: 1 s collision-free windows, threshold scales 0.5x-4x (the FROC: tradeoff.png)",
        xlim=(-0.02, 1.02),
        ylim=(-0.02, 1.04),
    )
    ax.legend(fontsize=7, loc="lower right")
    _save(fig, out / "roc.png")


def delays(out: Path, rows: list[dict], table: list[dict]) -> None:
    names = [row["detector"] for row in table]
    data = [
        [
            c["delay_ms"]
            for r in rows
            if r["detector"] == n and r["status"] == "ok"
            for c in r["collisions"]
            if c["detected"]
        ]
        for n in names
    ]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.boxplot([d if d else [np.nan] for d in data], tick_labels=names, showfliers=True)
    ax.set(
        ylabel="detection delay from contact onset (ms)", title="Delay distributions (detected collisions)"
    )
    ax.tick_params(axis="x", rotation=20)
    _save(fig, out / "delays.png")


def false_alarms_vs_delay(out: Path, table: list[dict]) -> None:
    """One marker per detector, named in the legend (labels beside the points overprint where detectors
    share a delay and a false-alarm rate)."""
    look = styles([row["detector"] for row in table])
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for row in table:
        x, y = row["delay_ms_median"], row["false_alarms_per_hour"]
        if x is None or y is None or not (math.isfinite(x) and math.isfinite(y)):
            continue
        style = look[row["detector"]]
        ax.plot(
            [x],
            [y],
            ls="none",
            marker=style["marker"],
            ms=8,
            mew=1.6,
            mfc="none",
            color=style["color"],
            zorder=style["zorder"],
            label=f"{row['detector']} ({x:.3g} ms, {y:.3g}/h)",
        )
    ax.set(
        xlabel="median delay (ms)",
        ylabel="false alarms per hour",
        title="False alarms against delay, at the calibrated thresholds (1x)",
    )
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_ylim(bottom=-0.3)
    ax.legend(fontsize=7, loc="best")
    _save(fig, out / "false_alarms_vs_delay.png")


def sample_collision(out: Path, rows: list[dict]) -> None:
    """Re-simulate a scenario with a collision that most detectors detected (the first such, by key) and plot
    every detector around its onset."""
    ok = [r for r in rows if r["status"] == "ok" and r["collisions"]]
    if not ok:
        return
    votes: dict[tuple[str, int], int] = {}
    for r in ok:
        for i, c in enumerate(r["collisions"]):
            votes[(r["key"], i)] = votes.get((r["key"], i), 0) + bool(c["detected"])
    (key, index), _ = max(sorted(votes.items()), key=lambda item: item[1])
    chosen = next(r for r in ok if r["key"] == key)
    scenario = Scenario(**chosen["scenario"])
    recorded = episodes.run(scenario)
    collision = [c for c in recorded.contacts if c.collision][index]
    candidates = [chosen]
    robot = catalogue.make(scenario.robot)
    nominal = NominalModel(robot)
    terms = nominal.terms_batch(recorded.recording.q, recorded.recording.dq)
    thresholds = {
        r["detector"]: r["thresholds"]
        for r in rows
        if r["key"] == candidates[0]["key"] and r["status"] == "ok"
    }
    t = recorded.recording.t
    view = (t > collision.onset - 0.3) & (t < collision.onset + 0.3)
    fig, axes = plt.subplots(
        len(thresholds), 1, figsize=(7, 1.9 * len(thresholds)), sharex=True, squeeze=False
    )
    for ax, (name, th) in zip(axes[:, 0], sorted(thresholds.items()), strict=True):
        det = detectors.make(name, robot, nominal=nominal, stop=StopRule(thresholds=np.array(th)))
        result = det.evaluate(recorded.recording, terms)
        ratio = np.abs(result.signal[view]) / np.array(th)
        joint = int(np.nanargmax(np.nanmax(ratio, axis=0)))
        ax.plot(t[view], result.signal[view, joint], lw=1, label=f"{name}, joint {joint + 1}")
        ax.axhline(th[joint], color="k", ls=":", lw=0.8)
        ax.axhline(-th[joint], color="k", ls=":", lw=0.8, label="threshold")
        ax.axvline(collision.onset, color="r", lw=0.8, label="contact onset")
        alarm = np.flatnonzero(result.alarm & view & (t >= collision.onset))
        if len(alarm):
            ax.axvline(
                t[alarm[0]],
                color="g",
                ls="--",
                lw=0.8,
                label=f"alarm (+{(t[alarm[0]] - collision.onset) * 1e3:.0f} ms)",
            )
        ax.set_ylabel(det.units)
        ax.legend(fontsize=6, loc="upper left")
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(
        f"{scenario.robot}: {collision.kind} contact, {collision.region}, {collision.link}", fontsize=9
    )
    _save(fig, out / "sample_collision.png")


def froc_envelope(curve: list[dict]) -> tuple[list[float], list[float]]:
    """The FROC's upper envelope over a scale sweep: for each false-alarm rate reached, the best detection
    rate reachable within it (a non-decreasing step function of the false-alarm rate)."""
    points = sorted((p["test_false_alarms_per_hour"], p["test_detection_rate"]) for p in curve)
    xs, ys, best = [], [], -math.inf
    for x, y in points:
        if not (math.isfinite(x) and math.isfinite(y)):
            continue
        best = max(best, y)
        if xs and x == xs[-1]:
            ys[-1] = best
        else:
            xs.append(x)
            ys.append(best)
    return xs, ys


def _fmt_scale(scale: float) -> str:
    return f"{scale:.3g}x"


def tradeoff(out: Path, table: list[dict]) -> None:
    """An FROC (free-response operating characteristic, as detection in streams is reported): detection
    rate on observable collisions against false alarms per hour of collision-free motion on the test split,
    on a log axis, over the threshold-scale sweep. The curve is the upper envelope (monotone); the dots are
    the scales themselves, not joined (a higher scale can detect more: a lower one may keep an alarm on
    across a touch). Zero false alarms lie below the rate the free time can resolve (3.0/T): drawn at that
    rate with a left-pointing marker. Squares and circles: the 1/h and 10/h operating points (scales chosen
    on validation), where the free time resolves them."""
    rows = [r for r in table if r.get("curve")]
    if not rows:
        return
    hours = rows[0].get("free_hours_test") or 0.0
    floor = 3.0 / hours if hours > 0 else 1.0
    look = styles([row["detector"] for row in rows])
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    xmax = floor
    for row in rows:
        style = look[row["detector"]]
        color = style["color"]
        xs, ys = froc_envelope(row["curve"])
        xs = [max(x, floor) for x in xs]
        if xs:
            xmax = max(xmax, max(xs))
            ax.step(xs, ys, where="post", color=color, lw=style["lw"], ls=style["ls"], label=row["detector"])
        for p in row["curve"]:
            x, y = p["test_false_alarms_per_hour"], p["test_detection_rate"]
            if math.isfinite(x) and math.isfinite(y):
                ax.plot([max(x, floor)], [y], ls="none", marker="<" if x < floor else ".", ms=3, color=color)
        for budget, marker in (("1fah", "s"), ("10fah", "o")):
            if not row.get(f"resolvable_{budget}", True):
                continue
            px, py = row.get(f"false_alarms_per_hour_at_{budget}"), row.get(f"detection_rate_at_{budget}")
            if px is not None and py is not None and math.isfinite(px) and math.isfinite(py):
                ax.plot(
                    [max(px, floor)], [py], marker=marker, color=color, ms=9, mfc="none", mew=1.8, ls="none"
                )
    for budget in (1.0, 10.0):
        ax.axvline(budget, color="0.6", ls=":", lw=0.8)
    ax.axvline(floor, color="0.3", ls="--", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlim(min(floor, 1.0) / 1.5, max(xmax, 10.0) * 1.5)
    lo = min(p["scale"] for p in rows[0]["curve"])
    hi = max(p["scale"] for p in rows[0]["curve"])
    resolved = [b for b in ("1fah", "10fah") if rows[0].get(f"resolvable_{b}", True)]
    points = (
        "squares/circles: 1/h and 10/h operating points"
        if resolved
        else "no budget resolvable: no operating point"
    )
    ax.set(
        xlabel=f"false alarms per hour of collision-free motion (test; dashed: 3/T = {floor:.3g}/h, the "
        "resolution of the free time)",
        ylabel="detection rate (observable collisions)",
        title=f"FROC over threshold scales {_fmt_scale(lo)}-{_fmt_scale(hi)} (steps: upper envelope; "
        f"dots: each scale)\n{points}",
        ylim=(0, 1.02),
    )
    ax.title.set_fontsize(8)
    ax.xaxis.label.set_fontsize(8)
    ax.legend(fontsize=7, loc="lower right")
    _save(fig, out / "tradeoff.png")


def performance_profile(out: Path, rows: list[dict], table: list[dict]) -> None:
    """rliable's performance profile (Agarwal et al., NeurIPS 2021; `bdob_gym.benchmark.aggregate`) of the
    leaderboard's first version-1 suite: for each tau, the share of arm-runs (physical robots of each arm)
    whose detection rate exceeds tau, with pointwise 95 % stratified-bootstrap bands, one curve per
    detector in ranking order (the first len(MARKERS)). Withheld, and a stale file removed, below
    `aggregate.MIN_PROFILE_ARMS` arms or `aggregate.MIN_PROFILE_RUNS` physical robots in an arm."""
    from bdob_gym.benchmark import aggregate

    path = out / "performance_profile.png"
    ranked = [r for r in table if "detection_rate_at_10fah" in r]
    if not ranked:
        return
    suite, sensors = ranked[0].get("suite", "?"), ranked[0].get("headline_sensors")
    ranked = [r for r in ranked if r.get("suite", "?") == suite]
    chosen = [r for r in rows if sensors is None or r.get("scenario", {}).get("sensors") == sensors]
    scores = aggregate.suite_scores(chosen, suite)
    if scores is None or aggregate.profile_withheld([len(r) for r in scores["runs"]]):
        path.unlink(missing_ok=True)
        return
    names = [r["detector"] for r in ranked if r["detector"] in scores["scores"]]
    shown = names[: len(MARKERS)]
    look = styles(shown)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for name in shown:
        profile = aggregate.profile_estimate(scores["scores"][name])
        style = look[name]
        taus, low, high = profile["taus"], *profile["ci"]
        ax.fill_between(taus, low, high, color=style["color"], alpha=0.15, lw=0, step="post")
        ax.step(
            taus,
            profile["value"],
            where="post",
            color=style["color"],
            ls=style["ls"],
            lw=style["lw"],
            zorder=style["zorder"],
            label=name,
        )
    runs = [len(r) for r in scores["runs"]]
    spread = f"{min(runs)}" if min(runs) == max(runs) else f"{min(runs)}-{max(runs)}"
    more = f"; the top {len(shown)} of {len(names)} rows" if len(shown) < len(names) else ""
    where = f", {sensors} sensors" if sensors else ""
    ax.set(
        xlabel="tau: detection rate on observable collisions of one physical robot",
        ylabel="share of arm-runs with a detection rate > tau",
        title=f"Performance profile (rliable's score distribution), {suite}{where}\n"
        f"{len(runs)} arms x {spread} physical robots, {scores['basis']}\n"
        f"bands: 95 % stratified bootstrap over physical robots within each arm{more}",
        xlim=(0.0, 1.02),  # past 1, so that the drop to 0 at tau = 1 shows
        ylim=(0.0, 1.02),
    )
    ax.title.set_fontsize(8)
    ax.legend(fontsize=7, loc="lower left")
    _save(fig, path)


def write_all(out: Path, rows: list[dict], table: list[dict]) -> None:
    tradeoff(out, table)
    performance_profile(out, rows, table)
    roc(out, table)
    delays(out, rows, table)
    false_alarms_vs_delay(out, table)
    sample_collision(out, rows)
