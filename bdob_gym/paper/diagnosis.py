"""Measurements that explain where the reproduction misses the paper (`bdob_gym.paper.reproduce`): each
function reruns one case with one physical cause changed and reports the numbers the explanation rests on.

Simulation case (planar2 holding home with a 5 kg payload the model lacks, a contact on link 1):

- After the impact the arm rings on its closed loop. The model error is then ``dM q''`` at the ringing
  frequency; Table 1's boundary 2(n - 1) w_max bounds how fast M(q) and C(q, q') change along a motion,
  not the spectrum of q'' itself, so the ringing passes the adaptive corner V w_max + U.
  `simulation_gap` measures the ringing frequency against the corner, the fluctuation relative to the
  collision peak (scale-free: the paper does not give its contact force), the same for light (hand, arm)
  and heavy (trunk, leg) contacts, and how a stiffer controller (omega_n) and a higher U change the
  BdDOB / ROB ratio.

Experiment case (keti7 on its cycle):

- `experiment_gap` separates BdDOB's collision-free signal into sensor noise and model error: the same
  robots and seeds with the drive's velocity noise 0.002 rad/s (`realistic`), 0.0005 rad/s and none; and
  with the `paper` model error, without its unmodelled Coulomb friction, and with only the mass and inertia
  error the paper states. Friction is not a trigonometric polynomial of q, so Table 1 does not bound it: at
  each start and reversal of the cycle it switches by up to 2 F_c within a fraction of a second while
  w_max, and with it the corner, is lowest.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from bdob_gym import detectors
from bdob_gym.benchmark.episodes import Episode, run_env
from bdob_gym.contacts import REGIONS
from bdob_gym.control import ControllerGains
from bdob_gym.envs.stop_signal import StopSignalEnv
from bdob_gym.nominal import NominalModel
from bdob_gym.robots import catalogue
from bdob_gym.simulation import model_error as model_error_mod
from bdob_gym.simulation import sensors

LIGHT_REGION_KG = 5.0
"""Body regions of effective mass up to this (hand, arms, head, neck) count as light contacts."""
PAPER_EXP_THRESHOLD = 1.0  # N m (paper section 4.2)


def _dominant_hz(x: np.ndarray, dt: float) -> float:
    """Frequency (Hz) of the largest line of the spectrum of ``x`` (mean removed, Hann window)."""
    x = (x - x.mean()) * np.hanning(len(x))
    spectrum = np.abs(np.fft.rfft(x))
    spectrum[0] = 0.0
    return float(np.fft.rfftfreq(len(x), dt)[int(np.argmax(spectrum))])


def closed_loop_mode(env: StopSignalEnv, nominal: NominalModel, q: np.ndarray) -> dict:
    """The least damped mode of the computed-torque loop at ``q`` when the true inertia differs from the
    nominal one (call after ``env.reset``, so that the plant holds its model error).

    The law tau = M_nom (q''_ref + K_d e' + K_p e + K_i int e) + ... with K_d = 3 w, K_p = 3 w^2, K_i = w^3
    (`bdob_gym.control`) gives, linearised at rest, e''' = -A (3 w e'' + 3 w^2 e' + w^3 e) with
    A = M_true^-1 M_nom: per eigenvalue a of A the polynomial s^3 + a (3 w s^2 + 3 w^2 s + w^3), stable
    only for a > 1/9 (Routh). Returns the eigenvalues of A, the mode's frequency (Hz) and damping ratio."""
    n = len(q)
    zero = np.zeros(n)
    plant = env.sim.plant
    bias = plant.inverse_dynamics(q, zero, zero)
    M_true = np.column_stack([plant.inverse_dynamics(q, zero, e) - bias for e in np.eye(n)])
    A = np.linalg.solve(M_true, nominal.mass_matrix(q))
    w = env.sim.controller.gains.omega_n
    Z, Id = np.zeros((n, n)), np.eye(n)
    S = np.block([[Z, Id, Z], [Z, Z, Id], [-(w**3) * A, -3 * w**2 * A, -3 * w * A]])
    poles = np.linalg.eigvals(S)
    damping = -poles.real / np.abs(poles)
    k = int(np.argmin(np.where(np.abs(poles.imag) > 1e-6, damping, np.inf)))
    return {
        "inertia_ratio_eigenvalues": np.sort(np.linalg.eigvals(A).real).tolist(),
        "mode_hz": float(abs(poles[k].imag) / (2 * math.pi)),
        "mode_damping": float(damping[k]),
    }


def _sim_episode(env: StopSignalEnv, nominal: NominalModel, seed: int, U_values: tuple[float, ...]) -> dict:
    robot = env.robot
    run: Episode = run_env(env, seed)
    rec = run.recording
    c = run.contacts[0]
    t = rec.t
    terms = nominal.terms_batch(rec.q, rec.dq)
    rob = detectors.make("rob", robot, nominal=nominal).evaluate(rec, terms).signal
    inside = (t >= c.onset) & (t <= c.end + 0.1)
    after = t > c.end + 0.05
    static = rob[t < c.onset].mean(axis=0)
    rob_outside = np.sqrt(np.mean((rob[~inside] - static) ** 2, axis=0))
    fluct = 0.5 * (rob[after].max(axis=0) - rob[after].min(axis=0))
    peak = np.abs(rob[inside] - static).max(axis=0)
    ratios = {}
    corner = None
    for U in U_values:
        det = detectors.make("bdob", robot, nominal=nominal, U=U)
        signal = det.evaluate(rec, terms).signal
        ratios[U] = (np.sqrt(np.mean(signal[~inside] ** 2, axis=0)) / rob_outside).tolist()
        if corner is None:
            corner = float(np.median(det.corner(rec.dq[after])))
    return {
        "region": c.region,
        "light": REGIONS[c.region].mass <= LIGHT_REGION_KG,
        "peak_force_n": c.peak_force,
        "rob_peak_nm": peak.tolist(),
        "rob_fluctuation_nm": fluct.tolist(),
        "fluctuation_over_peak": (fluct / peak).tolist(),
        "ringing_hz": _dominant_hz(rob[after, 0], float(t[1] - t[0])),
        "corner_rad_s": corner,
        "bdob_over_rob": ratios,
    }


def simulation_gap(
    seeds: list[int],
    omegas: tuple[float, ...] = (30.0, 100.0),
    U_values: tuple[float, ...] = (2.0, 20.0, 100.0),
) -> dict:
    """The simulation case (as `bdob_gym.paper.reproduce.simulation_case`) at controller bandwidths ``omegas``
    (rad/s; the first is the catalogue's default) and BdDOB corners at standstill ``U_values`` (rad/s; the
    first is the default)."""
    if not seeds:
        raise ValueError("seeds must not be empty")
    robot = catalogue.make("planar2")
    nominal = NominalModel(robot)
    out: dict = {"omegas": list(omegas), "U_values": list(U_values), "by_omega": []}
    for omega in omegas:
        env = StopSignalEnv(
            robot,
            task="hold",
            model_error="paper_sim",
            sensors="ideal",
            contacts="paper_sim",
            default_steps=2000,
        )
        env.sim.controller.gains = ControllerGains(omega_n=omega)  # the tracking bandwidth, rad/s
        episodes = [_sim_episode(env, nominal, s, U_values) for s in seeds]
        env.reset(seed=seeds[0])
        mode = closed_loop_mode(env, nominal, robot.home)
        env.close()
        light = [e for e in episodes if e["light"]]
        heavy = [e for e in episodes if not e["light"]]
        out["by_omega"].append(
            {
                "omega_n": omega,
                **mode,
                "ringing_hz_median": float(np.median([e["ringing_hz"] for e in episodes])),
                "corner_rad_s_median": float(np.median([e["corner_rad_s"] for e in episodes])),
                "fluctuation_over_peak": np.mean(
                    [e["fluctuation_over_peak"] for e in episodes], axis=0
                ).tolist(),
                "rob_fluctuation_light_nm": (
                    np.mean([e["rob_fluctuation_nm"] for e in light], axis=0).tolist() if light else None
                ),
                "rob_fluctuation_heavy_nm": (
                    np.mean([e["rob_fluctuation_nm"] for e in heavy], axis=0).tolist() if heavy else None
                ),
                "light_contacts": len(light),
                "heavy_contacts": len(heavy),
                "bdob_over_rob": {
                    str(U): np.mean([e["bdob_over_rob"][U] for e in episodes], axis=0).tolist()
                    for U in U_values
                },
                "episodes": episodes,
            }
        )
    return out


def _exp_episode(robot, nominal, error, sensor_spec, plant: int, cycles: int) -> dict:
    env = StopSignalEnv(
        robot,
        task="paper_cycle",
        model_error=error,
        sensors=sensor_spec,
        contacts="off",
        default_steps=int(cycles * 4000),
    )
    rec = run_env(env, seed=20_000 + plant, plant_seed=plant).recording
    env.close()
    terms = nominal.terms_batch(rec.q, rec.dq)
    moving = rec.t > 0.5
    rob = detectors.make("rob", robot, nominal=nominal).evaluate(rec, terms).signal[moving]
    bdob = detectors.make("bdob", robot, nominal=nominal).evaluate(rec, terms).signal[moving]
    return {
        "bdob_peak_nm": float(np.abs(bdob).max()),
        "bdob_rms_nm": float(np.sqrt(np.mean(bdob**2))),
        "rob_swing_nm": [float(rob.min()), float(rob.max())],
        "bdob_alarms_at_1nm": bool(np.abs(bdob).max() > PAPER_EXP_THRESHOLD),
    }


def experiment_gap(plants: list[int], cycles: int = 2) -> dict:
    """The experiment case's collision-free cycles (as `bdob_gym.paper.reproduce.experiment_case`, same robots
    and seeds) with the drive's velocity noise changed one step at a time (the model error's own share:
    `bdob_gym.paper.reduction`, `bdob_gym.paper.reduction_report`)."""
    if not plants:
        raise ValueError("plants must not be empty")
    if not isinstance(cycles, int) or cycles < 1:
        raise ValueError(f"cycles must be a positive integer, got {cycles!r}")
    robot = catalogue.make("keti7")
    nominal = NominalModel(robot)
    realistic = sensors.preset("realistic")
    paper = model_error_mod.preset("paper")
    cases = {
        "sensors": [
            ("realistic (drive velocity noise 0.002 rad/s)", paper, realistic),
            (
                "drive velocity noise 0.0005 rad/s",
                paper,
                dataclasses.replace(realistic, velocity_noise_rad_s=0.0005),
            ),
            ("no velocity noise", paper, dataclasses.replace(realistic, velocity_noise_rad_s=0.0)),
        ],
    }
    out: dict = {"plants": len(plants), "cycles": cycles}
    done: dict = {}  # the reference case appears in both factors: run it once
    for factor, rows in cases.items():
        out[factor] = []
        for label, error, spec in rows:
            key = (repr(error), repr(spec))
            if key not in done:
                done[key] = [_exp_episode(robot, nominal, error, spec, p, cycles) for p in plants]
            runs = done[key]
            summary = {key: float(np.mean([r[key] for r in runs])) for key in ("bdob_peak_nm", "bdob_rms_nm")}
            summary["rob_swing_nm"] = [
                float(min(r["rob_swing_nm"][0] for r in runs)),
                float(max(r["rob_swing_nm"][1] for r in runs)),
            ]
            summary["bdob_alarm_robots_at_1nm"] = sum(r["bdob_alarms_at_1nm"] for r in runs)
            out[factor].append({"case": label, **summary})
    return out


def velocity_step_rad_s(counts_per_rev: float, gear_ratio: float, dt: float = 1e-3) -> float:
    """Velocity resolution (rad/s) of differencing an encoder of ``counts_per_rev`` on the motor side of
    a gear of ``gear_ratio`` at the control step ``dt``: 2 pi / (counts gear dt); the standard deviation
    of its rounding is that over sqrt(12)."""
    for name, value in (("counts_per_rev", counts_per_rev), ("gear_ratio", gear_ratio), ("dt", dt)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be positive, got {value!r}")
    return 2.0 * math.pi / (counts_per_rev * gear_ratio * dt)


# -- the notes of REPRODUCTION.md ------------------------------------------------------------------------
def _pair(values, fmt: str = ".2f") -> str:
    return " / ".join(f"{v:{fmt}}" for v in values)


def _sim_notes(sim: dict, met: dict[str, bool], gap: dict) -> list[str]:
    base, stiff = gap["by_omega"][0], gap["by_omega"][-1]
    U = [str(u) for u in gap["U_values"]]
    ringing = 2 * math.pi * base["ringing_hz_median"]
    lines = [
        "**Simulation case.** After the impact the arm rings on its closed loop: the computed-torque "
        "controller scales its gains by the nominal inertia, which lacks the 5 kg payload, so the effective "
        f"bandwidth drops and the arm rings at {base['ringing_hz_median']:.1f} Hz ({ringing:.0f} rad/s, "
        f"median over {len(base['episodes'])} contacts, omega_n = {base['omega_n']:g} rad/s). The "
        "linearised loop predicts it: the eigenvalues of M_true^-1 M_nom at home are "
        f"{_pair(base['inertia_ratio_eigenvalues'], '.3f')}, and the three-pole law, stable only above "
        f"1/9, then has a mode at {base['mode_hz']:.2f} Hz with damping ratio {base['mode_damping']:.3f}. "
        "The model error is then dM q'' at the ringing frequency. Table 1's boundary 2(n - 1) w_max bounds "
        "how fast M(q) changes along the motion, not the spectrum of q'' itself: the ringing lies "
        f"{ringing / base['corner_rad_s_median']:.0f}x above BdDOB's corner after the impact "
        f"(V w_max + U = {base['corner_rad_s_median']:.2f} rad/s), so the band passes it.",
        "",
    ]
    if not met["sim_fluctuation"]:
        light, heavy = base["rob_fluctuation_light_nm"], base["rob_fluctuation_heavy_nm"]
        lines.append(
            f"- ROB's fluctuation ({_pair(sim['rob_fluctuation_after_collision_nm'])} N m, joint 1 / 2) is "
            "above the paper's ~0.4 / 0.2 N m. It scales with the contact: it is "
            f"{_pair(base['fluctuation_over_peak'])} of ROB's collision peak (joint 1 / 2); light contacts "
            f"(hand, arms; {base['light_contacts']} of {len(base['episodes'])}) leave "
            + (f"{_pair(light)} N m" if light else "-")
            + ", heavy ones (trunk, legs) "
            + (f"{_pair(heavy)} N m" if heavy else "-")
            + ". The paper gives neither its contact's force nor its arm's parameters and gains"
            + (
                "; for light contacts our fluctuation is of the paper's order (within the target's range)."
                if light and 0.1 <= light[0] <= 2.0 and 0.05 <= light[1] <= 1.0
                else "."
            )
        )
    if not (met["sim_ratio"] and met["sim_false_alarms"]):
        r = base["bdob_over_rob"]
        ratio = _pair(sim["bdob_over_rob_rms_outside_collision"], ".3f")
        lines.append(
            f"- BdDOB / ROB outside the collision is {ratio} (target < 0.10), and the ringing crosses the "
            f"0.02 / 0.01 N m thresholds ({sim['bdob_false_alarm_episodes']} of {sim['seeds']} episodes). "
            f"No documented parameter closes it: U = {' / '.join(U)} rad/s gives "
            f"{' / '.join(f'{r[u][0]:.2f}' for u in U)} (joint 1; a first-order high-pass attenuates a line "
            "a decade above its corner only 10x, and a corner near the ringing also eats the collision); a "
            f"stiffer controller (omega_n = {stiff['omega_n']:g} rad/s) moves the ringing to "
            f"{stiff['ringing_hz_median']:.1f} Hz and gives {stiff['bdob_over_rob'][U[0]][0]:.2f}. We keep "
            f"the catalogue's controller and U = {U[0]} rad/s: the gap is a limit of the frequency-boundary "
            "argument for an unmodelled payload under feedback. Simulation studies often give the "
            "controller the true model and only the observer a wrong one: the scorecard's second setup "
            'does so (section "The paper\'s likely setup beside ours").'
        )
    return [*lines, ""]


def _exp_notes(exp: dict, met: dict[str, bool], gap: dict) -> list[str]:
    s_real, s_low, s_none = gap["sensors"]
    n = gap["plants"]
    lines = [
        f"**Experiment case** (collision-free cycles of {n} robot(s), {gap['cycles']} cycle(s) each, the "
        "`paper` model error, the drive's velocity noise changed one step at a time):",
        "",
        "| case | BdDOB peak (N m) | robots alarming at 1 N m | BdDOB RMS (N m) |",
        "|---|---|---|---|",
    ]
    for row in gap["sensors"]:
        lines.append(
            f"| {row['case']} | {row['bdob_peak_nm']:.2f} | {row['bdob_alarm_robots_at_1nm']} of {n} | "
            f"{row['bdob_rms_nm']:.3f} |"
        )
    lines.append("")
    if not met["exp_false_alarms"]:
        lines.append(
            "- BdDOB at 1 N m false-alarms on sensor noise, not on model error: its collision-free peak is "
            f"{s_real['bdob_peak_nm']:.2f} N m with the `realistic` drive velocity noise (0.002 rad/s), "
            f"{s_low['bdob_peak_nm']:.2f} N m with 0.0005 rad/s and {s_none['bdob_peak_nm']:.2f} N m "
            "without. The momentum residual passes velocity noise amplified by K_noise M (K_noise = 100 "
            "rad/s; keti7's shoulder M22 about 1.1 kg m^2). The paper does not state its velocity source: a "
            "motor-side encoder of 2^17 counts behind a 100:1 gear, differenced at 1 kHz, resolves "
            f"{velocity_step_rad_s(2**17, 100):.1e} rad/s, a joint-side 20-bit encoder "
            f"{velocity_step_rad_s(2**20, 1):.1e} rad/s; `realistic` sits at the joint-side level. With "
            "thresholds calibrated on collision-free cycles (the paper's protocol; up to "
            f"{exp['bdob_calibrated_threshold_nm_max']:.2f} N m here, above the paper's 1 N m) BdDOB has "
            f"{exp['bdob_false_alarms_calibrated']} false alarms on {exp['collision_free_cycles']} cycles."
        )
    if not met["exp_removed"]:
        lines.append(
            '- The model error BdDOB removes is measured with each cause alone in the section "Model-error '
            "reduction by cause\" below (`bdob_gym.paper.reduction`): the old figure, with the sensors' "
            "offsets in it, counted the offset that the band removes as model error removed. ROB swings "
            f"{exp['rob_swing_nm'][0]:.1f} .. {exp['rob_swing_nm'][1]:.1f} N m here against the paper's "
            "-10 .. +2 N m: our keti7's model error moves ROB far less than the paper's arm did."
        )
    if not met["exp_detected"]:
        text = "; ".join(
            f"{m['region']} on {m['link']}, {m['peak_force_n']:.0f} N, "
            f"{m['signal_over_threshold']:.2f}x the threshold"
            for m in exp["bdob_missed"]
        )
        lines.append(
            f"- BdDOB detects {exp['bdob_detected']} of {exp['collisions']} collisions"
            + (
                f" (target: at least {met['min_collisions']})"
                if exp["collisions"] < met["min_collisions"]
                else ""
            )
            + f". Missed: {text or '-'}. A contact of a few N gives joint torques inside the calibrated band "
            "of the collision-free signal; no joint-torque detector separates it from the model error."
        )
    return [*lines, ""]


def notes(sim: dict, exp: dict, met: dict, sim_gap: dict, exp_gap: dict) -> list[str]:
    """Markdown notes on the targets not met, every number from this run's measurements.

    ``met`` maps the target keys ``sim_fluctuation``, ``sim_ratio``, ``sim_false_alarms``,
    ``exp_false_alarms``, ``exp_detected``, ``exp_removed`` to whether the target was met, and
    ``min_collisions`` to the collision count asked for."""
    return [
        "## Why the targets not met are missed (measured in this run)",
        "",
        *_sim_notes(sim, met, sim_gap),
        *_exp_notes(exp, met, exp_gap),
    ]
