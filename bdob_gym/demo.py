"""A short demonstration: the paper's simulation case with a contact, and what the arm's signals show.

`planar2` holds its home pose carrying a 5 kg payload its model does not contain (model error
``paper_sim``); at 1.005 s a contact pushes link 1 at a random point with a 10 ms half-sine force. The
demo prints the true contact, the true external joint torque, and the model error a naive detector sees
(measured torque minus nominal inverse dynamics) before and during the contact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bdob_gym.simulation import ArmSimulation

CONTACT_ONSET_S = 1.005  # the paper's collision time (section 4.1)


@dataclass(frozen=True)
class DemoResult:
    contact_point_m: np.ndarray
    peak_force_n: float
    peak_tau_ext_nm: np.ndarray
    model_error_nm: np.ndarray
    naive_signal_peak_nm: np.ndarray
    steps: int


def run_demo(
    *, seed: int = 0, duration_s: float = 1.5, force_n: float = 40.0, pulse_s: float = 0.01
) -> DemoResult:
    """Run the demo episode and return what happened (SI units)."""
    sim = ArmSimulation("planar2", model_error="paper_sim", sensors="ideal", horizon_s=duration_s)
    sample = sim.reset(seed=seed)
    rng = np.random.default_rng(seed)
    plant = sim.plant
    link1 = plant.model.body("link1").id
    along = rng.uniform(0.1, 0.5)  # m from joint 1, on link 1
    steps = round(duration_s / sim.control_dt)
    naive = np.zeros((steps, sim.robot.dof))
    tau_ext_peak = np.zeros(sim.robot.dof)
    peak_force = 0.0
    point = np.zeros(3)
    for k in range(steps):
        t = sample.signals.t
        phase = (t - CONTACT_ONSET_S) / pulse_s
        if 0.0 <= phase <= 1.0:
            x_axis = plant.data.xmat[link1].reshape(3, 3)[:, 0]
            point = plant.data.xpos[link1] + along * x_axis
            normal = np.cross([0.0, 1.0, 0.0], x_axis)  # perpendicular to the link, in the arm's plane
            force = -force_n * np.sin(np.pi * phase) * normal
            plant.apply_force(link1, point, force)
            peak_force = max(peak_force, float(np.linalg.norm(force)))
        else:
            plant.clear_forces()
        sample = sim.step()
        s, terms = sample.signals, sample.terms
        naive[k] = s.tau - (terms.G + terms.Cdq + terms.friction)
        tau_ext_peak = np.maximum(tau_ext_peak, np.abs(sample.truth.tau_ext))
    before = naive[: round(CONTACT_ONSET_S / sim.control_dt) - 1]
    return DemoResult(
        contact_point_m=point,
        peak_force_n=peak_force,
        peak_tau_ext_nm=tau_ext_peak,
        model_error_nm=np.abs(before[-100:]).mean(axis=0),
        naive_signal_peak_nm=np.abs(naive).max(axis=0),
        steps=steps,
    )


def main(seed: int = 0) -> None:
    r = run_demo(seed=seed)
    np.set_printoptions(precision=3, suppress=True)
    print("bdob-gym demo: planar2 holds home with an unmodelled 5 kg payload (model error 'paper_sim')")
    print(
        f"  contact on link 1 at t = {CONTACT_ONSET_S} s, point {r.contact_point_m} m, "
        f"peak {r.peak_force_n:.1f} N"
    )
    print(f"  true external joint torque, peak |tau_ext|     : {r.peak_tau_ext_nm} N m")
    print(f"  naive detector (tau - nominal model) at rest   : {r.model_error_nm} N m   <- the model error")
    print(f"  naive detector, peak over the episode          : {r.naive_signal_peak_nm} N m")
    print("  The unmodelled payload alone looks like a collision to the naive detector:")
    print("  that is the problem the band-designed disturbance observer solves.")
