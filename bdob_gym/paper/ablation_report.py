"""Findings, tables and plots of the ablation (`bdob_gym.paper.ablation`): where the paper's choice sits, what
beats it by more than the data resolve, the REPRODUCTION.md section and ``ablation_sweeps.png`` /
``ablation_tradeoff.png``. Pure functions of the rows `bdob_gym.paper.ablation.run` returns."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bdob_gym.paper.ablation import DISTAL_LINKS, TRADEOFF_SCALES, Dataset


def paper_row(rows: list[dict], robot: str) -> dict:
    """The paper's choice on ``robot``."""
    return next(r for r in rows if r["robot"] == robot and r["paper"] and r["group"] == "band")


def better_than_paper(rows: list[dict]) -> list[dict]:
    """Variants that beat the paper's choice on the same robot by more than the data resolve, in the
    order of the benchmark's ranking rule: more collisions detected; or as many, and at least two false
    alarm events fewer; or as many detected, no more false alarms, and a median delay shorter by more than
    one control step (1 ms)."""
    out = []
    for r, paper in _against_paper(rows):
        if r["detected"] != paper["detected"]:
            if r["detected"] > paper["detected"]:
                out.append(r)
            continue
        if r["false_alarms"] <= paper["false_alarms"] - 2:
            out.append(r)
        elif r["false_alarms"] <= paper["false_alarms"] and _shorter(r, paper, 1.0):
            out.append(r)
    return out


def _against_paper(rows: list[dict]):
    """(variant row, the paper's row of the same robot) for every variant that is not the paper's."""
    for robot in dict.fromkeys(r["robot"] for r in rows):
        paper = paper_row(rows, robot)
        for r in rows:
            if r["robot"] == robot and not r["paper"]:
                yield r, paper


def _shorter(r: dict, paper: dict, margin_ms: float) -> bool:
    a, b = r["delay_ms_median"], paper["delay_ms_median"]
    return a is not None and b is not None and a < b - margin_ms - 1e-9


def more_sensitive_than_paper(rows: list[dict]) -> list[dict]:
    """Variants with the paper's detection rate and no more false alarms whose calibrated threshold is
    lower (by more than 5 %): they would detect lighter contacts."""
    out = []
    for r, paper in _against_paper(rows):
        same = r["detected"] == paper["detected"] and r["false_alarms"] <= paper["false_alarms"]
        if same and r["threshold_nm_mean"] < 0.95 * paper["threshold_nm_mean"]:
            out.append(r)
    return out


def summary(rows: list[dict]) -> list[str]:
    """Headline findings per robot, computed from ``rows``: where the paper's choice sits, what is more
    sensitive at its detection rate and false alarms, what beats it, and what the base and V change."""
    lines = []
    for robot in dict.fromkeys(r["robot"] for r in rows):
        mine = [r for r in rows if r["robot"] == robot]
        paper = paper_row(rows, robot)
        by_label = {r["label"]: r for r in mine}
        v_rows = [r for r in mine if r["group"] == "V"]
        same = [
            r
            for r in mine
            if not r["paper"]
            and r["detected"] >= paper["detected"]
            and r["false_alarms"] <= paper["false_alarms"]
        ]
        best = min(same, key=lambda r: r["threshold_nm_mean"], default=None)
        text = (
            f"**{robot}**: the paper's choice detects {paper['detected']} of {paper['collisions']} with "
            f"{paper['false_alarms']} false alarms ({_fmt(paper['false_alarms_per_hour'])} per hour), median "
            f"delay {_fmt(paper['delay_ms_median'])} ms, calibrated threshold "
            f"{_fmt(paper['threshold_nm_mean'])} N m. "
        )
        if best is not None and best["threshold_nm_mean"] < paper["threshold_nm_mean"]:
            text += (
                f"At its detection and false alarms the most sensitive variant is {best['label']} "
                f"({_fmt(best['threshold_nm_mean'])} N m, "
                f"{100 * (1 - best['threshold_nm_mean'] / paper['threshold_nm_mean']):.0f} % lower). "
            )
        beaten = [r["label"] for r in better_than_paper(mine)]
        text += (
            f"Beaten by the ranking rule by: {', '.join(beaten)}. "
            if beaten
            else "Nothing beats it by the ranking rule beyond the data's resolution. "
        )
        text += (
            f"V from {_fmt(v_rows[0]['value'])} to {_fmt(v_rows[-1]['value'])}: threshold "
            f"{_fmt(v_rows[0]['threshold_nm_mean'])} to {_fmt(v_rows[-1]['threshold_nm_mean'])} N m, false "
            f"alarms {v_rows[0]['false_alarms']} to {v_rows[-1]['false_alarms']}. "
        )
        dob_base = by_label.get("BdDOB model-free (DOB base)")
        if dob_base is not None:
            text += (
                f"Model-free base: detects {dob_base['detected']}, {dob_base['false_alarms']} false alarms, "
                f"threshold {_fmt(dob_base['threshold_nm_mean'])} N m"
            )
            for name in ("ROB", "DOB"):
                if name in by_label:
                    r = by_label[name]
                    text += (
                        f"; {name} detects {r['detected']}, median delay {_fmt(r['delay_ms_median'])} ms, "
                        f"threshold {_fmt(r['threshold_nm_mean'])} N m"
                    )
            text += "."
        lines += [text, ""]
    return lines


