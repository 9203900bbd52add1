"""Joint springs and body gravity compensation in the nominal model (`bdob_gym.nominal`): G and the energy
observer's potential carry them as MuJoCo applies them, so that the exact model reads no torque on a
collision-free motion; every catalogue arm (none has either) keeps the gravity-only code path."""

from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from bdob_gym import detectors, robots, tasks
from bdob_gym.nominal import NominalModel, ToolInertia, mjcf_passive
from bdob_gym.robots import catalogue
from bdob_gym.robots.scene import build_scene
from bdob_gym.robots.unmodelled import differences, random_states
from bdob_gym.simulation import ArmSimulation
from bdob_gym.simulation.plant import Plant
from tests.helpers import record

ASSETS = Path(robots.__file__).parent / "assets"
PLANAR2 = (ASSETS / "planar2.xml").read_text()
KETI7 = (ASSETS / "keti7.xml").read_text()
P2_JOINT1 = '<joint name="joint1" type="hinge" axis="0 -1 0" limited="true" range="-3.1 3.1" damping="0"/>'
P2_JOINT2 = P2_JOINT1.replace("joint1", "joint2")
K7_JOINT2 = 'type="hinge" axis="0 1 0" limited="true" range="-2.094 2.094" damping="0"/>'


def _spring(joint: str, k: float, ref: float) -> str:
    return joint.replace('damping="0"/>', f'damping="0" stiffness="{k}" springref="{ref}"/>')


def _gravcomp(text: str, body: str, share: float) -> str:
    head = f'<body name="{body}" '
    start = text.index(head)
    return text[: start + len(head)] + f'gravcomp="{share}" ' + text[start + len(head) :]


CASES = {
    "planar2 spring": lambda: PLANAR2.replace(P2_JOINT1, _spring(P2_JOINT1, 50, 0.3)).replace(
        P2_JOINT2, _spring(P2_JOINT2, 20, -0.4)
    ),
    "planar2 gravcomp 1.0": lambda: _gravcomp(PLANAR2, "link2", 1.0),
    "planar2 gravcomp 0.5": lambda: _gravcomp(PLANAR2, "link1", 0.5),
    # a body without a joint that Pinocchio merges into link2's inertia: only its own weight is compensated
    "planar2 gravcomp on a fixed body": lambda: _gravcomp(
        PLANAR2.replace(
            '<body name="flange" pos="0.4 0 0"/>',
            '<body name="flange" pos="0.4 0 0"><inertial pos="0.02 0 0.01" mass="1.5" diaginertia="1e-3 1e-3 '
            '1e-3"/></body>',
        ),
        "flange",
        0.5,
    ),
    "keti7 springs and gravcomp": lambda: _gravcomp(
        _gravcomp(KETI7.replace(K7_JOINT2, _spring(K7_JOINT2, 40, 0.2), 1), "link2", 1.0),
        "link4",
        0.5,
    ),
}


@pytest.fixture(scope="module")
def arms(tmp_path_factory) -> dict[str, robots.Robot]:
    folder = tmp_path_factory.mktemp("passive")
    out = {}
    for i, (case, edit) in enumerate(CASES.items()):
        text = edit()
        assert text != (KETI7 if case.startswith("keti7") else PLANAR2), f"{case}: the edit did not apply"
        path = folder / f"arm{i}.xml"
        path.write_text(text)
        out[case] = robots.from_mjcf(path, name=case.split()[0], dq_max=2.0)  # accepted and verified at load
    return out


def _plain(case: str) -> robots.Robot:
    return catalogue.builtin(case.split()[0])


def test_the_edits_set_what_they_name(arms):
    passive = {case: mjcf_passive(robot) for case, robot in arms.items()}
    assert list(passive["planar2 spring"].stiffness) == [50.0, 20.0]
    assert list(passive["planar2 spring"].spring_ref) == [0.3, -0.4]
    assert list(passive["keti7 springs and gravcomp"].stiffness) == [0, 40, 0, 0, 0, 0, 0]
    assert sorted(passive["keti7 springs and gravcomp"].body_gravcomp[:4]) == [0, 0, 0.5, 1.0]
    for case in ("planar2 gravcomp 1.0", "planar2 gravcomp 0.5", "planar2 gravcomp on a fixed body"):
        assert not np.any(passive[case].stiffness) and np.any(passive[case].body_gravcomp)


@pytest.mark.parametrize("case", list(CASES))
def test_G_is_the_torque_mujoco_needs_at_rest(arms, case):
    """G(q) (``terms``, ``terms_batch``, ``gravity`` and ``inverse_dynamics`` at rest) equals MuJoCo's
    ``mj_inverse`` with q' = q'' = 0, which subtracts the spring and gravity-compensation forces."""
    robot = arms[case]
    nominal = NominalModel(robot)
    model = mujoco.MjModel.from_xml_path(str(robot.mjcf_path))
    data = mujoco.MjData(model)
    zero = np.zeros(robot.dof)
    states = [q for q, _, _ in random_states(robot, np.random.default_rng(3), 6)]
    batch = nominal.terms_batch(np.array(states), np.zeros((len(states), robot.dof)))
    plain = NominalModel(_plain(case))
    for k, q in enumerate(states):
        data.qpos[:], data.qvel[:], data.qacc[:] = q, 0.0, 0.0
        mujoco.mj_inverse(model, data)
        tau = data.qfrc_inverse.copy()
        scale = max(1.0, float(np.max(np.abs(tau))))
        for G in (
            nominal.terms(q, zero).G,
            batch.G[k],
            nominal.gravity(q),
            nominal.inverse_dynamics(q, zero, zero),
        ):
            assert np.max(np.abs(G - tau)) <= 1e-9 * scale, (G, tau)
        # the springs and the compensation are not small: the gravity-only model misses them by N m
        assert np.max(np.abs(plain.terms(q, zero).G - tau)) > 0.5


