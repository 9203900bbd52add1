"""How much model error BdDOB removes, by cause, and where along the cycle it stays (its report:
`bdob_gym.paper.reduction_report`).

The experiment case's "model-error effect removed" compares BdDOB with ROB on collision-free cycles of keti7
(`bdob_gym.paper.reproduce.experiment_case`). Under ``realistic`` sensors most of ROB's signal is the
torque-sensor offset, which BdDOB's high-pass removes; counting it as model error inflates the figure.
This module separates the causes and measures where the rest stays.

Metrics on signals (arrays (T, n), N m; one row per control step, one column per joint):

    rms_removed  = 1 - RMS(bdob) / RMS(rob),   RMS(x) = sqrt( mean over all samples AND all joints of x^2 )
    band_removed = 1 - sum_j band_j(bdob) / sum_j band_j(rob),   band_j(x) = max_t x_j - min_t x_j

Joints are pooled: RMS over every sample of every joint (the energy of all joints together), bands summed
over joints (the mean band). A constant offset adds to RMS(rob) but leaves every band unchanged. The band
is the paper's Fig. 5 reading (ROB swings about -10 .. +2 N m over the cycle, BdDOB stays within about
+-1 N m).

Sign: ``tau_err = tau_J - ID_nom(q, q', q'')`` (true joint torque minus the nominal inverse dynamics, eq. 8
with the plant's friction); with exact sensors ROB = -K_R / (s + K_R) tau_err and BdDOB = -Q_band tau_err.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from bdob_gym import detectors, tasks
from bdob_gym.benchmark.episodes import run_env
from bdob_gym.envs.stop_signal import StopSignalEnv
from bdob_gym.nominal import NominalModel
from bdob_gym.robots import catalogue
from bdob_gym.simulation import model_error as model_error_mod
from bdob_gym.simulation import sensors as sensors_mod
from bdob_gym.simulation.model_error import ModelErrorSpec
from bdob_gym.truth import Recording

SKIP_S = 0.5
"""Samples before this (s) are left out, as `experiment_case` does (detector warm-up)."""
EPISODE_SEED = 20_000
"""Episode seed = this + plant: the experiment case's collision-free test episodes."""
CAUSES: dict[str, tuple[str, ...]] = {
    "mass and inertia": ("mass_scale", "inertia_scale"),
    "CoM offsets (gravity error)": ("com_offset_m",),
    "viscous friction": ("viscous_friction",),
    "Coulomb friction": ("coulomb_friction",),
    "armature": ("armature_scale",),
}
"""The components of a `ModelErrorSpec` taken one at a time (mass and inertia together: the paper's
statement). Zeroing a component does not change the draws of the others (each draws from the same stream)."""


