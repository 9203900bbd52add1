"""The report of `bdob_gym.paper.reduction`: markdown notes (the by-cause table with intervals, the phase
table, the premise, the ranked causes and a conclusion worded from the measured numbers) and the figure
``model_error_over_cycle.png``, for `bdob_gym.paper.reproduce`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bdob_gym.paper.reduction import SKIP_S


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.0f} %"


def _nm(x: float) -> str:
    return f"{x:.3f}"


def _ci(row: dict, key: str, fmt=_pct) -> str:
    lo, hi = row[key + "_ci"]
    return f"{fmt(row[key])} [{fmt(lo)}, {fmt(hi)}]"


def _rows(bc: dict) -> tuple[dict, dict, dict, dict]:
    """(model error alone, sensor errors alone, both, mass and inertia alone) rows of `by_cause`."""
    return tuple(bc["rows"])  # type: ignore[return-value]


def _by_cause_notes(bc: dict) -> list[str]:
    alone, sens, both, mass = _rows(bc)
    lo, hi = bc["inflation_ci"]
    lines = [
        f"keti7 on `paper_cycle` ({bc['cycle_s']:g} s cycle), collision-free, {len(bc['plants'])} physical "
        f"robots x {bc['cycles']} cycle(s), the same robots and episode seeds in every row, first {SKIP_S} "
        f"s left out. Intervals: 95 %, {bc['bootstrap']}. `rms removed` = 1 - RMS(BdDOB) / RMS(ROB), RMS "
        "over every sample of every joint; `band removed` = 1 - (BdDOB's max - min, summed over joints) / "
        "(ROB's), per robot (the paper's Fig. 5 reading; a constant offset leaves a band unchanged).",
        "",
        "| condition | ROB RMS (N m) | BdDOB RMS (N m) | rms removed | band removed | ROB band, mean "
        "over joints (N m) | ROB's energy in its mean |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in bc["rows"]:
        lines.append(
            f"| {r['condition']} | {_ci(r, 'rob_rms_nm', _nm)} | {_ci(r, 'bdob_rms_nm', _nm)} | "
            f"{_ci(r, 'rms_removed')} | {_ci(r, 'band_removed')} | {r['rob_band_nm']:.2f} | "
            f"{_pct(r['rob_mean_energy_share'])} |"
        )
    lines += [
        "",
        f"Model error removed (the `paper` model error alone, exact sensors): {_ci(alone, 'rms_removed')} by "
        f"RMS, {_ci(alone, 'band_removed')} by band. With the `{bc['sensors']}` sensors as well (the old "
        f"report's figure): {_ci(both, 'rms_removed')} by RMS; the sensor offset adds "
        f"{100 * bc['inflation']:.0f} points [{100 * lo:.0f}, {100 * hi:.0f}] (paired), as "
        f"{_pct(both['rob_mean_energy_share'])} of ROB's energy there is its per-joint mean. Sensor errors "
        f"alone: {_ci(sens, 'rms_removed')} by RMS (offset removed, no model error in it). Mass and inertia "
        f"alone: {_ci(mass, 'rms_removed')} by RMS, {_ci(mass, 'band_removed')} by band.",
        "",
    ]
    return lines


def _where_notes(wr: dict) -> list[str]:
    c, pr = wr["check"], wr["premise"]
    lines = [
        f"**Where it stays** (the `paper` model error alone, exact sensors, {len(wr['plants'])} robots x "
        f"{wr['cycles']} cycle(s)). tau_err = tau_J - ID_nom(q, q', q'') at each control step's midpoint: "
        f"{c['tau_err_exact_model_rms_nm']:.1e} N m RMS with the exact model, "
        f"{c['tau_err_paper_rms_nm']:.3f} N m with `paper`; ROB equals -K_R/(s + K_R) tau_err within "
        f"{c['rob_vs_lowpassed_tau_err']:.1e} (relative RMS). Phases: rest w_max < {wr['rest_rad_s']:g} "
        f"rad/s for {wr['rest_hold_s']:g} s or longer; start/reversal w_max below "
        f"{_pct(wr['slow_share'])} of the peak w_max; cruise the rest.",
        "",
        "| phase | share of time | BdDOB energy | tau_err energy | RMS(BdDOB) / RMS(tau_err) | "
        "mean corner (rad/s) |",
        "|---|---|---|---|---|---|",
    ]
    for p in wr["phases"]:
        if p["time_share"] == 0:
            lines.append(f"| {p['phase']} | 0 % | - | - | - | - |")
            continue
        lines.append(
            f"| {p['phase']} | {_pct(p['time_share'])} | {_pct(p['bdob_energy_share'])} | "
            f"{_pct(p['tau_err_energy_share'])} | {p['band_pass']:.2f} | {p['corner_rad_s_mean']:.1f} |"
        )
    edges = np.asarray(wr["by_time"]["edges_s"])
    e_share, t_share = np.asarray(wr["by_time"]["bdob_energy_share"]), np.asarray(wr["by_time"]["time_share"])
    first, last = edges[1:] <= 0.5 + 1e-9, edges[:-1] >= edges[-1] - 0.2 - 1e-9
    lines += [
        "",
        f"By time since the last start or reversal (0.1 s bins): {_pct(e_share[first].sum())} of BdDOB's "
        f"energy lies in the first 0.5 s after one ({_pct(t_share[first].sum())} of the time), "
        f"{_pct(e_share[last].sum())} in the last 0.2 s before the next ({_pct(t_share[last].sum())} of "
        f"the time); the largest bin is {edges[int(np.argmax(e_share))]:.1f}-"
        f"{edges[int(np.argmax(e_share)) + 1]:.1f} s ({_pct(e_share.max())}).",
    ]
    by_phase = ", ".join(
        f"{k} {_pct(v)}" for k, v in pr["share_above_corner_by_phase"].items() if v is not None
    )
    periodic = ", ".join(
        f"{_pct(v)} above the {k} corner ({pr['corners_rad_s'][k]:.1f} rad/s)"
        for k, v in pr["periodic_share_above"].items()
    )
    lines += [
        "",
        f"**The premise** (model error lies below the corner w_c = {pr['V']:g} w_max + {pr['U']:g} rad/s): "
        f"{_pct(pr['share_above_corner'])} of tau_err's energy lies above w_c(t) by short-time spectra (Hann "
        f"windows of {pr['window_s']:g} s every {pr['hop_s']:g} s, energy-weighted; main-lobe half-width "
        f"{pr['resolution_rad_s']:.1f} rad/s, so leakage counts as above; by the phase of the window's "
        f"centre: {by_phase}). Whole-cycle spectra (no leakage): {periodic}. BdDOB's first-order band "
        f"passes {_pct(pr['band_pass_energy'])} of tau_err's energy.",
        "",
        "**Causes one at a time** (each component of `paper` alone, exact sensors; ranked by BdDOB RMS):",
        "",
        "| cause | BdDOB RMS (N m) | ROB RMS (N m) | rms removed | band removed | share of the full preset's "
        "BdDOB energy | its BdDOB energy in start/reversal | its tau_err above w_c (short-time / whole-cycle "
        "above U) | `paper` without it: rms removed | band removed |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k in wr["causes"]:
        a, w = k["alone"], k["without"]
        lines.append(
            f"| {k['cause']} | {_ci(a, 'bdob_rms_nm', _nm)} | {_nm(a['rob_rms_nm'])} | "
            f"{_ci(a, 'rms_removed')} | {_ci(a, 'band_removed')} | {_pct(k['bdob_energy_share_of_full'])} | "
            f"{_pct(k['bdob_energy_share_start_reversal'])} | {_pct(k['tau_err_share_above_corner'])} / "
            f"{_pct(k['tau_err_periodic_share_above_U'])} | {_ci(w, 'rms_removed')} | "
            f"{_ci(w, 'band_removed')} |"
        )
    return [*lines, ""]


def notes(by_cause_result: dict, where_result: dict) -> list[str]:
    """Markdown lines: the by-cause table with intervals, the phase table, the premise, the ranked causes
    and a conclusion worded from the measured numbers."""
    return [
        "## Model-error reduction by cause, and where BdDOB leaves model error",
        "",
        *_by_cause_notes(by_cause_result),
        *_where_notes(where_result),
        _conclusion(by_cause_result, where_result),
        "",
    ]


def _conclusion(bc: dict, wr: dict) -> str:
    alone, _, both, _ = _rows(bc)
    slow = next(p for p in wr["phases"] if p["phase"] == "start/reversal")
    ratio = slow["bdob_energy_share"] / slow["time_share"] if slow["time_share"] else float("nan")
    top, others = wr["causes"][0], wr["causes"][1:]
    where = (
        "concentrated in the start and reversal phases"
        if ratio > 1.5
        else "spread along the cycle rather than concentrated in the start and reversal phases"
    )
    text = (
        f"**Conclusion.** With model error alone BdDOB removes {_ci(alone, 'rms_removed')} of ROB's RMS and "
        f"{_ci(alone, 'band_removed')} of its band; the {_pct(both['rms_removed'])} of the old report counts "
        f"the sensor offset as model error removed. What stays is {where}: start/reversal (w_max below "
        f"{_pct(wr['slow_share'])} of its peak) holds {_pct(slow['bdob_energy_share'])} of BdDOB's energy "
        f"in {_pct(slow['time_share'])} of the time ({ratio:.1f}x). By cause, {top['cause']} leads: alone it "
        f"leaves {top['alone']['bdob_rms_nm']:.3f} N m RMS, {_pct(top['bdob_energy_share_of_full'])} of the "
        f"full preset's BdDOB energy, and BdDOB removes {_pct(top['alone']['rms_removed'])} of it"
    )
    if others:
        removed = [k["alone"]["rms_removed"] for k in others]
        text += (
            f", against {_pct(min(removed))} to {_pct(max(removed))} of each other component; without it "
            f"BdDOB removes {_ci(top['without'], 'rms_removed')} by RMS and "
            f"{_ci(top['without'], 'band_removed')} by band (alone: {_pct(top['alone']['band_removed'])} of "
            "its band)"
        )
        above = [k["tau_err_share_above_corner"] for k in others]
        text += (
            f". {_pct(top['tau_err_share_above_corner'])} of its tau_err energy is above the adaptive corner "
            f"(others {_pct(min(above))} to {_pct(max(above))}; whole-cycle above U: "
            f"{_pct(top['tau_err_periodic_share_above_U'])})"
        )
    pr = wr["premise"]
    text += (
        f". For the whole `paper` error, {_pct(pr['share_above_corner'])} of tau_err's energy lies above "
        f"w_c(t) and the band passes {_pct(pr['band_pass_energy'])}."
    )
    return text


def plot(out_dir: str | Path, where_result: dict) -> Path:
    """``model_error_over_cycle.png`` in ``out_dir``: over one cycle of the worst robot, w_max and the corner
    (rad/s); -tau_err, ROB and BdDOB on its worst joint (N m); the share of tau_err's energy above the
    corner (short-time spectra) over time. Returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr, pr = where_result["trace"], where_result["premise"]
    t = np.asarray(tr["t"]) - tr["t0"]
    w = np.asarray(tr["w_max"])
    slow = w < where_result["slow_share"] * np.max(w)
    fig, axes = plt.subplots(3, 1, figsize=(9, 8.5), sharex=True)
    for ax in axes:
        ax.fill_between(t, 0, 1, where=slow, transform=ax.get_xaxis_transform(), color="0.9", lw=0)
    ax = axes[0]
    ax.plot(t, w, color="C0", label="w_max = max_i |q'_i|")
    ax.plot(t, pr["V"] * w, color="C0", ls="--", label=f"Table 1 boundary {pr['V']:g} w_max")
    ax.plot(t, tr["corner"], color="C1", label=f"BdDOB corner w_c = {pr['V']:g} w_max + {pr['U']:g}")
    ax.set_ylabel("rad/s")
    ax.legend(loc="upper center", fontsize=8)
    ax.set_title(
        "keti7, paper_cycle, model error `paper`, exact sensors; grey: start/reversal "
        f"(w_max < {100 * where_result['slow_share']:.0f} % of its peak)",
        fontsize=10,
    )
    ax = axes[1]
    ax.plot(t, tr["minus_tau_err"], color="k", lw=1.0, label="-tau_err (true model error)")
    ax.plot(t, tr["rob"], color="C1", lw=1.0, ls="--", label="ROB")
    ax.plot(t, tr["bdob"], color="C2", lw=1.4, label="BdDOB")
    ax.axhline(0, color="0.5", lw=0.5)
    ax.set_ylabel(f"joint {tr['joint']} torque (N m)")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[2]
    ax.plot(
        np.asarray(tr["stft_t"]) - tr["t0"], tr["stft_share"], color="C3", label="tau_err energy above w_c"
    )
    ax.set_ylim(0, 1)
    ax.set_ylabel("share of energy")
    ax.set_xlabel(f"time in the cycle (s; cycle from t = {tr['t0']:g} s)")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(
        f"short-time spectra of tau_err, all joints: Hann windows of {pr['window_s']:g} s at their centre "
        f"(resolution {pr['resolution_rad_s']:.1f} rad/s)",
        fontsize=9,
    )
    fig.tight_layout()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "model_error_over_cycle.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
