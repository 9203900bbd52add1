"""The frequency boundary of manipulator dynamics (Jung et al. 2014, section 3, Table 1).

Every entry of M(q) and C(q, q') of a serial chain is a sum of products of sines and cosines of the joint
angles. Along a motion with joint speeds bounded by w_max (eq. 17) each product oscillates at an integer
combination of the joint speeds, at most A w_max with A the number of trigonometric factors; for a
roll-pitch chain of n joints A = 2(n - 1). The model error tau_err = dM q'' + dC q' + dG (eq. 8) then lives
below ``frequency_boundary(n, w_max) = 2(n - 1) w_max``, whatever the (wrong) parameter values.

`boundary_check` measures it on any robot: it drives the true plant and the nominal model along
constant joint speeds (so q'' = 0 and the spectrum is a set of lines at the combinations of the speeds),
and returns the share of the energy of each error term that lies below the boundary.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from bdob_gym.nominal import NominalModel
from bdob_gym.robots import catalogue
from bdob_gym.robots.robot import Robot
from bdob_gym.robots.scene import build_scene
from bdob_gym.simulation.model_error import ModelErrorSpec, preset
from bdob_gym.simulation.mujoco_versions import full_inertia
from bdob_gym.simulation.plant import Plant


def frequency_boundary(n: int, w_max: float) -> float:
    """Table 1: the fastest component of the model error of an n-joint roll-pitch chain, 2(n - 1) w_max
    (rad/s, for w_max in rad/s)."""
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"n must be a positive integer number of joints, got {n!r}")
    if not (np.isfinite(w_max) and w_max >= 0):
        raise ValueError(f"w_max must be a non-negative speed in rad/s, got {w_max!r}")
    return 2.0 * (n - 1) * w_max


@dataclass(frozen=True)
class BoundaryReport:
    """Result of `boundary_check`.

    Attributes:
        n: number of joints.
        w_max: the largest joint speed of the motion, rad/s.
        boundary: 2(n - 1) w_max, rad/s.
        fraction_below: share of the (mean-free) energy below the boundary, per term:
            ``"M"`` (entries of dM), ``"C"`` (dC q'), ``"G"`` (dG), ``"tau_err"`` (their sum with q'' = 0).
        highest: frequency (rad/s) below which 99.9 % of each term's energy lies.
        frequency: the spectrum's frequency axis, rad/s.
        spectrum: energy spectrum of tau_err summed over joints (one-sided).
    """

    n: int
    w_max: float
    boundary: float
    fraction_below: dict[str, float]
    highest: dict[str, float]
    frequency: np.ndarray
    spectrum: np.ndarray


def _energy_spectrum(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided energy spectrum of the columns of ``x`` (mean removed, Hann window), summed over columns."""
    x = x.reshape(len(x), -1)
    x = (x - x.mean(axis=0)) * np.hanning(len(x))[:, None]
    power = np.sum(np.abs(np.fft.rfft(x, axis=0)) ** 2, axis=1)
    return 2 * np.pi * np.fft.rfftfreq(len(x), dt), power


def boundary_check(
    robot: Robot | str,
    *,
    model_error: ModelErrorSpec | str = "paper",
    w_max: float = 1.0,
    duration_s: float = 60.0,
    sample_dt: float = 5e-3,
    seed: int = 0,
) -> BoundaryReport:
    """Measure how much of the model error of ``robot`` lies below 2(n - 1) w_max.

    Joint speeds are drawn from ``seed``: magnitudes in [0.3, 1] w_max (the largest set to w_max exactly),
    random signs, so that their combinations do not coincide; the arm starts at its home pose and turns
    freely (joint limits are not enforced: this is a property of the dynamics terms, not a motion plan).
    """
    robot = catalogue.make(robot) if isinstance(robot, str) else robot
    spec = preset(model_error) if isinstance(model_error, str) else model_error
    if not (
        np.isfinite(duration_s) and duration_s > 0 and np.isfinite(sample_dt) and 0 < sample_dt < duration_s
    ):
        raise ValueError("duration_s and sample_dt must be positive with sample_dt < duration_s")
    rng = np.random.default_rng(seed)
    n = robot.dof
    speeds = rng.uniform(0.3, 1.0, n) * w_max * rng.choice([-1.0, 1.0], n)
    speeds[int(rng.integers(n))] = np.sign(speeds[0]) * w_max
    plant = Plant(build_scene(robot, n_body_slots=0))
    plant.set_model_error(spec.sample(plant.scene, rng))
    plant.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    nominal = NominalModel(robot)
    model, data, dofs = plant.model, plant.data, plant.scene.dof_adr
    times = np.arange(0.0, duration_s, sample_dt)
    dM = np.zeros((len(times), n, n))
    dC = np.zeros((len(times), n))
    dG = np.zeros((len(times), n))
    full = np.zeros((model.nv, model.nv))
    for k, t in enumerate(times):
        q = robot.home + speeds * t
        plant.reset(q, speeds)
        data.qacc[:] = 0.0
        mujoco.mj_inverse(model, data)
        bias_true = data.qfrc_inverse[dofs] - model.dof_damping[dofs] * speeds  # C q' + G
        full_inertia(model, data, full)
        terms = nominal.terms(q, speeds)
        plant.reset(q)
        data.qacc[:] = 0.0
        mujoco.mj_inverse(model, data)
        g_true = data.qfrc_inverse[dofs]
        dM[k] = full[np.ix_(dofs, dofs)] - terms.M
        dG[k] = g_true - terms.G
        dC[k] = (bias_true - g_true) - terms.Cdq
    boundary = frequency_boundary(n, w_max)
    fraction, highest = {}, {}
    spectrum_err = None
    frequency = None
    for name, series in (("M", dM), ("C", dC), ("G", dG), ("tau_err", dC + dG)):
        frequency, power = _energy_spectrum(series, sample_dt)
        total = power.sum()
        if total <= 1e-30 * len(power):  # an exactly constant term (e.g. exact model): nothing oscillates
            fraction[name], highest[name] = 1.0, 0.0
        else:
            cumulative = np.cumsum(power) / total
            fraction[name] = float(cumulative[np.searchsorted(frequency, boundary, side="right") - 1])
            highest[name] = float(frequency[np.searchsorted(cumulative, 0.999)])
        if name == "tau_err":
            spectrum_err = power
    return BoundaryReport(
        n=n,
        w_max=float(w_max),
        boundary=boundary,
        fraction_below=fraction,
        highest=highest,
        frequency=frequency,
        spectrum=spectrum_err,
    )


_chain_folder: Path | None = None


def _remove_folder(folder: Path, pid: int) -> None:
    if os.getpid() == pid:  # not in a forked child, whose parent still reads the files
        shutil.rmtree(folder, ignore_errors=True)


def _temporary_folder() -> Path:
    """One ``bdob_chain*`` temporary folder per process, removed at exit (a robot reads its MJCF file
    whenever a plant or nominal model is built from it, so the file must outlive the call)."""
    global _chain_folder
    if _chain_folder is None or not _chain_folder.is_dir():
        _chain_folder = Path(tempfile.mkdtemp(prefix="bdob_chain"))
        atexit.register(_remove_folder, _chain_folder, os.getpid())
    return _chain_folder


def roll_pitch_chain(n: int, directory: str | Path | None = None) -> Robot:
    """The first ``n`` joints of `keti7` (roll-pitch-roll-...) as a robot of its own, the distal joints
    welded: the chains of Table 1 for n = 1..7. The MJCF is written to ``directory`` so that Pinocchio and
    MuJoCo read the same file; without one, to a temporary folder that this process shares between calls
    and removes when it exits."""
    keti7 = catalogue.make("keti7")
    if not isinstance(n, int) or not 1 <= n <= keti7.dof:
        raise ValueError(f"n must be an integer in 1..{keti7.dof}, got {n!r}")
    spec = mujoco.MjSpec.from_file(str(keti7.mjcf_path))
    for name in keti7.joint_names[n:]:
        spec.delete(spec.joint(name))
    for name in keti7.actuator_names[n:]:
        spec.delete(spec.actuator(name))
    folder = Path(directory) if directory is not None else _temporary_folder()
    path = folder / f"roll_pitch_{n}.xml"
    path.write_text(spec.to_xml())
    return catalogue.from_mjcf(
        path,
        name=f"roll_pitch_{n}",
        flange_body="flange",
        home=np.zeros(n),
        dq_max=2.0,
        description=f"first {n} joints of keti7",
    )
