"""Print the foundation's figures: dynamics agreement, tracking error, stop time, step cost.

python scripts/measure_foundation.py
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from bdob_gym import robots
from bdob_gym.control import PointToPoint
from bdob_gym.friction import coulomb_friction
from bdob_gym.nominal import NominalModel
from bdob_gym.robots.scene import build_scene
from bdob_gym.simulation import ArmSimulation
from bdob_gym.simulation.model_error import preset
from bdob_gym.simulation.mujoco_versions import full_inertia
from bdob_gym.simulation.plant import Plant

PAPER_CYCLE = PointToPoint(
    np.deg2rad([[0, 0, 0, 0, 0, 0, 0], [0, -30, -30, 30, -30, -30, 30]]), (2.0, 2.0), cycle=True
)


def dynamics_agreement(name: str, states: int = 100) -> tuple[float, float, float]:
    robot = robots.make(name)
    plant = Plant(build_scene(robot))
    plant.set_model_error(preset("exact").sample(plant.scene, np.random.default_rng(0)))
    nominal = NominalModel(robot)
    model, data, dofs = plant.model, plant.data, plant.scene.dof_adr
    rng = np.random.default_rng(1)
    full = np.zeros((model.nv, model.nv))
    worst = np.zeros(3)
    for _ in range(states):
        q = robot.q_min + (robot.q_max - robot.q_min) * rng.uniform(0.05, 0.95, robot.dof)
        dq, ddq = rng.uniform(-2, 2, robot.dof), rng.uniform(-5, 5, robot.dof)
        plant.reset(q, dq)
        data.qacc[:] = 0.0
        data.qacc[dofs] = ddq
        mujoco.mj_inverse(model, data)
        tau = data.qfrc_inverse[dofs] + coulomb_friction(plant.coulomb, dq)
        full_inertia(model, data, full)
        terms = nominal.terms(q, dq)
        plant.reset(q)
        data.qacc[:] = 0.0
        mujoco.mj_inverse(model, data)
        worst = np.maximum(
            worst,
            [
                np.max(np.abs(nominal.inverse_dynamics(q, dq, ddq) - tau)),
                np.max(np.abs(terms.M - full[np.ix_(dofs, dofs)])),
                np.max(np.abs(terms.G - data.qfrc_inverse[dofs])),
            ],
        )
    return tuple(worst)


def tracking(seed: int = 0) -> float:
    sim = ArmSimulation("keti7", model_error="paper", sensors="realistic", trajectory=PAPER_CYCLE)
    sim.reset(seed=seed)
    worst = 0.0
    for _ in range(8000):
        s = sim.step()
        worst = max(worst, float(np.max(np.abs(PAPER_CYCLE.sample(s.signals.t)[0] - s.truth.q))))
    return float(np.rad2deg(worst))


def stop_time(stop_time_s: float, seed: int = 1, threshold: float = 0.02) -> float:
    sim = ArmSimulation(
        "keti7", model_error="paper", sensors="realistic", trajectory=PAPER_CYCLE, stop_time_s=stop_time_s
    )
    sim.reset(seed=seed)
    for _ in range(1000):
        sim.step()
    t0 = sim.step(stop=True).signals.t
    last_fast = 0.0
    while sim.time < t0 + stop_time_s + 0.3:
        s = sim.step()
        if np.max(np.abs(s.truth.dq)) > threshold:
            last_fast = s.signals.t - t0
    return last_fast + sim.control_dt


def step_cost(name: str = "panda", steps: int = 2000) -> tuple[float, float]:
    sim = ArmSimulation(name, model_error="paper", sensors="realistic")
    sim.reset(seed=0)
    t = time.perf_counter()
    for _ in range(steps):
        sim.step()
    per_control = (time.perf_counter() - t) / steps
    model = sim.plant.model
    data = mujoco.MjData(model)
    t = time.perf_counter()
    for _ in range(steps * sim.n_substeps):
        mujoco.mj_step(model, data)
    raw = (time.perf_counter() - t) / steps
    return per_control * 1e6, raw * 1e6


def main() -> None:
    print("Pinocchio vs MuJoCo, exact model, 100 random states (max abs difference):")
    for name in robots.names():
        id_err, m_err, g_err = dynamics_agreement(name)
        print(f"  {name:8s} inverse dynamics {id_err:.1e} N m   M {m_err:.1e} kg m^2   G {g_err:.1e} N m")
    print(
        f"keti7 paper cycle, 'paper' model error, realistic sensors: max tracking error {tracking():.3f} deg"
    )
    for T in (0.1, 0.2, 0.3):
        print(
            f"stop reaction from 0.49 rad/s, set time {T:.1f} s: below 0.02 rad/s after {stop_time(T):.3f} s"
        )
    ours, raw = step_cost()
    print(
        f"panda control step (10 physics substeps, sensors, nominal terms, controller): {ours:.0f} us; "
        f"10 raw mj_step: {raw:.0f} us; ratio {ours / raw:.2f}"
    )


if __name__ == "__main__":
    main()