def _fmt(value, digits: int = 3) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def markdown(rows: list[dict], datasets: list[Dataset]) -> list[str]:
    """The ablation section of REPRODUCTION.md: data, one table per robot, what beats the paper's choice."""
    lines = ["## Ablation: the adaptive band against its alternatives (item 5)", ""]
    for d in datasets:
        lines.append(
            f"- `{d.robot}` ({d.task}, model error `{d.model_error}`, sensors `{d.sensors}`): "
            f"{len(d.plants)} physical robots x {len(d.plants[0].tests)} test episodes of {d.duration_s:g} s "
            f"(contact presets {', '.join(d.contacts)}, on links {', '.join(DISTAL_LINKS)}; "
            f"{d.collisions} collisions), calibrated on {len(d.plants[0].calibration)} collision-free "
            "episodes of each robot."
        )
    lines += [
        "",
        "Protocol: every episode recorded once, every variant replayed offline on the same recordings, "
        "thresholds 25 % above the collision-free peak of the same robot, the benchmark's event matching "
        "and metrics (open loop; no force metrics). Paper's choice: `bdob` with V = 2(n - 1), U = 2 rad/s, "
        "K_noise = 100 rad/s, momentum base (U and K_noise are bdob-gym's defaults; the paper does not give "
        "them). `thr` is the mean calibrated threshold (N m): lower is more sensitive.",
        "",
    ]
    for robot in dict.fromkeys(r["robot"] for r in rows):
        lines += [
            f"### {robot}",
            "",
            "| factor | variant | detection rate | impacts | pushes, clamps | false alarms / h | "
            "delay median (ms) | delay p95 (ms) | thr (N m) | ROC AUC |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            if r["robot"] != robot:
                continue
            name = f"**{r['label']}** (paper)" if r["paper"] and "paper" not in r["label"] else r["label"]
            lines.append(
                f"| {r['group']} | {name} | {_fmt(r['detection_rate'])} "
                f"({r['detected']}/{r['collisions']}) | {_fmt(r['detection_rate_transient'])} | "
                f"{_fmt(r['detection_rate_quasi_static'])} | {_fmt(r['false_alarms_per_hour'])} | "
                f"{_fmt(r['delay_ms_median'])} | {_fmt(r['delay_ms_p95'])} | "
                f"{_fmt(r['threshold_nm_mean'])} | {_fmt(r['roc_auc'])} |"
            )
        lines.append("")
    lines += ["### Headline", "", *summary(rows)]
    lines += ["### Where an alternative beats the paper's choice", ""]
    for robot in dict.fromkeys(r["robot"] for r in rows):
        paper = paper_row(rows, robot)
        lines.append(
            f"Resolution on `{robot}`: one false alarm is {3600 / paper['free_time_s']:.0f} per hour, one "
            f"collision {100 / max(paper['collisions'], 1):.1f} % of the detection rate, delays come in "
            "control steps (1 ms)."
        )
    lines.append("")
    better = better_than_paper(rows)
    if not better:
        lines.append("No variant beats the paper's choice by more than that resolution on either robot.")
    for r in better:
        paper = paper_row(rows, r["robot"])
        lines.append(
            f"- `{r['robot']}`, {r['group']}: **{r['label']}** beats the paper's choice: detected "
            f"{r['detected']} vs {paper['detected']} of {r['collisions']}, false alarms "
            f"{r['false_alarms']} vs {paper['false_alarms']} ({_fmt(r['false_alarms_per_hour'])} vs "
            f"{_fmt(paper['false_alarms_per_hour'])} per hour), median delay {_fmt(r['delay_ms_median'])} vs "
            f"{_fmt(paper['delay_ms_median'])} ms."
        )
    sensitive = more_sensitive_than_paper(rows)
    if sensitive:
        lines += [
            "",
            "Same detection rate and no more false alarms, with a lower calibrated threshold "
            "(more sensitive to light contacts):",
            "",
        ]
    for r in sensitive:
        paper = paper_row(rows, r["robot"])
        lines.append(
            f"- `{r['robot']}`, {r['group']}: **{r['label']}**: threshold {_fmt(r['threshold_nm_mean'])} N m "
            f"against {_fmt(paper['threshold_nm_mean'])} N m, median delay {_fmt(r['delay_ms_median'])} vs "
            f"{_fmt(paper['delay_ms_median'])} ms."
        )
    lines += [
        "",
        "Ranking rule (the benchmark's): detection rate, then false alarms per hour, then median delay. "
        "Figures: `ablation_sweeps.png` (each factor against the benchmark's metrics), "
        "`ablation_tradeoff.png` (false-positive rate of 1 s collision-free windows against median delay, "
        "threshold scales "
        f"{TRADEOFF_SCALES[0]}x-{TRADEOFF_SCALES[-1]}x; the paper's choice marked; at the lowest scales the "
        "alarm is on most of the time and its events merge within the 0.5 s refractory time, so the rate "
        "falls again).",
        "",
    ]
    return lines


def _plotted(value: float | None) -> float:
    """``value`` to 4 significant digits (NaN for None): points equal up to float noise plot equal."""
    if value is None or not np.isfinite(value):
        return np.nan
    return float(f"{value:.4g}")


def _readable_range(ax) -> None:
    """Widen a y range so narrow that its tick labels would all read the same (e.g. every delay 5 ms
    but for float noise): to +-5 % around its middle, at least +-0.05."""
    low, high = ax.get_ylim()
    middle = 0.5 * (low + high)
    if high - low < 1e-3 * max(abs(middle), 1.0):
        half = max(0.05 * abs(middle), 0.05)
        ax.set_ylim(middle - half, middle + half)


def plots(out: Path, rows: list[dict]) -> list[Path]:
    """``ablation_sweeps.png`` and ``ablation_tradeoff.png`` in ``out``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    robots = list(dict.fromkeys(r["robot"] for r in rows))
    numeric = ("V", "U", "K_noise")
    metrics = (
        ("detection_rate", "detection rate"),
        ("false_alarms_per_hour", "false alarms / h"),
        ("delay_ms_median", "median delay (ms)"),
        ("threshold_nm_mean", "calibrated threshold (N m)"),
    )
    fig, axes = plt.subplots(len(metrics), len(numeric), figsize=(10, 9), squeeze=False)
    for j, group in enumerate(numeric):
        for i, (metric, label) in enumerate(metrics):
            ax = axes[i, j]
            for c, robot in enumerate(robots):
                mine = [r for r in rows if r["robot"] == robot and r["group"] == group]
                xs = [r["value"] for r in mine]
                ys = [_plotted(r[metric]) for r in mine]
                # the second robot dashed with open squares: where both lie on one line, both show
                ax.plot(
                    xs,
                    ys,
                    marker="os"[c % 2],
                    ls="-" if c % 2 == 0 else "--",
                    ms=3 if c % 2 == 0 else 5,
                    mfc=None if c % 2 == 0 else "none",
                    color=f"C{c}",
                    zorder=2 + c,
                    label=robot,
                )
                for r in mine:
                    if r["paper"]:
                        ax.plot(r["value"], _plotted(r[metric]), "*", ms=11, color=f"C{c}", mec="k")
            _readable_range(ax)
            if group in ("U", "K_noise"):
                ax.set_xscale("log")
                ax.set_xticks(sorted({r["value"] for r in rows if r["group"] == group}))
                ax.xaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
                ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
            ax.set_ylabel(label, fontsize=8)
            ax.tick_params(labelsize=7)
            if i == len(metrics) - 1:
                ax.set_xlabel(group + (" (rad/s)" if group != "V" else " (paper: 2(n - 1))"))
            if i == 0:
                ax.set_title(f"sweep of {group} (star: paper's choice)", fontsize=8)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    sweeps = out / "ablation_sweeps.png"
    fig.savefig(sweeps, dpi=100)
    plt.close(fig)
    fig, axes = plt.subplots(1, len(robots), figsize=(5.5 * len(robots), 4.5), squeeze=False)
    for ax, robot in zip(axes[0], robots, strict=True):
        mine = [r for r in rows if r["robot"] == robot]
        v_paper = next(r["value"] for r in mine if r["group"] == "V" and r["paper"])
        shown = [r for r in mine if r["group"] == "band" and r["paper"]]
        shown += [r for r in mine if r["group"] == "V" and r["value"] in (0.0, 2 * v_paper)]
        shown += [
            r
            for r in mine
            if r["label"]
            in ("fixed w_L=10", "U=20", "K_noise=50", "ROB", "DOB", "BdDOB model-free (DOB base)")
        ]
        for c, r in enumerate(shown):
            pts = [
                (p["delay_ms_median"], p["false_positive_rate"], p["scale"])
                for p in r["tradeoff"]
                if p["delay_ms_median"] is not None and p["false_positive_rate"] is not None
            ]
            if not pts:
                continue
            xs, ys, _ = zip(*pts, strict=True)
            paper = c == 0
            ax.plot(
                xs,
                ys,
                "-o" if paper else "--.",
                color="C3" if paper else f"C{c % 10 if c != 3 else 9}",
                lw=2 if paper else 0.9,
                ms=4,
                label=("paper's choice" if paper else r["label"]),
            )
            if paper:
                for x, y, s in pts:
                    ax.annotate(
                        f"x{s:g}", (x, y), fontsize=6, color="C3", xytext=(3, 3), textcoords="offset points"
                    )
                at = next(p for p in pts if p[2] == 1.0)
                ax.plot(
                    at[0],
                    at[1],
                    "*",
                    color="C3",
                    ms=15,
                    mec="k",
                    zorder=5,
                    label="paper's choice, calibrated threshold",
                )
        finite = [
            p["delay_ms_median"]
            for r in shown
            if r["label"] != "DOB"
            for p in r["tradeoff"]
            if p["delay_ms_median"] is not None
        ]
        if finite:
            ax.set_xlim(-0.5, 1.1 * max(finite) + 1.0)  # DOB's slow end runs off the right
        ax.set(
            xlabel="median detection delay (ms)",
            ylabel="false-positive rate (1 s collision-free windows)",
            title=f"{robot}: false alarms against delay,\nthreshold x{TRADEOFF_SCALES[0]:g}..x"
            f"{TRADEOFF_SCALES[-1]:g} the calibrated one",
        )
        ax.legend(fontsize=6)
    fig.tight_layout()
    tradeoff = out / "ablation_tradeoff.png"
    fig.savefig(tradeoff, dpi=100)
    plt.close(fig)
    return [sweeps, tradeoff]
