"""Human-like contacts: the body model, the generator, and the physics of an impact."""

import dataclasses
import itertools

import mujoco
import numpy as np
import pytest

from bdob_gym import robots
from bdob_gym.contacts import (
    REGIONS,
    ContactDriver,
    ContactEvent,
    ContactSpec,
    preset,
    region,
    two_body_duration,
    two_body_peak_force,
)
from bdob_gym.robots.scene import build_scene
from bdob_gym.simulation.plant import Plant

LATERAL = np.array([1.0, 0.3, 0.2]) / np.linalg.norm([1.0, 0.3, 0.2])  # across the link, in its frame


def weightless(plant):
    """No gravity, and no gravity compensation of the body part (it would push without gravity)."""
    plant.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_GRAVITY
    plant.model.body_gravcomp[plant.scene.slots[0].body_id] = 0.0


def free_impact(robot_name, link, region_name, speed=0.3):
    """A part hits a free-floating arm (no gravity, no torque): the two-body situation of ISO/TS 15066."""
    plant = Plant(build_scene(robots.make(robot_name)))
    weightless(plant)
    robot = plant.robot
    plant.reset(robot.home)
    driver = ContactDriver(plant)
    event = ContactEvent(
        onset=0.0,
        kind="transient",
        region=region_name,
        link=link,
        direction=LATERAL,
        along=0.5,
        speed=speed,
        run_into=False,
        target_force=0.0,
        hold=0.0,
        stiffness=0.0,
        duration=0.5,
    )
    driver.start([event])
    forces = []
    for k in range(400):
        driver.before_step(k * 1e-3)
        plant.step(np.zeros(robot.dof), 10)
        driver.after_step((k + 1) * 1e-3)
        forces.append(plant.peak_contact_force)
    return driver.active, np.array(forces)


@pytest.mark.parametrize("robot_name,link", [("planar2", "link1"), ("keti7", "link4")])
@pytest.mark.parametrize("region_name", ["hand", "lower_arm", "chest"])
def test_free_impact_reproduces_the_two_body_model(robot_name, link, region_name):
    contact, forces = free_impact(robot_name, link, region_name)
    k = REGIONS[region_name].stiffness
    peak = two_body_peak_force(0.3, contact.mu, k)
    duration = two_body_duration(contact.mu, k)
    assert contact.peak_force == pytest.approx(peak, rel=0.25)
    measured = np.count_nonzero(forces > 0.01 * contact.peak_force) * 1e-3
    assert measured == pytest.approx(duration, rel=0.25, abs=1.5e-3)


def test_body_model_values_and_two_body_formulas():
    chest = region("chest")
    assert (chest.stiffness, chest.mass, chest.quasi_static_limit, chest.transient_limit) == (
        25000,
        40,
        140,
        280,
    )
    assert region("face").transient_limit == 65.0  # transient contact not permitted: the quasi-static limit
    hand = region("hand")
    mu = 1 / (1 / hand.mass + 1 / 10.0)
    assert two_body_duration(mu, hand.stiffness) == pytest.approx(np.pi * np.sqrt(mu / 75000))
    assert 0.005 < two_body_duration(mu, hand.stiffness) < 0.012  # "about 9 ms for a hand"
    with pytest.raises(ValueError, match="unknown body region 'elbow'"):
        region("elbow")


