"""Stop reactions: torque limits, the stiff hold, the reflex yielding to a push, the retreat lowering a
clamp force, parameter validation and the registry."""

import math
from dataclasses import dataclass

import numpy as np
import pytest

from bdob_gym import detectors, reactions, tasks
from bdob_gym.contacts import ContactSpec
from bdob_gym.envs.policy import DetectorPolicy
from bdob_gym.envs.stop_signal import StopSignalEnv
from bdob_gym.reactions import Reaction
from bdob_gym.robots import catalogue
from bdob_gym.simulation import ArmSimulation

HOLD_DRIFT_RAD = 2e-4  # brake_hold, 1 s after standstill (measured about 1.3e-5 on keti7 and panda)


def _sim(robot, reaction, task="paper_cycle"):
    r = catalogue.make(robot)
    trajectory = tasks.paper_cycle(r, "normal") if task == "paper_cycle" else tasks.hold(r)
    sim = ArmSimulation(
        r,
        model_error="moderate",
        sensors="realistic",
        trajectory=trajectory,
        reaction=reaction,
        physics="fast",
    )
    detector = detectors.make("rob", r)
    s = sim.reset(seed=1)
    detector.reset(0.0, s.signals.q, s.signals.dq, s.signals.tau)
    return sim, detector


def _step(sim, detector, stop, estimate):
    s = sim.step(stop=stop, estimate=estimate)
    out = detector.update(s.signals.t, s.signals.q, s.signals.dq, s.signals.tau, s.signals.tau_cmd)
    return s, out.signal


@pytest.mark.parametrize("robot", ["keti7", "panda"])
@pytest.mark.parametrize("name", reactions.names())
def test_every_reaction_stays_within_the_torque_limits_on_a_moving_arm(robot, name):
    sim, detector = _sim(robot, name)
    estimate = None
    for _ in range(1000):  # mid-move, at speed
        s, estimate = _step(sim, detector, False, estimate)
    assert np.max(np.abs(s.truth.dq)) > 0.3
    worst = 0.0
    for _ in range(800):
        s, estimate = _step(sim, detector, True, estimate)
        worst = max(worst, float(np.max(np.abs(s.signals.tau_cmd) / sim.robot.tau_max)))
        assert np.all(np.isfinite(s.signals.tau_cmd))
    assert worst <= 1.0 + 1e-12
    assert sim.controller.active.name == name


@pytest.mark.parametrize("robot", ["keti7", "panda"])
def test_the_stiff_stop_holds_after_standstill(robot):
    sim, _ = _sim(robot, "brake_hold")
    for _ in range(1000):
        sim.step()
    for _ in range(300):  # 0.2 s braking and 0.1 s settling
        s = sim.step(stop=True)
    q_still = s.truth.q.copy()
    drift = 0.0
    for _ in range(1000):
        s = sim.step(stop=True)
        drift = max(drift, float(np.max(np.abs(s.truth.q - q_still))))
    assert drift < HOLD_DRIFT_RAD


def _push_displacement(robot, name, force, **params):
    """Displacement (m) along a constant push on the second-last link of an arm stopped at rest."""
    sim, detector = _sim(robot, reactions.make(name, robot, **params), task="hold")
    estimate = None
    for _ in range(200):
        _, estimate = _step(sim, detector, False, estimate)
    body = int(sim.scene.link_body_ids[-2])
    data = sim.plant.data
    start = data.xipos[body].copy()
    for k in range(400):
        if k == 20:  # after the stop began, a constant 3-D force at the link's centre of mass
            sim.plant.apply_force(body, data.xipos[body].copy(), force)
        _, estimate = _step(sim, detector, True, estimate)
    return float((data.xipos[body] - start) @ (force / np.linalg.norm(force)))


@pytest.mark.parametrize("robot", ["keti7", "panda"])
def test_the_reflex_yields_to_a_constant_push(robot):
    force = np.array(
        [30.0, 30.0, 0.0]
    )  # horizontal: keti7 at home is upright, a vertical force loads its base
    stiff = _push_displacement(robot, "brake_hold", force)
    for mode in ("gravity", "torque"):
        moved = _push_displacement(robot, "reflex", force, mode=mode, time_limit_s=1.0)
        assert moved > 0.02, mode  # at least 2 cm along the push within 0.4 s
        assert moved > 10 * abs(stiff)
    assert abs(stiff) < 2e-3