@pytest.mark.parametrize("case", list(CASES))
def test_the_load_check_compares_with_the_passive_forces(arms, case):
    """`differences` (the load-time check and ``check-robot``) is MuJoCo's ``mj_inverse`` on the plant
    against the nominal model's inverse dynamics at moving states: they agree to rounding."""
    robot = arms[case]
    plant, nominal = Plant(build_scene(robot, n_body_slots=0)), NominalModel(robot)
    for key, (difference, scale) in differences(plant, nominal, 5, seed=1).items():
        assert np.max(difference) <= 1e-9 * (1.0 + np.max(scale)), key


@pytest.mark.parametrize("case", list(CASES))
def test_the_potential_is_the_integral_of_G(arms, case):
    """dU/dq = G (central differences), in ``terms`` and ``terms_batch`` alike; a NaN row stays NaN."""
    robot = arms[case]
    nominal = NominalModel(robot)
    zero = np.zeros(robot.dof)
    h = 1e-6
    rows = []
    for q, dq, _ in random_states(robot, np.random.default_rng(5), 4):
        G = nominal.terms(q, dq).G
        slope = [
            (nominal.terms(q + h * e, zero).potential - nominal.terms(q - h * e, zero).potential) / (2 * h)
            for e in np.eye(robot.dof)
        ]
        assert np.max(np.abs(np.array(slope) - G)) <= 1e-6 * (1.0 + np.max(np.abs(G)))
        rows.append((q, dq))
    q, dq = (np.array(x) for x in zip(*rows, strict=True))
    q[2, 0] = np.nan
    batch = nominal.terms_batch(q, dq)
    for k in (0, 1, 3):
        one = nominal.terms(q[k], dq[k])
        assert batch.potential[k] == pytest.approx(one.potential, rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(batch.G[k], one.G, rtol=1e-12, atol=1e-12)
    assert np.isnan(batch.potential[2]) and np.all(np.isnan(batch.G[2]))


@pytest.mark.parametrize("case", ["planar2 spring", "planar2 gravcomp 0.5", "keti7 springs and gravcomp"])
def test_the_exact_model_reads_no_torque_on_a_free_motion(arms, case):
    """ROB and the energy observer with the exact model on 2 s of collision-free pick-and-place read
    below 1e-6 (measured: ROB 8e-9 N m on planar2, 3e-7 N m on keti7; the energy observer 1e-13); the
    gravity-only model (the same file without springs and gravcomp) reads the passive torque (planar2
    spring: 15 N m, keti7: 31 N m)."""
    robot = arms[case]
    trajectory = tasks.pick_place(robot, np.random.default_rng(0), "normal")
    sim = ArmSimulation(robot, model_error="exact", sensors="ideal", trajectory=trajectory, n_body_slots=0)
    rec = record(sim, 2000)[0]
    for name in ("rob", "energy"):
        assert np.max(np.abs(detectors.make(name, robot).evaluate(rec).signal)) < 1e-6, name
    assert np.max(np.abs(detectors.make("rob", _plain(case)).evaluate(rec).signal)) > 1.0


def test_a_tool_on_a_compensated_link_is_carried_by_the_joints(arms):
    """gravcomp compensates the link's own weight, not a tool the nominal model adds at the flange."""
    tool = ToolInertia(mass=2.0, com=np.array([0.05, 0.0, 0.02]), inertia=np.eye(3) * 1e-3)
    q, zero = np.array([0.4, -0.7]), np.zeros(2)
    for case in ("planar2 gravcomp 1.0", "planar2 gravcomp 0.5"):
        compensated = NominalModel(arms[case], tool).gravity(q) - NominalModel(arms[case]).gravity(q)
        plain = NominalModel(_plain(case), tool).gravity(q) - NominalModel(_plain(case)).gravity(q)
        np.testing.assert_allclose(compensated, plain, rtol=1e-12, atol=1e-12)
        assert NominalModel(arms[case], tool).terms(q, zero).G == pytest.approx(
            NominalModel(arms[case], tool).gravity(q), abs=1e-12
        )


@pytest.mark.parametrize("name", catalogue.names())
def test_catalogue_arms_keep_the_gravity_only_path(name):
    """No catalogue arm has a spring or gravcomp, so its nominal model skips both: G, the potential and the
    inverse dynamics are Pinocchio's gravity-only values bit for bit (as before springs were modelled)."""
    robot = catalogue.builtin(name)
    passive = mjcf_passive(robot)
    assert not np.any(passive.stiffness) and not np.any(passive.body_gravcomp)
    nominal = NominalModel(robot)
    assert nominal.gravity_model is nominal.model and not np.any(nominal.stiffness)
    model, data = nominal.model, nominal.model.createData()
    rng = np.random.default_rng(0)
    q = robot.home + rng.uniform(-0.3, 0.3, robot.dof)
    dq, ddq = rng.uniform(-1, 1, (2, robot.dof))
    terms = nominal.terms(q, dq)
    assert np.array_equal(terms.G, pin.computeGeneralizedGravity(model, data, q))
    assert terms.potential == pin.computePotentialEnergy(model, data, q)
    assert np.array_equal(nominal.gravity(q), terms.G)
    tau = np.array(pin.rnea(model, data, q, dq, ddq)) + nominal.friction(dq)
    assert np.array_equal(nominal.inverse_dynamics(q, dq, ddq), tau)
