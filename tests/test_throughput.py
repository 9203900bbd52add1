"""The fast physics path against the fine-step reference: the same nominal model, the same trajectory in
compiled and stepped form, an exact-model phantom torque below 1 % of the smallest calibrated threshold
(0.3 N m), transient impact peaks within 5 % of the reference for every body region, ROB's and BdDOB's
detection delays within 1 ms of the reference, faulty-sensor episodes with compiled blocks between faults
equal to stepping, compiled contact phases and compiled stops equal to stepping, and closed loops
branched from the open loop equal to reruns."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

from bdob_gym import detectors, robots
from bdob_gym.benchmark import episodes, matching
from bdob_gym.benchmark.runner import calibrated_thresholds, calibration_mask
from bdob_gym.benchmark.suites import Scenario, _task
from bdob_gym.contacts import REGIONS, ContactSpec
from bdob_gym.detectors import StopRule
from bdob_gym.envs.stop_signal import StopSignalEnv
from bdob_gym.nominal import NominalModel
from bdob_gym.simulation import ArmSimulation
from bdob_gym.simulation import sensors as sensors_mod
from bdob_gym.simulation.compiled.mj_nominal import MjNominal
from bdob_gym.tasks import paper_cycle
from tests.helpers import record

PHANTOM_LIMIT_NM = 3e-3  # 1 % of the smallest calibrated threshold, 0.3 N m
DELAY_TOLERANCE_MS = 1.0
DELAY_ERROR = {"keti7": "paper", "panda": "moderate"}


@pytest.mark.parametrize("name", ["keti7", "panda"])
def test_mujoco_nominal_equals_pinocchio(name):
    robot = robots.make(name)
    pin, mj = NominalModel(robot), MjNominal(robot)
    n, rng = robot.dof, np.random.default_rng(0)
    M, h, fr = np.zeros((n, n)), np.zeros(n), np.zeros(n)
    for _ in range(5):
        q, dq = robot.home + rng.uniform(-0.5, 0.5, n), rng.uniform(-1, 1, n)
        terms = pin.terms(q, dq)
        mj.terms(q, dq, M, h, fr)
        np.testing.assert_allclose(M, terms.M, atol=1e-9)
        np.testing.assert_allclose(h, terms.Cdq + terms.G, atol=1e-9)
        np.testing.assert_allclose(fr, terms.friction, atol=1e-12)


def test_compiled_free_steps_equal_stepping():
    robot = robots.make("keti7")
    make = lambda: ArmSimulation(  # noqa: E731
        robot, trajectory=paper_cycle(robot), physics="fast", sensors="realistic", model_error="paper"
    )
    a, b = make(), make()
    a.reset(3)
    b.reset(3)
    a.step()
    b.step()
    steps = 600
    out = {k: np.zeros((steps, robot.dof)) for k in ("q", "dq", "tau", "tau_cmd", "true_q", "true_dq")}
    last = a.advance_free(steps, out, 0)
    for k in range(steps):
        sample = b.step()
        np.testing.assert_array_equal(out["q"][k], sample.signals.q)
        np.testing.assert_array_equal(out["tau"][k], sample.signals.tau)
    np.testing.assert_array_equal(last.signals.dq, sample.signals.dq)


def _faulty_episode(name: str, velocity: str, compiled: bool) -> tuple[episodes.Episode, StopSignalEnv, int]:
    spec = dataclasses.replace(
        sensors_mod.preset("faulty"), velocity=velocity, faults=sensors_mod.FaultSpec(rate_per_s=8.0)
    )
    env = StopSignalEnv(
        name,
        task=_task(name),
        model_error="moderate",
        sensors=spec,
        contacts=episodes.contact_spec("transient"),
        default_steps=3000,
        hold_after_stop_s=np.inf,
    )
    blocks = []
    if compiled:
        advance = env.advance_free
        env.advance_free = lambda m, out, row: (blocks.append(m), advance(m, out, row))  # type: ignore
    else:
        env.free_steps = lambda limit: 0  # type: ignore[method-assign]
        env.contact_steps = lambda limit: 0  # type: ignore[method-assign]
    return episodes.run_env(env, seed=2, plant_seed=1), env, sum(blocks)


@pytest.mark.parametrize("name, velocity", [("keti7", "drive"), ("panda", "drive"), ("keti7", "difference")])
def test_faulty_episode_compiled_between_faults_equals_stepping(name, velocity):
    """Compiled blocks between sensor faults (settled drifts folded in), free and in contact, record the
    per-step fast path bit for bit, with every fault kind and a contact in the episode."""
    compiled, env, block_steps = _faulty_episode(name, velocity, compiled=True)
    stepped = _faulty_episode(name, velocity, compiled=False)[0]
    horizon = compiled.recording.t[-1]
    kinds = {f.kind for f in env.sim.sensors.faults if f.t_start < horizon}
    assert kinds == set(sensors_mod.FAULT_KINDS)
    assert compiled.contacts and block_steps > len(compiled.recording.t) // 2
    for key in ("q", "dq", "tau", "tau_cmd"):
        np.testing.assert_array_equal(getattr(compiled.recording, key), getattr(stepped.recording, key))
    np.testing.assert_array_equal(compiled.sensor_fault, stepped.sensor_fault)
    assert compiled.sensor_fault.any()
    np.testing.assert_array_equal(compiled.tau_ext, stepped.tau_ext)
    assert [c.onset for c in compiled.contacts] == [c.onset for c in stepped.contacts]
    for c, d in zip(compiled.contacts, stepped.contacts, strict=True):
        np.testing.assert_array_equal(c.force_n, d.force_n)


def _contact_episode(name: str, kind: str, compiled: bool) -> tuple[episodes.Episode, list]:
    """Two contact events of ``kind`` (transient: one part moving into the arm, one that the arm runs
    into) in a 3 s episode; ``compiled``: the contact phases run as compiled blocks (their per-step labels
    returned), else step by step."""
    spec = ContactSpec(onsets=(0.5, 1.6), mix={kind: 1.0}, run_into_share=0.5, hold_s=(0.2, 0.4))
    env = StopSignalEnv(
        name,
        task=_task(name),
        model_error="paper",
        sensors="realistic",
        contacts=spec,
        default_steps=3000,
        hold_after_stop_s=np.inf,
    )
    blocks = []
    if compiled:
        advance = env.advance_contact
        env.advance_contact = lambda m, out, row: blocks.append(advance(m, out, row)) or blocks[-1]  # type: ignore
    else:
        env.contact_steps = lambda limit: 0  # type: ignore[method-assign]
    return episodes.run_env(env, seed=4, plant_seed=2), blocks


@pytest.mark.parametrize("kind", ["transient", "push", "clamp"])
@pytest.mark.parametrize("name", ["keti7", "panda"])
def test_compiled_contact_phase_equals_stepping(name, kind):
    """The contact phase in compiled blocks (`StopSignalEnv.advance_contact`) records what stepping
    records, bit for bit: signals, tau_ext, and every label of every contact (per-step peak forces, force
    points and vectors, impulses, bodies, approach speed)."""
    compiled, blocks = _contact_episode(name, kind, compiled=True)
    stepped = _contact_episode(name, kind, compiled=False)[0]
    touching = sum(int(np.sum(b["peak"] > 0)) for b in blocks)
    assert compiled.contacts and 0 < touching <= sum(len(c.force_n) for c in compiled.contacts)
    if kind == "transient":  # the coarse steps of a part that bounced off are in the blocks too
        assert any(not b["fine"].all() for b in blocks)
    for key in ("t", "q", "dq", "tau", "tau_cmd"):
        np.testing.assert_array_equal(getattr(compiled.recording, key), getattr(stepped.recording, key))
    np.testing.assert_array_equal(compiled.tau_ext, stepped.tau_ext)
    assert len(compiled.contacts) == len(stepped.contacts)
    for c, d in zip(compiled.contacts, stepped.contacts, strict=True):
        assert c.kind == kind
        for field in dataclasses.fields(c):
            a, b = getattr(c, field.name), getattr(d, field.name)
            if isinstance(a, np.ndarray):
                np.testing.assert_array_equal(a, b, err_msg=field.name)
            else:
                assert a == b or (a != a and b != b), field.name  # nan: no approach speed


def _stopped_episode(name: str, kind: str, reaction: str, compiled: bool) -> tuple[episodes.Episode, int]:
    """The episode of `_contact_episode` stopped 30 ms into its first contact, with ``reaction``;
    ``compiled``: after the stop too the free and contact stretches run compiled, else step by step.
    Also returns how many control steps after the stop ran compiled."""
    spec = ContactSpec(onsets=(0.5, 1.6), mix={kind: 1.0}, run_into_share=0.5, hold_s=(0.2, 0.4))
    env = StopSignalEnv(
        name, task=_task(name), model_error="paper", sensors="realistic", contacts=spec,
        default_steps=3000, hold_after_stop_s=np.inf, reaction=reaction,
    )  # fmt: skip
    touch = round(episodes.run_env(env, seed=4, plant_seed=2).contacts[0].onset / 1e-3)
    stop = touch + 30
    after = [0]
    for method in ("advance_free", "advance_contact"):
        advance = getattr(env, method)

        def counted(m, out, row, advance=advance):
            if env.sim.controller.stopped:
                after[0] += m
            return advance(m, out, row)

        setattr(env, method, counted)
    if not compiled:
        env.free_steps = env.contact_steps = lambda limit: 0  # type: ignore[method-assign]
    return episodes.run_env(env, seed=4, plant_seed=2, stop_index=stop), after[0]


@pytest.mark.parametrize(("name", "kind", "reaction"), [
    ("keti7", "clamp", "brake_hold"), ("panda", "push", "brake_hold"), ("keti7", "push", "cat2"),
])  # fmt: skip
def test_compiled_stop_equals_stepping(name, kind, reaction):
    """After a stop the braking reactions run compiled (`Reaction.tracking_law`), free and in contact,
    and record what stepping records, bit for bit; the closed loop ends with the last contact in both."""
    compiled, after = _stopped_episode(name, kind, reaction, compiled=True)
    stepped, none = _stopped_episode(name, kind, reaction, compiled=False)
    assert none == 0 and after > 1000, after  # the rest of the contact and the free time to the next
    assert compiled.stop_time == stepped.stop_time is not None
    assert len(compiled.recording.t) == len(stepped.recording.t) < 3001
    for key in ("t", "q", "dq", "tau", "tau_cmd"):
        np.testing.assert_array_equal(getattr(compiled.recording, key), getattr(stepped.recording, key))
    np.testing.assert_array_equal(compiled.tau_ext, stepped.tau_ext)
    assert [(c.onset, c.end, c.peak_force) for c in compiled.contacts] == [
        (c.onset, c.end, c.peak_force) for c in stepped.contacts
    ]


@pytest.mark.parametrize("name", ["keti7", "panda"])
def test_fast_physics_phantom_below_one_percent_of_smallest_threshold(name):
    robot = robots.make(name)
    rec = record(ArmSimulation(robot, trajectory=paper_cycle(robot), physics="fast"), 3000)[0]
    residual = detectors.make("rob", name).evaluate(rec).signal
    assert np.max(np.abs(residual)) < PHANTOM_LIMIT_NM


def _impact_peak(region: str, physics: str) -> float:
    spec = ContactSpec(onsets=(0.3,), mix={"transient": 1.0}, regions=(region,), run_into_share=0.0)
    env = StopSignalEnv("keti7", contacts=spec, default_steps=500, physics=physics, hold_after_stop_s=np.inf)
    episode = episodes.run_env(env, seed=1)
    assert episode.contacts, f"{region}: no contact"
    return episode.contacts[0].peak_force


@pytest.mark.parametrize("region", sorted(REGIONS))
def test_transient_peak_within_five_percent_of_reference(region):
    fast, reference = _impact_peak(region, "fast"), _impact_peak(region, "reference")
    assert fast == pytest.approx(reference, rel=0.05)


@pytest.mark.parametrize("name", ["keti7", "panda"])
def test_closed_loops_equal_reruns_with_the_stop(name):
    """Branches (one inside a contact, two from the same sample, which share one run) record what reruns
    from t = 0 record."""
    scenario = Scenario(name, _task(name), "normal", "paper", "realistic", "transient", 2.0, 0, 0)
    touch = round(episodes.run(scenario).contacts[0].onset / 1e-3)
    stops = {"early": 400, "touching": touch + 2, "late": 1200, "late_too": 1200, "never": None}
    branching = episodes.Branching(scenario)
    branches = branching.closed_loops(stops)
    open_loop = episodes.run(scenario)
    for key in ("t", "q", "dq", "tau", "tau_cmd"):  # snapshots every 50 ms leave the recording as it was
        np.testing.assert_array_equal(
            getattr(branching.episode.recording, key), getattr(open_loop.recording, key)
        )
    assert branches["late"] is branches["late_too"] and branches["never"] is branching.episode
    for label, k in stops.items():
        if k is None:
            rerun = episodes.run(scenario)
        else:
            rerun = episodes.run_env(episodes.make_env(scenario), 0, 0, stop_index=k)
        got = branches[label]
        assert got.stop_time == rerun.stop_time
        assert len(got.contacts) == len(rerun.contacts)
        for c, d in zip(got.contacts, rerun.contacts, strict=True):
            assert (c.onset, c.end, c.link, c.bodies) == (d.onset, d.end, d.link, d.bodies)
            assert c.peak_force == pytest.approx(d.peak_force, abs=1e-9)
        for key in ("t", "q", "dq", "tau", "tau_cmd"):
            np.testing.assert_array_equal(getattr(got.recording, key), getattr(rerun.recording, key))
        np.testing.assert_array_equal(got.tau_ext, rerun.tau_ext)


@pytest.mark.parametrize("name", ["keti7", "panda"])
def test_closed_loops_equal_closed_loop_with_a_detector(name):
    """The branch at a calibrated ROB's first alarm in the open loop equals the detector stopping the arm
    online (`closed_loop`): the same stop time, the same contact peak forces (the first of a few
    quasi-static episodes in which ROB alarms)."""
    robot = robots.make(name)
    nominal = NominalModel(robot)

    def make():
        return detectors.make(
            "rob", robot, nominal=nominal, stop=StopRule(thresholds=_calibrated(name)["rob"])
        )

    for seed in (1, 2, 3, 4):
        error = DELAY_ERROR[name]
        scenario = Scenario(name, _task(name), "normal", error, "realistic", "quasi_static", 2.0, seed, 0)
        first = make().evaluate(episodes.run(scenario).recording).first_alarm
        if first is not None:
            break
    assert first is not None, "ROB alarms in none of the episodes"
    online = episodes.closed_loop(scenario, make())
    branched = episodes.closed_loops(scenario, {"rob": first})["rob"]
    assert branched.stop_time == online.stop_time == pytest.approx(first * 1e-3)
    assert [c.onset for c in branched.contacts] == [c.onset for c in online.contacts]
    for c, d in zip(branched.contacts, online.contacts, strict=True):
        assert c.peak_force == pytest.approx(d.peak_force, abs=1e-9)


def test_episode_tau_ext_is_zero_away_from_contacts_and_labels_by_impulse():
    scenario = Scenario("keti7", "paper_cycle", "normal", "paper", "realistic", "transient", 2.0, 0, 0)
    episode = episodes.run(scenario)
    assert episode.tau_ext.shape == episode.recording.q.shape
    touching = np.zeros(len(episode.recording.t), dtype=bool)
    for c in episode.contacts:
        assert c.link in c.bodies and c.impulse_ns > 0
        assert len(c.force_n) == len(c.force_t) and max(c.force_n) == c.peak_force
        k0, k1 = round(c.onset / 1e-3), round(c.end / 1e-3)
        touching[k0 : k1 + 1] = True
        assert np.max(np.abs(episode.tau_ext[k0 : k1 + 1]), axis=0) == pytest.approx(c.tau_ext_peak)
    assert not np.any(episode.tau_ext[~touching])


@functools.cache
def _calibrated(name: str) -> dict[str, np.ndarray]:
    """ROB and BdDOB thresholds from one 2 s collision-free reference-physics run (the runner's rule)."""
    scenario = Scenario(name, _task(name), "normal", DELAY_ERROR[name], "realistic", "off", 2.0, 99, 0)
    free = episodes.run(scenario, physics="reference")
    robot, nominal = episodes.robot_and_nominal(scenario)
    batch = [(free.recording, nominal.terms_batch(free.recording.q, free.recording.dq))]
    mask = [calibration_mask(free)]
    return {
        d: calibrated_thresholds(detectors.make(d, robot, nominal=nominal), batch, mask)[0]
        for d in ("rob", "bdob")
    }


def _delays(scenario: Scenario, physics: str, thresholds: dict) -> dict[str, list]:
    """Per detector, (onset s, detection delay ms or None) of each collision."""
    episode = episodes.run(scenario, physics=physics)
    robot, nominal = episodes.robot_and_nominal(scenario)
    rec = episode.recording
    terms = nominal.terms_batch(rec.q, rec.dq)
    out = {}
    for name, th in thresholds.items():
        det = detectors.make(name, robot, nominal=nominal, stop=StopRule(thresholds=th))
        result = det.evaluate(rec, terms)
        m = matching.match(rec.t, result.alarm, result.fault != "", episode.contacts)
        onsets = [c.onset for c in episode.contacts if c.collision]
        out[name] = list(zip(onsets, m.delay_ms, strict=True))
    return out


@pytest.mark.parametrize("contacts", ["transient", "quasi_static"])
@pytest.mark.parametrize("name", ["keti7", "panda"])
def test_detection_delays_of_fast_physics_equal_reference(name, contacts):
    """Per collision (matched by onset), ROB's and BdDOB's detection delays on fast physics equal those on
    the fine-step reference within 1 ms, at thresholds calibrated on a collision-free reference run."""
    thresholds = _calibrated(name)
    detected = 0
    for seed in (1, 2, 3):
        error = DELAY_ERROR[name]
        scenario = Scenario(name, _task(name), "normal", error, "realistic", contacts, 2.0, seed, 0)
        fast, reference = _delays(scenario, "fast", thresholds), _delays(scenario, "reference", thresholds)
        for det in thresholds:
            assert len(fast[det]) == len(reference[det]), f"seed {seed}: other collisions"
            for (t_f, d_f), (t_r, d_r) in zip(fast[det], reference[det], strict=True):
                where = f"{det}, seed {seed}, collision at {t_r:.3f} s"
                assert t_f == pytest.approx(t_r, abs=1e-6), where
                assert (d_f is None) == (d_r is None), f"{where}: delay {d_f} ms fast, {d_r} ms reference"
                if d_r is not None:
                    assert abs(d_f - d_r) <= DELAY_TOLERANCE_MS + 1e-9, f"{where}: {d_f} vs {d_r} ms"
                    detected += 1
    assert detected >= 2