def _clamp_force_after_stop(name, seed):
    """Contact force 0.5 s after a stop 20 ms after a clamp's first touch (keti7), or None without touch."""
    spec = ContactSpec(
        onsets=(0.5,), mix={"clamp": 1.0}, hold_s=(1.5, 1.5), clamp_force=(1.0, 1.5), links=("link3",)
    )
    env = StopSignalEnv(
        "keti7",
        model_error="moderate",
        contacts=spec,
        reaction=name,
        hold_after_stop_s=math.inf,
        physics="fast",
    )
    policy = DetectorPolicy(detectors.make("rob", env.robot))
    obs, info = env.reset(seed=seed)
    policy.reset(obs)
    t_stop = None
    for _ in range(2000):
        policy(obs)
        env.reaction_estimate = policy.estimate
        obs, _, _, _, info = env.step(int(t_stop is not None and info["t"] >= t_stop))
        if t_stop is None and info["contact_force_peak"] > 0:
            t_stop = info["t"] + 0.02
        if t_stop is not None and info["t"] >= t_stop + 0.5:
            return info["contact_force_peak"]
    return None


def test_the_retreat_lowers_a_clamp_force_against_the_stiff_stop():
    pairs = []
    for seed in range(6):
        stiff = _clamp_force_after_stop("brake_hold", seed)
        if stiff is not None and stiff > 20.0:  # a clamp that the stiff stop keeps clamped
            pairs.append((stiff, _clamp_force_after_stop("retreat", seed)))
        if len(pairs) == 2:
            break
    assert pairs, "no clamp held by the stiff stop"
    for stiff, retreat in pairs:
        assert retreat < 0.5 * stiff


@pytest.mark.parametrize(
    ("name", "params", "message"),
    [
        ("brake_hold", {"stop_time_s": 0.0}, "brake_hold: stop_time_s"),
        ("brake_hold", {"omega_n": float("nan")}, "brake_hold: omega_n"),
        ("cat0", {"brake_torque_ratio": 1.5}, "cat0: brake_torque_ratio"),
        ("cat0", {"engage_s": -0.01}, "cat0: engage_s"),
        ("cat2", {"omega_n": -1.0}, "cat2: omega_n"),
        ("reflex", {"mode": "float"}, "reflex: mode"),
        ("reflex", {"gain": "1"}, "reflex: gain"),
        ("retreat", {"v_max": 0.0}, "retreat: v_max"),
        ("retreat", {"deadband": -1.0}, "retreat: deadband"),
        ("compliant_hold", {"stiffness_per_rad": math.inf}, "compliant_hold: stiffness_per_rad"),
    ],
)
def test_bad_parameters_are_refused_at_construction_by_name(name, params, message):
    with pytest.raises(ValueError, match=message):
        reactions.make(name, "panda", **params)


class _Limp(Reaction):
    name = "limp"

    @dataclass(frozen=True)
    class Params:
        pass

    def _torque(self, t, terms, estimate):
        return np.full(self.robot.dof, 1e6)  # far over the limits: the base class clips


def test_registry_names_make_and_module_paths():
    assert reactions.names()[:6] == ["brake_hold", "cat0", "cat2", "reflex", "retreat", "compliant_hold"]
    for name in reactions.names():
        reaction = reactions.make(name, "keti7")
        assert reaction.name == name and reaction.__doc__ and "Law" in reaction.__doc__
    with pytest.raises(ValueError, match="unknown reaction name 'stomp'"):
        reactions.make("stomp", "keti7")
    with pytest.raises(ValueError, match="unknown parameter.*gian.*for reaction 'reflex'"):
        reactions.make("reflex", "keti7", gian=2.0)
    with pytest.raises(ValueError, match="not a bdob_gym.reactions.Reaction subclass"):
        reactions.make("bdob_gym.control:Controller", "keti7")
    limp = reactions.make("tests.test_reactions:_Limp", "keti7")
    sim = ArmSimulation("keti7", reaction=limp)
    sim.reset(seed=0)
    s = sim.step(stop=True)
    s = sim.step()
    np.testing.assert_array_equal(s.signals.tau_cmd, sim.robot.tau_max)
    with pytest.raises(ValueError, match="reaction must be"):
        ArmSimulation("keti7", reaction=3)
    with pytest.raises(ValueError, match="built for 7 joints"):
        ArmSimulation("planar2", reaction=limp)


def test_a_bad_estimate_is_dropped_and_each_stop_gets_a_fresh_reaction():
    sim = ArmSimulation("keti7", reaction="reflex")
    sim.reset(seed=0)
    s = sim.step(stop=True, estimate=np.full(7, np.nan))
    s = sim.step(estimate=np.ones(3))
    assert np.all(np.isfinite(s.signals.tau_cmd))
    first = sim.controller.active
    assert first is not sim.controller.reaction
    sim.reset(seed=0)
    sim.step(stop=True)
    assert sim.controller.active is not first