# -- metrics on signals ----------------------------------------------------------------------------------
def _pair(rob: np.ndarray, bdob: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rob, bdob = np.asarray(rob, dtype=float), np.asarray(bdob, dtype=float)
    rob = rob[:, None] if rob.ndim == 1 else rob
    bdob = bdob[:, None] if bdob.ndim == 1 else bdob
    if rob.ndim != 2 or rob.shape != bdob.shape or len(rob) < 2:
        raise ValueError(
            f"rob and bdob must be arrays of one shape (T >= 2, n), got {rob.shape}, {bdob.shape}"
        )
    if not (np.all(np.isfinite(rob)) and np.all(np.isfinite(bdob))):
        raise ValueError("rob and bdob must be finite")
    return rob, bdob


def rms(x: np.ndarray) -> float:
    """sqrt(mean over all samples and joints of x^2), N m."""
    return float(np.sqrt(np.mean(np.square(x))))


def band(x: np.ndarray) -> np.ndarray:
    """Fluctuation band per joint, max_t x - min_t x (n,), N m. A constant offset does not change it."""
    x = np.asarray(x, dtype=float)
    x = x[:, None] if x.ndim == 1 else x
    return x.max(axis=0) - x.min(axis=0)


def rms_removed(rob: np.ndarray, bdob: np.ndarray) -> float:
    """1 - RMS(bdob) / RMS(rob), joints pooled (RMS over every sample of every joint)."""
    rob, bdob = _pair(rob, bdob)
    if rms(rob) == 0:
        raise ValueError("rob is zero: nothing to remove")
    return 1.0 - rms(bdob) / rms(rob)


def band_removed(rob: np.ndarray, bdob: np.ndarray) -> float:
    """1 - sum_j band_j(bdob) / sum_j band_j(rob) (bands summed over joints); constant offsets change
    neither band."""
    rob, bdob = _pair(rob, bdob)
    total = float(band(rob).sum())
    if total == 0:
        raise ValueError("rob is constant: no band to remove")
    return 1.0 - float(band(bdob).sum()) / total


def tau_err(rec: Recording, nominal: NominalModel) -> np.ndarray:
    """The true model error along a collision-free recording with exact sensors, (T, n), N m:

        tau_err_k = tau_k - ID_nom((q_k + q_{k-1}) / 2, (q'_k + q'_{k-1}) / 2, (q'_k - q'_{k-1}) / dt)

    tau_k is the joint torque that acted over [t_{k-1}, t_k] (zero-order hold), so the step's mean
    acceleration and its midpoint state go with it (with the exact model this leaves ~1e-6 N m; one-sided
    states leave ~1e-3). Row 0 repeats row 1. Valid only for exact sensors and no contact."""
    dt = float(rec.t[1] - rec.t[0])
    q_mid, dq_mid = 0.5 * (rec.q[1:] + rec.q[:-1]), 0.5 * (rec.dq[1:] + rec.dq[:-1])
    ddq = (rec.dq[1:] - rec.dq[:-1]) / dt
    out = np.empty_like(rec.tau)
    for k in range(len(ddq)):
        out[k + 1] = rec.tau[k + 1] - nominal.inverse_dynamics(q_mid[k], dq_mid[k], ddq[k])
    out[0] = out[1]
    return out


def share_above_corner(
    x: np.ndarray, corner: np.ndarray, dt: float, window_s: float = 2.0, hop_s: float = 0.05, pad: int = 8
) -> dict[str, np.ndarray]:
    """Short-time share of the energy of ``x`` (T, n) above the corner ``corner`` (T,), rad/s.

    Windows of ``window_s`` (Hann w), every ``hop_s``; per window the window-weighted mean
    m = sum w^2 x / sum w^2 is removed (its energy counts as below any corner > 0), the rest zero-padded
    ``pad`` times and Fourier transformed; the share is E(omega > w_c) / E_total with E_total = sum (w x)^2
    and w_c the w^2-weighted mean corner of the window; joints pooled. Resolution: the Hann main lobe's
    half-width is 2 * 2 pi / window_s rad/s. Returns ``index`` (the window centres' rows), ``share``,
    ``energy`` (E_total) and ``corner`` (rad/s) per window."""
    x = np.asarray(x, dtype=float)
    L, hop = round(window_s / dt), max(1, round(hop_s / dt))
    if L < 4 or L > len(x):
        raise ValueError(f"window_s must span 4 samples up to the signal's length, got {window_s}")
    w = np.hanning(L)
    w2 = w**2
    nfft = pad * L
    omega = 2 * math.pi * np.fft.rfftfreq(nfft, dt)
    weight = np.full(len(omega), 2.0)  # one-sided spectrum: every bin but DC (and Nyquist) counts twice
    weight[0] = 1.0
    if nfft % 2 == 0:
        weight[-1] = 1.0
    starts = np.arange(0, len(x) - L + 1, hop)
    share, energy, wc = np.empty(len(starts)), np.empty(len(starts)), np.empty(len(starts))
    for i, s in enumerate(starts):
        seg = x[s : s + L]
        mean = (w2[:, None] * seg).sum(axis=0) / w2.sum()
        spec = np.abs(np.fft.rfft((seg - mean) * w[:, None], nfft, axis=0)) ** 2
        power = (spec * weight[:, None]).sum(axis=1)
        total = float(np.sum((w[:, None] * seg) ** 2))
        wc[i] = float(np.sum(w2 * corner[s : s + L]) / w2.sum())
        detrended = float(np.sum(((seg - mean) * w[:, None]) ** 2))
        above = float(power[omega > wc[i]].sum() / power.sum()) * detrended if power.sum() > 0 else 0.0
        share[i] = above / total if total > 0 else 0.0
        energy[i] = total
    return {"index": starts + L // 2, "share": share, "energy": energy, "corner": wc}


def periodic_share_above(x: np.ndarray, dt: float, period_s: float, omega_c: float) -> float:
    """Share of the energy of ``x`` (T, n) above ``omega_c`` (rad/s) over the whole periods it holds (a
    rectangular window of whole periods: the lines of a periodic signal fall on bins, no leakage); joints
    pooled, DC included in the total."""
    per = round(period_s / dt)
    m = per * (len(x) // per) if per > 0 else 0
    if m < 2:
        raise ValueError("x must hold at least one whole period")
    seg = np.asarray(x, dtype=float)[-m:]
    spec = np.abs(np.fft.rfft(seg, axis=0)) ** 2
    spec[1:] *= 2.0
    omega = 2 * math.pi * np.fft.rfftfreq(m, dt)
    return float(spec[omega > omega_c].sum() / spec.sum())


# -- runs ------------------------------------------------------------------------------------------------
@dataclass
class _Run:
    t: np.ndarray  # (T,) s, from SKIP_S on
    dq: np.ndarray
    rob: np.ndarray
    bdob: np.ndarray
    corner: np.ndarray  # BdDOB's w_c = V w_max + U, rad/s
    tau_err: np.ndarray | None


class _Bench:
    """keti7 on ``paper_cycle``, collision-free, its nominal model and default detectors."""

    def __init__(self, cycles: int) -> None:
        if not isinstance(cycles, int) or cycles < 1:
            raise ValueError(f"cycles must be a positive integer, got {cycles!r}")
        self.robot = catalogue.make("keti7")
        self.nominal = NominalModel(self.robot)
        self.task = tasks.paper_cycle(self.robot)
        self.period = self.task.period
        self.cycles = cycles

    def run(self, error: ModelErrorSpec | str, spec, plant: int, with_tau_err: bool = False) -> _Run:
        env = StopSignalEnv(
            self.robot,
            task="paper_cycle",
            model_error=error,
            sensors=spec,
            contacts="off",
            default_steps=round(self.cycles * self.period * 1000),
        )
        rec = run_env(env, seed=EPISODE_SEED + plant, plant_seed=plant).recording
        env.close()
        terms = self.nominal.terms_batch(rec.q, rec.dq)
        rob = detectors.make("rob", self.robot, nominal=self.nominal).evaluate(rec, terms).signal
        det = detectors.make("bdob", self.robot, nominal=self.nominal)
        bdob = det.evaluate(rec, terms).signal
        keep = rec.t > SKIP_S
        err = tau_err(rec, self.nominal)[keep] if with_tau_err else None
        return _Run(rec.t[keep], rec.dq[keep], rob[keep], bdob[keep], det.corner(rec.dq)[keep], err)


def _plants(plants: list[int]) -> list[int]:
    if not plants or not all(isinstance(p, int) for p in plants):
        raise ValueError(f"plants must be a non-empty list of integer plant seeds, got {plants!r}")
    return list(plants)


def _interval(samples: np.ndarray) -> list[float]:
    return [float(np.percentile(samples, 2.5)), float(np.percentile(samples, 97.5))]


def _summary(runs: list[_Run], idx: np.ndarray) -> dict:
    """Point estimates (all robots) and bootstrap intervals (robots resampled, rows of ``idx``)."""
    e_rob = np.array([np.sum(r.rob**2) for r in runs])  # every run has the same number of samples
    e_bdob = np.array([np.sum(r.bdob**2) for r in runs])
    b_rob = np.array([band(r.rob).sum() for r in runs])
    b_bdob = np.array([band(r.bdob).sum() for r in runs])
    size = runs[0].rob.size
    boot = {
        "rob_rms_nm": np.sqrt(e_rob[idx].sum(1) / (size * idx.shape[1])),
        "bdob_rms_nm": np.sqrt(e_bdob[idx].sum(1) / (size * idx.shape[1])),
        "rms_removed": 1 - np.sqrt(e_bdob[idx].sum(1) / e_rob[idx].sum(1)),
        "band_removed": 1 - b_bdob[idx].sum(1) / b_rob[idx].sum(1),
    }
    rob, bdob = np.concatenate([r.rob for r in runs]), np.concatenate([r.bdob for r in runs])
    point = {
        "rob_rms_nm": rms(rob),
        "bdob_rms_nm": rms(bdob),
        "rms_removed": rms_removed(rob, bdob),
        "band_removed": 1 - float(b_bdob.sum() / b_rob.sum()),
    }
    out: dict = {}
    for key, value in point.items():
        out[key] = value
        out[key + "_ci"] = _interval(boot[key])
    means = np.concatenate([r.rob.mean(axis=0) for r in runs])
    out["rob_mean_energy_share"] = float(np.sum(means**2) * len(runs[0].rob) / e_rob.sum())
    out["rob_band_nm"] = float(np.mean(b_rob / runs[0].rob.shape[1]))
    out["bdob_band_nm"] = float(np.mean(b_bdob / runs[0].rob.shape[1]))
    out["_boot_rms_removed"] = boot["rms_removed"]
    out["_boot_band_removed"] = boot["band_removed"]
    return out


def _public(row: dict) -> dict:
    return {k: v for k, v in row.items() if not k.startswith("_")}


def _header(plants: list[int], cycles: int, bench: _Bench) -> dict:
    """What every result of this module states first: the arm, its task, the robots and cycles."""
    return {
        "robot": "keti7",
        "task": "paper_cycle",
        "plants": plants,
        "cycles": cycles,
        "cycle_s": bench.period,
    }


def by_cause(
    plants: list[int],
    cycles: int = 3,
    sensors: str | sensors_mod.SensorSpec = "realistic",
    n_boot: int = 2000,
    seed: int = 0,
) -> dict:
    """BdDOB against ROB on collision-free cycles of the same physical robots (``plant_seed`` = each of
    ``plants``, episode seed 20000 + plant) under four conditions: the ``paper`` model error with exact
    sensors (model error alone), the exact model with ``sensors`` (sensor errors alone: offsets, gains,
    noise), both, and the ``paper`` preset's mass and inertia error alone with exact sensors.

    Each row: ROB and BdDOB RMS (N m), `rms_removed`, `band_removed` (pooled over robots: energies summed,
    per-robot bands summed) with 95 % percentile intervals from ``n_boot`` bootstrap resamples of the
    physical robots (generator seeded with ``seed``); ``rob_mean_energy_share``: the share of ROB's energy in
    its per-joint mean (the offset). ``inflation``: rms_removed(both) - rms_removed(model error alone), paired
    bootstrap (the same resamples)."""
    plants = _plants(plants)
    bench = _Bench(cycles)
    spec = sensors_mod.resolve(sensors)
    paper = model_error_mod.preset("paper")
    conditions = {
        "model error alone": (paper, sensors_mod.resolve("ideal")),
        "sensor errors alone": (model_error_mod.preset("exact"), spec),
        "both (the old report's figure)": (paper, spec),
        "mass and inertia alone": (_only(paper, CAUSES["mass and inertia"]), sensors_mod.resolve("ideal")),
    }
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(plants), (n_boot, len(plants)))
    rows = []
    for label, (error, s) in conditions.items():
        runs = [bench.run(error, s, p) for p in plants]
        rows.append({"condition": label, **_summary(runs, idx)})
    alone, both = rows[0], rows[2]
    inflation = both["_boot_rms_removed"] - alone["_boot_rms_removed"]
    return {
        **_header(plants, cycles, bench),
        "sensors": sensors if isinstance(sensors, str) else "custom",
        "bootstrap": f"{n_boot} resamples of the {len(plants)} physical robots, seed {seed}",
        "rows": [_public(r) for r in rows],
        "inflation": both["rms_removed"] - alone["rms_removed"],
        "inflation_ci": _interval(inflation),
    }


def _only(spec: ModelErrorSpec, names: tuple[str, ...]) -> ModelErrorSpec:
    """``spec`` with every component but ``names`` zeroed."""
    zero = {n: 0.0 for f in CAUSES.values() for n in f if n not in names}
    return dataclasses.replace(spec, **zero)


def _without(spec: ModelErrorSpec, names: tuple[str, ...]) -> ModelErrorSpec:
    return dataclasses.replace(spec, **{n: 0.0 for n in names})


# -- where it stays --------------------------------------------------------------------------------------
def _phases(run: _Run, slow_share: float, rest_rad_s: float, rest_hold_s: float) -> np.ndarray:
    """Per sample: 0 rest (w_max < ``rest_rad_s`` for at least ``rest_hold_s`` in a row), 1 start/reversal
    (w_max below ``slow_share`` of the run's peak w_max, and not rest), 2 cruise (the rest)."""
    w = np.abs(run.dq).max(axis=1)
    out = np.full(len(w), 2)
    out[w < slow_share * w.max()] = 1
    still = np.concatenate([[False], w < rest_rad_s, [False]])
    edges = np.flatnonzero(np.diff(still.astype(int)))
    dt = float(run.t[1] - run.t[0])
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        if (b - a) * dt >= rest_hold_s:
            out[a:b] = 0
    return out


PHASES = ("rest", "start/reversal", "cruise")


def _premise(
    runs: list[_Run], labels: list[np.ndarray], U: float, period: float, window_s: float, hop_s: float
):
    """The share of tau_err's energy above the corner: short-time (overall, per phase) and whole-period."""
    dt = float(runs[0].t[1] - runs[0].t[0])
    stft = [share_above_corner(r.tau_err, r.corner, dt, window_s, hop_s) for r in runs]
    energy = np.concatenate([s["energy"] for s in stft])
    share = np.concatenate([s["share"] for s in stft])
    centre = np.concatenate([lab[s["index"]] for s, lab in zip(stft, labels, strict=True)])
    per_phase = {}
    for i, name in enumerate(PHASES):
        m = centre == i
        per_phase[name] = float(np.sum(share[m] * energy[m]) / np.sum(energy[m])) if m.any() else None
    corner = np.concatenate([r.corner for r in runs])
    corners = {"highest": float(corner.max()), "mean": float(corner.mean()), "lowest (U)": float(U)}
    periodic = {
        name: float(np.mean([periodic_share_above(r.tau_err, dt, period, wc) for r in runs]))
        for name, wc in corners.items()
    }
    summary = {
        "share_above_corner": float(np.sum(share * energy) / energy.sum()),
        "share_above_corner_median_window": float(np.median(share)),
        "share_above_corner_by_phase": per_phase,
        "corners_rad_s": corners,
        "periodic_share_above": periodic,
        "band_pass_energy": float(
            sum(np.sum(r.bdob**2) for r in runs) / sum(np.sum(r.tau_err**2) for r in runs)
        ),
    }
    return summary, stft


def where_it_stays(
    plants: list[int],
    cycles: int = 3,
    slow_share: float = 0.2,
    rest_rad_s: float = 0.01,
    rest_hold_s: float = 0.2,
    window_s: float = 2.0,
    hop_s: float = 0.05,
    n_boot: int = 2000,
    seed: int = 0,
) -> dict:
    """Where along the cycle BdDOB's output energy lies with model error alone (``paper``, exact sensors,
    the robots and episode seeds of `by_cause`).

    - ``check``: tau_err with the exact model (N m RMS, should be ~0), and the largest relative RMS of
      ROB + LPF_{K_R} tau_err on the ``paper`` runs (ROB = -K_R/(s + K_R) tau_err with exact sensors).
    - ``phases``: rest (w_max < ``rest_rad_s`` for ``rest_hold_s`` or longer), start/reversal (w_max below
      ``slow_share`` of the run's peak w_max), cruise: share of time, of BdDOB's and of tau_err's energy, the
      band's pass RMS(BdDOB) / RMS(tau_err) and the mean corner (rad/s) within each phase.
    - ``by_time``: BdDOB's energy by time since the last start or reversal of a move (0.1 s bins).
    - ``premise``: the share of tau_err's energy above BdDOB's corner w_c(t) = 2(n - 1) w_max(t) + U
      (`share_above_corner`, Hann windows of ``window_s`` every ``hop_s``), energy-weighted over windows and
      by the phase of the window's centre; the same by whole-period spectra above the cycle's highest, mean
      and lowest corner (`periodic_share_above`); and what the band passes, energy(BdDOB) / energy(tau_err).
    - ``causes``: each component of the ``paper`` preset alone (`CAUSES`) and the preset without it: BdDOB
      and ROB RMS, `rms_removed` (bootstrap over robots, ``n_boot`` resamples, generator seeded with
      ``seed``), BdDOB's energy share in start/reversal, the component's tau_err share above the corner;
      ranked by BdDOB RMS alone.
    - ``trace``: one cycle of the robot with the largest BdDOB RMS on its worst joint (for `plot`)."""
    plants = _plants(plants)
    if not isinstance(cycles, int) or cycles < 2:
        raise ValueError(
            f"cycles must be an integer >= 2 (a whole cycle after the first {SKIP_S} s), got {cycles!r}"
        )
    if not (0 < slow_share < 1) or not (rest_rad_s >= 0) or not (rest_hold_s > 0):
        raise ValueError("slow_share must lie in (0, 1), rest_rad_s be >= 0 and rest_hold_s > 0")
    bench = _Bench(cycles)
    ideal = sensors_mod.resolve("ideal")
    paper = model_error_mod.preset("paper")
    V, U = detectors.make("bdob", bench.robot, nominal=bench.nominal).corner_law()
    runs = [bench.run(paper, ideal, p, with_tau_err=True) for p in plants]
    dt = float(runs[0].t[1] - runs[0].t[0])
    exact = bench.run("exact", ideal, plants[0], with_tau_err=True)
    gain = float(np.min(detectors.make("rob", bench.robot, nominal=bench.nominal).filter.gain))
    a = math.exp(-gain * dt)  # ROB's zero-order-hold low-pass, y_k = a y_{k-1} + (1 - a) u_k
    mismatch = []
    for r in runs:
        lowpassed = lfilter([1 - a], [1, -a], r.tau_err, axis=0, zi=a * -r.rob[:1])[0]
        mismatch.append(rms(r.rob + lowpassed) / rms(r.rob))
    check = {
        "tau_err_exact_model_rms_nm": rms(exact.tau_err),
        "tau_err_paper_rms_nm": rms(np.concatenate([r.tau_err for r in runs])),
        "rob_vs_lowpassed_tau_err": float(max(mismatch)),
    }
    labels = [_phases(r, slow_share, rest_rad_s, rest_hold_s) for r in runs]
    lab = np.concatenate(labels)
    cat = {k: np.concatenate([getattr(r, k) for r in runs]) for k in ("bdob", "tau_err", "corner")}
    phases = []
    for i, name in enumerate(PHASES):
        m = lab == i
        row = {"phase": name, "time_share": float(m.mean())}
        for key in ("bdob", "tau_err"):
            row[f"{key}_energy_share"] = float(np.sum(cat[key][m] ** 2) / np.sum(cat[key] ** 2))
        row["band_pass"] = rms(cat["bdob"][m]) / rms(cat["tau_err"][m]) if m.any() else None
        row["corner_rad_s_mean"] = float(cat["corner"][m].mean()) if m.any() else None
        phases.append(row)
    starts = np.concatenate([[0.0], np.cumsum(bench.task.durations)])
    since = np.concatenate([_since_start(r.t, starts, bench.period) for r in runs])
    edges = np.arange(0.0, max(bench.task.durations) + 1e-9, 0.1)
    e_b = np.sum(cat["bdob"] ** 2, axis=1)
    premise, stft = _premise(runs, labels, U, bench.period, window_s, hop_s)
    premise.update(window_s=window_s, hop_s=hop_s, resolution_rad_s=2 * 2 * math.pi / window_s, V=V, U=U)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(plants), (n_boot, len(plants)))
    e_full = float(np.sum(cat["bdob"] ** 2))
    causes = []
    for name, fields in CAUSES.items():
        if all(getattr(paper, f) == 0 for f in fields):
            continue
        alone = [bench.run(_only(paper, fields), ideal, p, with_tau_err=True) for p in plants]
        without = [bench.run(_without(paper, fields), ideal, p) for p in plants]
        slow = np.concatenate([_phases(r, slow_share, rest_rad_s, rest_hold_s) == 1 for r in alone])
        rows = np.concatenate([np.sum(r.bdob**2, axis=1) for r in alone])
        lab_alone = [_phases(r, slow_share, rest_rad_s, rest_hold_s) for r in alone]
        p_alone, _ = _premise(alone, lab_alone, U, bench.period, window_s, hop_s)
        causes.append(
            {
                "cause": name,
                "alone": _public(_summary(alone, idx)),
                "without": _public(_summary(without, idx)),
                "bdob_energy_share_of_full": float(rows.sum()) / e_full,
                "bdob_energy_share_start_reversal": float(rows[slow].sum() / rows.sum()),
                "tau_err_rms_nm": rms(np.concatenate([r.tau_err for r in alone])),
                "tau_err_share_above_corner": p_alone["share_above_corner"],
                "tau_err_periodic_share_above_U": p_alone["periodic_share_above"]["lowest (U)"],
                "band_pass_energy": p_alone["band_pass_energy"],
            }
        )
    causes.sort(key=lambda c: -c["alone"]["bdob_rms_nm"])
    return {
        **_header(plants, cycles, bench),
        "slow_share": slow_share,
        "rest_rad_s": rest_rad_s,
        "rest_hold_s": rest_hold_s,
        "bootstrap": f"{n_boot} resamples of the {len(plants)} physical robots, seed {seed}",
        "check": check,
        "full": _public(_summary(runs, idx)),
        "phases": phases,
        "by_time": {
            "edges_s": edges.tolist(),
            "bdob_energy_share": (np.histogram(since, edges, weights=e_b)[0] / e_b.sum()).tolist(),
            "time_share": (np.histogram(since, edges)[0] / len(since)).tolist(),
        },
        "premise": premise,
        "causes": causes,
        "trace": _trace(runs, stft, bench.period, window_s),
    }


def _since_start(t: np.ndarray, starts: np.ndarray, period: float) -> np.ndarray:
    """Time since the last start or reversal of a move, s (the cycle's moves begin at ``starts``)."""
    phase = np.mod(t, period)
    k = np.searchsorted(starts, phase, side="right") - 1
    return phase - starts[k]


def _trace(runs: list[_Run], stft: list[dict], period: float, window_s: float, every: int = 4) -> dict:
    """One whole cycle (the latest whose short-time windows lie inside the run, else the last) of the robot
    with the largest BdDOB RMS, on its joint with the most BdDOB energy, every ``every``-th sample."""
    worst = int(np.argmax([rms(r.bdob) for r in runs]))
    r, s = runs[worst], stft[worst]
    j = int(np.argmax(np.sum(r.bdob**2, axis=0)))
    half = window_s / 2
    k = math.floor((r.t[-1] - half) / period) - 1
    t0 = k * period if k * period >= r.t[0] + half else r.t[-1] - period
    m = (r.t >= t0 - 1e-9) & (r.t <= t0 + period + 1e-9)
    sel = np.flatnonzero(m)[::every]
    centre = r.t[s["index"]]
    ms = (centre >= t0) & (centre <= t0 + period)
    return {
        "robot_index": worst,
        "joint": j + 1,
        "t0": float(t0),
        "t": r.t[sel].tolist(),
        "w_max": np.abs(r.dq[sel]).max(axis=1).tolist(),
        "corner": r.corner[sel].tolist(),
        "minus_tau_err": (-r.tau_err[sel, j]).tolist(),
        "rob": r.rob[sel, j].tolist(),
        "bdob": r.bdob[sel, j].tolist(),
        "stft_t": centre[ms].tolist(),
        "stft_share": s["share"][ms].tolist(),
    }