def test_schedule_is_seeded_and_follows_the_spec():
    spec = ContactSpec(rate_per_s=1.0, separation_s=0.5)
    links = ["link1", "link2", "link3"]
    a = spec.schedule(np.random.default_rng(4), 60.0, links)
    b = spec.schedule(np.random.default_rng(4), 60.0, links)
    assert [e.onset for e in a] == [e.onset for e in b] and len(a) > 15
    assert {e.kind for e in a} == {"transient", "push", "clamp", "guide"}
    for e, f in itertools.pairwise(a):
        assert f.onset >= e.onset + e.duration + 0.5
    assert all(e.region == "hand" for e in a if e.kind == "guide")
    fixed = ContactSpec(onsets=(1.005,), links=("link1",)).schedule(np.random.default_rng(0), 3.0, links)
    assert [(e.onset, e.link) for e in fixed] == [(1.005, "link1")]
    assert preset("off").schedule(np.random.default_rng(0), 10.0, links) == []


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"rate_per_s": -1.0}, "rate_per_s must be a non-negative"),
        ({"mix": {"kick": 1.0}}, "mix must give"),
        ({"regions": ("tail",)}, "unknown body region"),
        ({"human_speed_m_s": (0.5, 0.1)}, "human_speed_m_s must be a"),
        ({"run_into_share": 2.0}, "run_into_share"),
    ],
)
def test_bad_contact_spec_names_the_parameter(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ContactSpec(**kwargs)


@pytest.mark.parametrize("kind", ["push", "clamp", "guide"])
def test_quasi_static_contacts_reach_their_target_force(kind):
    plant = Plant(build_scene(robots.make("keti7")))
    weightless(plant)
    plant.reset(plant.robot.home)
    # a still, very stiff arm: hold it with a stiff joint spring
    plant.model.jnt_stiffness[: plant.robot.dof] = 1e5
    spec = ContactSpec(onsets=(0.0,), mix={kind: 1.0}, links=("link4",))
    # mid-link, away from the neighbouring links, so that the contact normal is the drive's axis
    event = dataclasses.replace(spec.schedule(np.random.default_rng(1), 10.0, ["link4"])[0], along=0.5)
    driver = ContactDriver(plant)
    driver.start([event])
    peak = 0.0
    for k in range(int(event.duration * 1000)):
        driver.before_step(k * 1e-3)
        plant.step(np.zeros(plant.robot.dof), 10)
        driver.after_step((k + 1) * 1e-3)
        peak = max(peak, plant.peak_contact_force)
    assert peak == pytest.approx(event.target_force, rel=0.2)
    if kind == "guide":
        assert peak < 25.0


# -- ground truth of the benchmark labels ------------------------------------------------------------------


def _recorded(robot_name, spec, steps, aim_at_base=False):
    """An open-loop episode of ``robot_name`` with the contacts of ``spec`` (ideal sensors, exact model, so
    that the recorded q is the true q); ``aim_at_base``: the driver aims at the fixed base geom."""
    from bdob_gym.benchmark import episodes
    from bdob_gym.envs.stop_signal import StopSignalEnv

    env = StopSignalEnv(
        robot_name, model_error="exact", sensors="ideal", contacts=spec, default_steps=steps, physics="fast"
    )
    if aim_at_base:
        model, scene = env.sim.plant.model, env.sim.scene
        moving = set(int(b) for b in scene.link_body_ids)
        base = [int(g) for g in scene.robot_geom_ids if int(model.geom_bodyid[g]) not in moving]
        env.driver.link_geoms = {model.body(int(model.geom_bodyid[base[0]])).name: base}
    episode = episodes.run_env(env, seed=3)
    return env, episode


def test_a_part_against_the_fixed_base_is_base_only_with_no_true_torque():
    spec = ContactSpec(onsets=(0.2,), mix={"transient": 1.0}, run_into_share=0.0, human_speed_m_s=(0.3, 0.3))
    env, episode = _recorded("panda", spec, 500, aim_at_base=True)
    (contact,) = episode.contacts
    assert contact.base_only and contact.link == "base" and contact.bodies == ("base",)
    assert contact.peak_force > 10.0
    assert np.abs(episode.tau_ext).max() == 0.0 and max(contact.tau_ext_peak) == 0.0
    env.close()


def _push_on(link):
    return ContactSpec(
        onsets=(0.1,),
        mix={"push": 1.0},
        links=(link,),
        regions=("hand",),
        push_speed_m_s=(0.1, 0.1),
        hold_s=(0.2, 0.2),
    )


def test_a_part_touching_one_link_is_labelled_with_that_link_and_its_tau_ext_is_jt_f():
    env, episode = _recorded("keti7", _push_on("link4"), 700)
    (contact,) = episode.contacts
    assert contact.intended_link == "link4" and contact.link == "link4" and contact.bodies == ("link4",)
    assert not contact.base_only and contact.peak_force > 50.0
    model = env.sim.plant.model
    data = mujoco.MjData(model)
    scene, jacp = env.sim.scene, np.zeros((3, model.nv))
    rec, body = episode.recording, model.body("link4").id
    # Contact.force is the force at a control step's peak physics step and tau_ext is sampled at its end:
    # during the hold they differ by a scale of a few per cent (the direction, the contact normal, and the
    # point stay), so tau_ext is J^T F up to that one scale, which is checked on its own.
    index = np.searchsorted(rec.t, contact.force_t)
    hold = np.flatnonzero(contact.force_n > 0.9 * contact.peak_force)
    assert len(hold) > 20
    worst = 0.0
    for j in hold:
        data.qpos[scene.qpos_adr] = rec.q[index[j]]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_jac(model, data, jacp, None, contact.point[j], body)
        expected = jacp[:, scene.dof_adr].T @ contact.force[j]
        measured = episode.tau_ext[index[j]]
        scale = float(measured @ expected / (expected @ expected))
        assert scale == pytest.approx(1.0, abs=0.05)
        worst = max(worst, np.abs(measured - scale * expected).max() / np.abs(expected).max())
    assert worst < 5e-4, worst  # the arm moves between the peak physics step and the sample
    env.close()


def test_aimed_contacts_touch_the_intended_link_alone():
    """A chest (a 15 cm sphere) against every link of the Panda: the part is placed clear of the other
    geoms, so the physics labels the intended link."""
    plant = Plant(build_scene(robots.make("panda")))
    plant.reset(plant.robot.home)
    driver = ContactDriver(plant)
    spec = ContactSpec(onsets=(0.0,), mix={"transient": 1.0}, regions=("chest",), run_into_share=0.0)
    for i, link in enumerate(driver.links):
        event = spec.schedule(np.random.default_rng(i), 1.0, [link])[0]
        driver.start([event])
        driver.before_step(0.0)
        contact = driver.active
        assert contact.aim_clearance >= 0.02, link
        again = ContactDriver(plant)
        again.start([event])
        again.before_step(0.0)  # the same event is placed at the same point: aiming is deterministic
        np.testing.assert_array_equal(again.active.point, contact.point)
