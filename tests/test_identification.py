"""Model check and identification (`bdob_gym.identification`) and the nominal-model options they rely on.

The logs are simulated: a collision-free, exciting point-to-point log of a catalogue arm whose plant carries
model error, with ideal sensors, so that the plant's own parameters are the truth to compare with.
"""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from bdob_gym import identification, robots
from bdob_gym.control import Hold, PointToPoint
from bdob_gym.identification import inertia as inertia_mod
from bdob_gym.identification.check import inverse_dynamics_rows
from bdob_gym.identification.identified import LinkParameters
from bdob_gym.identification.regressor import nominal_parameters
from bdob_gym.identification.signals import prepare
from bdob_gym.nominal import NominalModel
from bdob_gym.robots.scene import build_scene
from bdob_gym.simulation import ArmSimulation
from bdob_gym.simulation.model_error import ModelError
from bdob_gym.simulation.plant import Plant
from bdob_gym.truth import Recording


def exciting(robot, seconds: int, seed: int = 1) -> PointToPoint:
    """A cycle of random 1 s quintic moves within +-0.5 rad of home (less where the range is narrower)."""
    rng = np.random.default_rng(seed)
    reach = np.minimum(0.5, 0.25 * (robot.q_max - robot.q_min))
    waypoints = robot.home + rng.uniform(-1, 1, (seconds, robot.dof)) * reach
    return PointToPoint(waypoints, (1.0,) * seconds, cycle=True)


def simulate(robot, model_error: str, trajectory, seconds: float, seed: int = 0):
    sim = ArmSimulation(robot, model_error=model_error, sensors="ideal", trajectory=trajectory)
    samples = [sim.reset(seed=seed)] + [sim.step() for _ in range(round(seconds / sim.control_dt))]
    rec = Recording(
        t=np.array([s.signals.t for s in samples]),
        q=np.array([s.signals.q for s in samples]),
        dq=np.array([s.signals.dq for s in samples]),
        tau=np.array([s.signals.tau for s in samples]),
        tau_cmd=np.array([s.signals.tau_cmd for s in samples]),
    )
    return sim, rec


@pytest.fixture(scope="module")
def keti7_paper():
    """keti7 with the paper's model error (masses and inertias +-30 %, CoM +-1 cm, unmodelled friction,
    armature +-20 %): 12 s of exciting motion, and the fit (last 20 % held out)."""
    robot = robots.make("keti7")
    sim, rec = simulate(robot, "paper", exciting(robot, 12), 12.0)
    return robot, sim, rec, identification.identify(robot, rec)


@pytest.fixture(scope="module")
def planar2_logs():
    robot = robots.make("planar2")
    trajectory = exciting(robot, 6)
    return robot, simulate(robot, "exact", trajectory, 6.0)[1], simulate(robot, "paper", trajectory, 6.0)[1]


# ---- nominal model options -------------------------------------------------------------------------------


def test_nominal_honours_mjcf_gravity(tmp_path):
    """Pinocchio's MJCF parser ignores <option gravity>; the nominal model reads it (here 5 m/s^2 along -z)
    and agrees with MuJoCo's gravity torque on the same file."""
    robot = robots.make("planar2")
    text = robot.mjcf_path.read_text().replace(
        '<compiler angle="radian"/>', '<compiler angle="radian"/>\n  <option gravity="0 0 -5"/>'
    )
    path = tmp_path / "planar2_g5.xml"
    path.write_text(text)
    light = robots.from_mjcf(path, name="planar2_g5")
    assert np.array_equal(pin.buildModelFromMJCF(str(path)).gravity.linear, [0, 0, -9.81])  # the parser's own
    q = np.array([0.3, -0.7])
    G = NominalModel(light).terms(q, np.zeros(2)).G
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(G, data.qfrc_bias, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(G, NominalModel(robot).terms(q, np.zeros(2)).G * 5 / 9.81, rtol=1e-12)
    assert np.array_equal(NominalModel(robot).model.gravity.linear, [0, 0, -9.81])  # default file: unchanged


def test_nominal_without_armature():
    """``armature=False`` leaves the rotor inertia out of M (a link-side torque sensor's model)."""
    robot = robots.make("keti7")
    assert np.any(robot.armature)
    full, link_side = NominalModel(robot), NominalModel(robot, armature=False)
    rng = np.random.default_rng(0)
    q, dq, ddq = rng.normal(size=(3, robot.dof))
    np.testing.assert_allclose(
        full.mass_matrix(q) - link_side.mass_matrix(q), np.diag(robot.armature), atol=1e-12
    )
    np.testing.assert_allclose(
        full.inverse_dynamics(q, dq, ddq) - link_side.inverse_dynamics(q, dq, ddq),
        robot.armature * ddq,
        atol=1e-12,
    )
    np.testing.assert_allclose(
        full.terms(q, dq).M - link_side.terms(q, dq).M, np.diag(robot.armature), atol=1e-12
    )


# ---- the regressor --------------------------------------------------------------------------------------


def test_regressor_reproduces_the_nominal_model(planar2_logs):
    """A x0 is the nominal model's inverse dynamics (friction included); columns in Pinocchio's order
    [m, mc_x, mc_y, mc_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz] (``Inertia.toDynamicParameters``)."""
    robot, rec, _ = planar2_logs
    nominal = NominalModel(robot)
    rows = prepare(rec).take(slice(0, 400))
    A = identification.regressor(nominal, rows)
    np.testing.assert_allclose(
        (A @ nominal_parameters(nominal)).reshape(-1, 2), inverse_dynamics_rows(nominal, rows), atol=1e-9
    )
    assert identification.parameter_names(robot)[:10] == tuple(
        f"joint1.{p}" for p in ("m", "mc_x", "mc_y", "mc_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")
    )
    inertia = pin.Inertia(2.0, np.array([0.1, 0.2, 0.3]), np.diag([1.0, 2.0, 3.0]))
    link = LinkParameters("j", 2.0, np.array([0.1, 0.2, 0.3]), np.diag([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(link.dynamic_parameters(), inertia.toDynamicParameters(), atol=1e-14)


# ---- identification ------------------------------------------------------------------------------------


def test_identify_beats_the_nominal_model_on_held_out_rows(keti7_paper):
    """Held-out torque RMS (all joints) of the identified model below 10 % of the nominal model's: the
    plant's error lies in the model's span (rigid-body parameters, armature, viscous and Coulomb friction),
    so what remains is the Savitzky-Golay q'' error and the half-sample lag of the zero-order-hold torque
    against the sampled state (measured: 1.5 %)."""
    _, _, _, fit = keti7_paper
    assert fit.holdout.rows > 2000
    assert fit.holdout.ratio < 0.10, fit.holdout
    assert all(i < 0.2 * n for i, n in zip(fit.holdout.rms_identified, fit.holdout.rms_nominal, strict=True))


def test_identify_recovers_the_plant(keti7_paper):
    """Identifiable quantities against the plant's own parameters (the MuJoCo model after model error), at
    held-out states (q, q' of the last 2 s) with random accelerations:

    - the whole torque: RMS per joint below 5 % of the nominal model's error (measured below 2 %);
    - the static torque G(q) + o (gravity plus fitted offset; the true offset is 0): within 0.02 N m per
      joint, 0.2 % of joint 2's largest gravity torque (about 10 N m; measured 0.003 N m). G and o apart are
      not asserted: over +-0.5 rad a cos q gravity term is nearly constant and trades with the offset;
    - the Coulomb friction per joint within 0.01 N m of the plant's (0.1-0.5 N m; measured 0.002) and the
      distal joints' armature (joints 3-7) within 5 % (measured 0.5 %). Link masses are not asserted: with
      joints 1 and 2 on axes through the base, a link whose origin never moves shows its mass in no torque,
      and the prior keeps it nominal; joint 1 and 2's armature trades with their links' inertia about the
      same axis. The viscous friction is biased by the torque's half-sample lag (about 0.015 N m s/rad on
      joint 2): within 0.03 N m s/rad."""
    robot, sim, rec, fit = keti7_paper
    rng = np.random.default_rng(5)
    pick = np.arange(len(rec) - 2000, len(rec), 40)
    q, dq = rec.q[pick], rec.dq[pick]
    ddq = rng.uniform(-3, 3, q.shape)
    true = np.array([sim.plant.inverse_dynamics(*row) for row in zip(q, dq, ddq, strict=True)])
    nominal = NominalModel(robot)
    nominal_tau = np.array([nominal.inverse_dynamics(*row) for row in zip(q, dq, ddq, strict=True)])
    err_id = np.sqrt(np.mean((fit.predict(q, dq, ddq) - true) ** 2, axis=0))
    err_nom = np.sqrt(np.mean((nominal_tau - true) ** 2, axis=0))
    assert np.all(err_id < 0.05 * err_nom), (err_id, err_nom)
    zero = np.zeros_like(q)
    static_true = np.array([sim.plant.inverse_dynamics(row, z, z) for row, z in zip(q, zero, strict=True)])
    assert np.max(np.abs(fit.predict(q, zero, zero) - static_true)) < 0.02
    np.testing.assert_allclose(fit.coulomb, sim.plant.coulomb, atol=0.01)
    dofs = sim.scene.dof_adr
    np.testing.assert_allclose(fit.armature[2:], sim.plant.model.dof_armature[dofs][2:], rtol=0.05)
    np.testing.assert_allclose(fit.damping, sim.plant.model.dof_damping[dofs], atol=0.03)


def test_identified_links_are_physically_consistent(keti7_paper):
    *_, fit = keti7_paper
    for link in fit.links:
        moments = np.linalg.eigvalsh(link.inertia_com)
        assert link.mass > 0
        assert moments[0] > 0
        assert moments[0] + moments[1] >= moments[2]  # ascending: the tightest triangle inequality
        assert np.linalg.eigvalsh(inertia_mod.pseudo_inertia(link.dynamic_parameters()))[0] > 0
        assert link.consistency().ok
    assert np.all(fit.armature >= 0) and np.all(fit.damping >= 0) and np.all(fit.coulomb >= 0)
    json.dumps(fit.to_dict())
    assert "joint7" in fit.to_text()


def test_identify_is_seeded_and_validates(keti7_paper):
    robot, _, rec, _ = keti7_paper
    short = Recording(t=rec.t[:3000], q=rec.q[:3000], dq=rec.dq[:3000], tau=rec.tau[:3000])
    a = identification.identify(robot, short, max_samples=1000, seed=3)
    b = identification.identify(robot, short, max_samples=1000, seed=3)
    assert np.array_equal(a.parameters, b.parameters)
    with pytest.raises(ValueError, match="holdout"):
        identification.identify(robot, rec, holdout=1.0)
    fixed = identification.identify(robot, short, friction=False, offset=False, armature=False)
    assert np.array_equal(fixed.damping, robot.damping) and np.array_equal(fixed.offset, np.zeros(7))
    assert np.array_equal(fixed.armature, robot.armature)


def test_write_mjcf_round_trip(keti7_paper, tmp_path):
    """The written MJCF loads with `robots.resolve`; its nominal model (Pinocchio) and its plant (MuJoCo)
    give the identified torque (offsets are the sensor's, not in the file) within 1e-6 relative."""
    robot, _, rec, fit = keti7_paper
    path = fit.write_mjcf(tmp_path / "sub" / "keti7_identified.xml")
    loaded = robots.resolve(path)
    assert loaded.joint_names == robot.joint_names
    np.testing.assert_allclose(loaded.armature, fit.armature, rtol=1e-12)
    np.testing.assert_allclose(loaded.damping, fit.damping, rtol=1e-12)
    np.testing.assert_allclose(loaded.frictionloss, fit.coulomb, rtol=1e-12)
    rng = np.random.default_rng(2)
    pick = rng.choice(len(rec), 30, replace=False)
    q, dq, ddq = rec.q[pick], rec.dq[pick], rng.uniform(-3, 3, (30, robot.dof))
    expected = fit.predict(q, dq, ddq, include_offset=False)
    model = NominalModel(loaded)
    got = np.array([model.inverse_dynamics(*row) for row in zip(q, dq, ddq, strict=True)])
    scale = np.max(np.abs(expected), axis=0)
    assert np.all(np.abs(got - expected) <= 1e-6 * scale), np.max(np.abs(got - expected) / scale)
    scene = build_scene(loaded)
    plant = Plant(scene)
    exact = ModelError(
        mass_factor=np.ones(len(scene.link_body_ids)),
        inertia_factor=np.ones(len(scene.link_body_ids)),
        com_offset=np.zeros((len(scene.link_body_ids), 3)),
        payload_mass=0.0,
        payload_com=np.zeros(3),
        payload_radius=0.05,
        viscous=np.zeros(7),
        coulomb=np.zeros(7),
        armature_factor=np.ones(7),
    )
    plant.set_model_error(exact)
    mj = np.array([plant.inverse_dynamics(*row) for row in zip(q, dq, ddq, strict=True)])
    assert np.all(np.abs(mj - expected) <= 1e-6 * scale), np.max(np.abs(mj - expected) / scale)


def test_write_mjcf_keeps_meshes_and_welded_bodies(tmp_path):
    """panda: collision meshes resolve from another folder (paths made absolute); the hand welded to link 7
    is merged into link 7 by Pinocchio, so it gets a zero inertial; robosuite's joint defaults, which the
    catalogue Robot carries beside its file, are written into the joints. Written with the nominal values,
    the file's nominal model is the catalogue's."""
    robot = robots.make("panda")
    nominal = NominalModel(robot)
    links = [
        LinkParameters.from_dynamic_parameters(name, nominal.model.inertias[i + 1].toDynamicParameters())
        for i, name in enumerate(robot.joint_names)
    ]
    path = identification.write_identified_mjcf(
        robot,
        tmp_path / "panda.xml",
        links=links,
        armature=robot.armature,
        damping=robot.damping,
        frictionloss=robot.frictionloss,
    )
    text = path.read_text()
    assert 'file="meshes/' not in text and str(robot.mjcf_path.parent / "meshes") in text
    loaded = robots.resolve(path)
    mujoco.MjModel.from_xml_path(str(path))  # compiles, meshes found
    np.testing.assert_array_equal(loaded.armature, robot.armature)
    rng = np.random.default_rng(0)
    q, dq, ddq = rng.normal(size=(3, 7))
    np.testing.assert_allclose(
        NominalModel(loaded).inverse_dynamics(q, dq, ddq), nominal.inverse_dynamics(q, dq, ddq), rtol=1e-9
    )


# ---- check_model ---------------------------------------------------------------------------------------


def test_check_model_exact_and_wrong(planar2_logs):
    """An exact-model log leaves the Savitzky-Golay and zero-order-hold residue (below 0.05 N m; measured
    about 0.01); the paper's model error leaves a residual more than 10 times larger."""
    robot, exact, wrong = planar2_logs
    good = identification.check_model(robot, exact)
    bad = identification.check_model(robot, wrong)
    assert max(good.residual_rms) < 0.05, good.residual_rms
    assert max(bad.residual_rms) > 10 * max(good.residual_rms), (bad.residual_rms, good.residual_rms)
    assert good.rows == len(exact) - (good.savgol_window - 1) and not good.resampled
    assert good.savgol_window == 51 and good.sample_period == pytest.approx(1e-3)
    assert good.seconds == pytest.approx(good.rows * 1e-3)
    # turning points of the moves are slow but not still: no standstill unless every slow row counts
    assert good.standstill_rows == 0 and np.isnan(good.gravity_error_rms[0])
    assert identification.check_model(robot, exact, standstill_s=0.0).standstill_rows > 0
    assert json.loads(json.dumps(good.to_dict()))["gravity_error_rms"] == [None, None]
    text = good.to_text()
    assert "joint1" in text and "worst" in text


def test_check_model_finds_the_worst_second(planar2_logs):
    """A known torque bump of 2 N m on joint 2 over t in [2, 3) s: the worst 1 s stretch starts at 2 s on
    joint 2 with an RMS of about 2 N m (the exact model's residue adds a few hundredths)."""
    robot, exact, _ = planar2_logs
    tau = exact.tau.copy()
    tau[(exact.t >= 2.0) & (exact.t < 3.0 - 1e-9), 1] += 2.0
    bumped = Recording(t=exact.t, q=exact.q, dq=exact.dq, tau=tau)
    report = identification.check_model(robot, bumped)
    assert report.worst_joint == "joint2"
    assert report.worst_start == pytest.approx(2.0, abs=0.002)
    assert report.worst_rms == pytest.approx(2.0, rel=0.02)
    assert report.worst_seconds == pytest.approx(1.0)


def test_check_model_gravity_at_standstill():
    """Holding still: every row is standstill; the exact model's gravity error is nil, the paper's model
    error (masses +-30 %) shows."""
    robot = robots.make("planar2")
    exact = simulate(robot, "exact", Hold(robot.home.copy()), 1.0)[1]
    wrong = simulate(robot, "paper", Hold(robot.home.copy()), 1.0)[1]
    good, bad = identification.check_model(robot, exact), identification.check_model(robot, wrong)
    assert good.standstill_rows == good.rows
    assert max(np.abs(good.gravity_error_mean)) < 1e-6
    assert max(np.abs(bad.gravity_error_mean)) > 0.5


def test_check_model_resamples_jittered_100hz(planar2_logs):
    """A 100 Hz log with stamps jittered by up to +-2 ms (the samples taken at the stamps) is resampled
    onto an even 10 ms grid (window 7 samples); the exact model's residual stays well below the wrong
    model's (below a third; measured about a tenth)."""
    robot, exact, wrong = planar2_logs
    rng = np.random.default_rng(0)
    index = np.clip(
        np.arange(0, len(exact), 10) + rng.integers(-2, 3, len(exact) // 10 + 1), 0, len(exact) - 1
    )
    index = np.unique(index)

    def thin(rec: Recording) -> Recording:
        return Recording(t=rec.t[index], q=rec.q[index], dq=rec.dq[index], tau=rec.tau[index])

    good = identification.check_model(robot, thin(exact))
    bad = identification.check_model(robot, thin(wrong))
    assert good.resampled and good.savgol_window == 7
    assert good.sample_period == pytest.approx(0.01, abs=0.002)
    assert max(good.residual_rms) < max(bad.residual_rms) / 3, (good.residual_rms, bad.residual_rms)


def test_prepare_splits_at_faults_and_gaps(planar2_logs):
    _, exact, _ = planar2_logs
    q = exact.q.copy()
    q[2500] = np.nan
    keep = np.r_[0:4000, 4300 : len(exact)]  # a 0.3 s gap
    rec = Recording(t=exact.t[keep], q=q[keep], dq=exact.dq[keep], tau=exact.tau[keep])
    rows = prepare(rec)
    assert len(np.unique(rows.segment)) == 3
    assert np.all(np.isfinite(rows.q))


# ---- the commands ----------------------------------------------------------------------------------------


def _write_native(path, rec: Recording) -> None:
    n = rec.q.shape[1]
    header = ["t"] + [f"{x}{i}" for x in ("q", "dq", "tau") for i in range(1, n + 1)]
    table = np.column_stack([rec.t, rec.q, rec.dq, rec.tau])
    np.savetxt(path, table, delimiter=",", header=",".join(header), comments="", fmt="%.17g")


def test_identify_writes_an_mjcf_that_check_model_takes_and_that_fits_another_log(tmp_path, capsys):
    """identify on one simulated log of planar2 with the paper's model error, check-model of the identified
    arm on another motion of the same plant: its residual is a small part of the catalogue model's."""
    from bdob_gym.cli import main

    robot = robots.make("planar2")
    _write_native(tmp_path / "fit.csv", simulate(robot, "paper", exciting(robot, 6, seed=1), 6.0)[1])
    _write_native(tmp_path / "new.csv", simulate(robot, "paper", exciting(robot, 6, seed=2), 6.0)[1])
    out, report = tmp_path / "planar2_identified.xml", tmp_path / "fit.json"
    args = ["identify", "--log", str(tmp_path / "fit.csv"), "--robot", "planar2", "--out", str(out)]
    assert main([*args, "--report", str(report)]) == 0
    assert json.loads(report.read_text())["format"] == "bdob-gym identify"
    rms = {}
    for name, spec in (("nominal", "planar2"), ("identified", str(out))):
        check = tmp_path / f"{name}.json"
        assert (
            main(["check-model", "--log", str(tmp_path / "new.csv"), "--robot", spec, "--out", str(check)])
            == 0
        )
        rms[name] = np.array(json.loads(check.read_text())["residual_rms"], dtype=float)
    # the held-out motion is another trajectory: what remains is the q'' estimate and the sensor lag
    assert np.all(rms["identified"] < 0.2 * rms["nominal"]), rms
