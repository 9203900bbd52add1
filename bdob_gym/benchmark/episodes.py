"""Running one benchmark scenario: recorded once open-loop (nobody stops the arm), or closed-loop with a
detector stopping it. Both go through `StopSignalEnv`, so the benchmark scores what the environments
simulate."""

from __future__ import annotations

import bisect
import copy
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bdob_gym import reactions
from bdob_gym.benchmark import backends
from bdob_gym.benchmark.suites import Scenario, contact_spec
from bdob_gym.detectors.base import Detector
from bdob_gym.envs.policy import DetectorPolicy
from bdob_gym.envs.stop_signal import StopSignalEnv
from bdob_gym.nominal import NominalModel
from bdob_gym.robots import catalogue
from bdob_gym.robots.robot import Robot
from bdob_gym.simulation.plant import restore_attributes, saved_attributes
from bdob_gym.truth import Contact, Episode, Recording


def make_env(scenario: Scenario, physics: str = "fast", reaction: str | None = None) -> StopSignalEnv:
    """The environment of ``scenario``; ``reaction``: its stop reaction (default ``brake_hold``)."""
    return StopSignalEnv(
        scenario.robot,
        task=scenario.task,
        speed=scenario.speed,
        model_error=scenario.model_error,
        sensors=scenario.sensors,
        contacts=contact_spec(scenario.contacts),
        default_steps=round(scenario.duration_s / 1e-3),
        hold_after_stop_s=math.inf,  # a stopped arm stays in the episode: later contacts still count
        physics=physics,
        reaction=reaction or reactions.DEFAULT,
    )


def robot_and_nominal(scenario: Scenario) -> tuple[Robot, NominalModel]:
    """The arm and the nominal model that the detectors of ``scenario`` use."""
    backend = backends.for_task(scenario.task)
    if backend is not None:
        return backend.robot_and_nominal(scenario)
    robot = catalogue.make(scenario.robot)
    return robot, NominalModel(robot)


def run(
    scenario: Scenario,
    policy: DetectorPolicy | None = None,
    physics: str = "fast",
    reaction: str | None = None,
) -> Episode:
    """Run ``scenario``; with ``policy`` its detector stops the arm (closed loop) with ``reaction`` (default
    ``brake_hold``), fed the detector's estimate. ``physics``: ``"fast"`` (coarse steps away from
    contacts, compiled) or ``"reference"`` (fine steps throughout)."""
    backend = backends.for_task(scenario.task)
    if backend is not None:  # e.g. robosuite, recorded at its own physics rate
        if reaction is not None:
            raise ValueError(f"task {scenario.task!r}: its backend keeps its own stop, reaction must be None")
        return backend.run(scenario, None if policy is None else policy.detector)
    env = make_env(scenario, physics, reaction)
    episode = run_env(env, scenario.seed, scenario.plant_seed, policy)
    env.close()
    return episode


class _Recorder:
    """The arrays of one episode and the labels of its contacts, filled step by step."""

    def __init__(self, env: StopSignalEnv, steps: int) -> None:
        n = env.robot.dof
        self.env, self.n = env, n
        self.t = np.arange(steps + 1) * env.sim.control_dt
        self.arrays = {
            k: np.zeros((steps + 1, n)) for k in ("q", "dq", "tau", "tau_cmd", "true_q", "true_dq")
        }
        self.tau_ext = np.zeros((steps + 1, n))
        self.fault = np.zeros(steps + 1, dtype=bool)
        self.touching: dict[int, dict] = {}

    def store(self, k: int, obs: np.ndarray, info: dict) -> None:
        n, a = self.n, self.arrays
        self.t[k] = info["t"]
        a["q"][k], a["dq"][k] = obs[:n], obs[n : 2 * n]
        a["tau"][k], a["tau_cmd"][k] = obs[2 * n : 3 * n], obs[3 * n : 4 * n]
        self.fault[k] = bool(info["sensor_faults"])
        self.tau_ext[k] = info["tau_ext"]
        if not info["contact"]:
            return
        active, plant = self.env.driver.active, self.env.sim.plant
        entry = self._entry(active, plant)
        entry["t"].append(info["t"])
        entry["f"].append(info["contact_force_peak"])
        entry["point"].append(plant.step_point.copy())
        entry["force"].append(plant.step_force.copy())
        entry["tau_ext"].append(np.abs(info["tau_ext"]))
        for body, impulse in plant.step_impulse.items():
            entry["impulse"][body] = entry["impulse"].get(body, 0.0) + impulse
        if entry["speed"] is None:
            entry["speed"] = plant.approach_speed

    def _entry(self, active, plant) -> dict:
        """The labels gathered so far of contact ``active`` (a new, empty record at its first touch)."""
        return self.touching.setdefault(
            id(active),
            {
                "active": active,
                "t": [],
                "f": [],
                "point": [],
                "force": [],
                "impulse": {},
                "tau_ext": [],
                "speed": plant.approach_speed,
            },
        )

    def store_block(self, labels: dict[str, np.ndarray]) -> None:
        """The contact labels of a compiled block of steps (`StopSignalEnv.advance_contact`), as `store`
        keeps them step by step; the samples and ``tau_ext`` are already in place."""
        touching = np.flatnonzero(labels["peak"] > 0)
        if not len(touching):
            return
        active, plant = self.env.driver.active, self.env.sim.plant
        entry = self._entry(active, plant)
        rows = touching + round(labels["t"][0] / self.env.sim.control_dt)
        entry["t"].extend(float(t) for t in labels["t"][touching])
        entry["f"].extend(float(f) for f in labels["peak"][touching])
        entry["point"].extend(labels["point"][touching])
        entry["force"].extend(labels["force"][touching])
        entry["tau_ext"].extend(np.abs(self.tau_ext[rows]))
        impulse = entry["impulse"]
        for j in touching:
            for body in labels["order"][j]:
                if body < 0:
                    break
                body = int(body)
                impulse[body] = impulse.get(body, 0.0) + float(labels["impulse"][j, body])
        if entry["speed"] is None:
            entry["speed"] = plant.approach_speed

    def contacts(self) -> tuple[Contact, ...]:
        model = self.env.sim.plant.model
        moving = set(int(b) for b in self.env.sim.scene.link_body_ids)

        def name(body: int) -> str:
            return model.body(body).name if body in moving else "base"

        out = []
        for e in sorted(self.touching.values(), key=lambda e: e["t"][0]):
            event = e["active"].event
            impulse = e["impulse"]
            bodies = sorted(impulse, key=lambda b: -impulse[b])
            speed = e["speed"]
            out.append(
                Contact(
                    kind=event.kind,
                    region=event.region,
                    link=name(bodies[0]) if bodies else event.link,
                    onset=float(e["t"][0]),
                    end=float(e["t"][-1]),
                    peak_force=float(max(e["f"])),
                    limit=event.force_limit,
                    collision=event.is_collision,
                    intended_link=event.link,
                    bodies=tuple(dict.fromkeys(name(b) for b in bodies)),
                    base_only=bool(bodies) and all(b not in moving for b in bodies),
                    tau_ext_peak=tuple(float(v) for v in np.max(e["tau_ext"], axis=0)),
                    speed=float("nan") if speed is None or event.kind != "transient" else float(speed),
                    force_t=np.array(e["t"]),
                    force_n=np.array(e["f"]),
                    impulse_ns=float(sum(impulse.values())),
                    point=np.array(e["point"]),
                    force=np.array(e["force"]),
                )
            )
        return tuple(out)

    def episode(self, end: int, stop_time: float | None) -> Episode:
        a = self.arrays
        return Episode(
            recording=Recording(
                t=self.t[:end],
                q=a["q"][:end],
                dq=a["dq"][:end],
                tau=a["tau"][:end],
                tau_cmd=a["tau_cmd"][:end],
            ),
            contacts=self.contacts(),
            sensor_fault=self.fault[:end],
            stop_time=stop_time,
            tau_ext=self.tau_ext[:end],
            faults=tuple(f for f in self.env.sim.sensors.fault_spans() if f[2] <= self.t[end - 1]),
        )


def _entry_copy(entry: dict) -> dict:
    """A recorder's labels of one contact, with its lists and its impulse dict copied."""
    return {k: type(v)(v) if isinstance(v, (list, dict)) else v for k, v in entry.items()}


@dataclass
class _Snapshot:
    """An episode's state right after one sample, to branch from (`_branch`): the environment's, the
    contact driver's and the simulation's changing state (`ArmSimulation.save_state`), and the labels of
    the contacts so far. ``recorder`` is the run that took it: its rows up to that sample are final."""

    env: dict
    driver: dict
    active: object
    active_key: int | None
    sim: tuple
    touching: dict
    recorder: _Recorder


def _snapshot(env: StopSignalEnv, rec: _Recorder) -> _Snapshot:
    driver = env.driver
    return _Snapshot(
        env=saved_attributes(env, skip=("sim", "driver")),
        driver=saved_attributes(driver, skip=("plant", "active")),
        active=copy.copy(driver.active),
        active_key=id(driver.active) if id(driver.active) in rec.touching else None,
        sim=env.sim.save_state(),
        touching={key: _entry_copy(e) for key, e in rec.touching.items()},
        recorder=rec,
    )


def _branch(env: StopSignalEnv, snap: _Snapshot) -> _Recorder:
    """Put ``env`` back in the state of ``snap`` (its own environment) and return a recorder holding the
    samples up to it; the snapshot stays reusable."""
    restore_attributes(env, snap.env)
    restore_attributes(env.driver, snap.driver)
    env.driver.active = active = copy.copy(snap.active)
    env.sim.restore_state(snap.sim)
    rec = copy.copy(snap.recorder)
    rec.t, rec.tau_ext, rec.fault = rec.t.copy(), rec.tau_ext.copy(), rec.fault.copy()
    rec.arrays = {k: v.copy() for k, v in rec.arrays.items()}
    rec.touching = {}
    for key, entry in snap.touching.items():
        entry = _entry_copy(entry)
        if key == snap.active_key:  # the contact in progress: its labels follow the driver's copy
            key, entry["active"] = id(active), active
        rec.touching[key] = entry
    return rec


def run_env(
    env: StopSignalEnv,
    seed: int,
    plant_seed: int | None = None,
    policy: DetectorPolicy | None = None,
    *,
    stop_index: int | None = None,
    snapshots: dict[int, object] | None = None,
) -> Episode:
    """One episode of ``env`` (its ``default_steps`` long) from ``seed`` on the robot ``plant_seed``.

    Open loop (no ``policy``), the free stretches between contacts run compiled (`StopSignalEnv.
    advance_free`). ``stop_index``: stop the arm from the step after that sample on (latched), as a
    detector whose first alarm is there would. ``snapshots``: keys are sample indices; each value is
    replaced by a snapshot of the episode's state right after that sample (for `closed_loops`)."""
    obs, info = env.reset(seed=seed, options={"plant_seed": plant_seed} if plant_seed is not None else None)
    steps = env.default_steps
    rec = _Recorder(env, steps)
    rec.store(0, obs, info)
    action = 0
    if policy is not None:
        action = policy.reset(obs)
        env.reaction_estimate = policy.estimate
    return _continue(env, rec, 0, steps, obs, action, policy, stop_index, snapshots)


def _continue(env, rec, k0, steps, obs, action, policy, stop_index, snapshots, follow=None) -> Episode:
    """Run ``env`` on from sample ``k0`` of ``rec`` (see `run_env`); ``follow``: a `_Follower` whose
    detector runs online from the stop on and feeds ``env.reaction_estimate``."""
    wanted = sorted(snapshots) if snapshots else []
    k = k0
    if snapshots is not None and k0 in snapshots and snapshots[k0] is None:
        snapshots[k0] = _snapshot(env, rec)
    while k < steps:
        stopped = stop_index is not None and k > stop_index
        if stopped and env.driver.active is None and not env.driver.events:
            break  # closed loop: every contact is over, the rest of the episode cannot change its scores
        if policy is None and (stop_index is None or k < stop_index or stopped):
            # before the stop, or after it (an arm already stopped steps alike with action 0 or 1)
            limit = steps - k
            if stop_index is not None and k < stop_index:
                limit = min(limit, stop_index - k)
            for w in wanted:
                if w > k:
                    limit = min(limit, w - k)
                    break
            m = env.free_steps(limit)
            if m > 0:
                env.advance_free(m, rec.arrays, k + 1)
                k += m
                rec.t[k - m + 1 : k + 1] = np.arange(k - m + 1, k + 1) * env.sim.control_dt
                rec.tau_ext[k - m + 1 : k + 1] = 0.0
                if snapshots is not None and k in snapshots and snapshots[k] is None:
                    snapshots[k] = _snapshot(env, rec)
                continue
            m = env.contact_steps(limit)
            if m > 0:
                rec.t[k + 1 : k + m + 1] = np.arange(k + 1, k + m + 1) * env.sim.control_dt
                labels = env.advance_contact(m, {**rec.arrays, "tau_ext": rec.tau_ext}, k + 1)
                rec.store_block(labels)
                k += m
                if snapshots is not None and k in snapshots and snapshots[k] is None:
                    snapshots[k] = _snapshot(env, rec)
                continue
        if stop_index is not None and k >= stop_index:
            action = 1
            if follow is not None:
                env.reaction_estimate = follow.estimate(rec, k)
        obs, _, _, _, info = env.step(action)
        k += 1
        rec.store(k, obs, info)
        if snapshots is not None and k in snapshots and snapshots[k] is None:
            snapshots[k] = _snapshot(env, rec)
        if policy is not None:
            action = policy(obs)
            env.reaction_estimate = policy.estimate
        if policy is not None and env.driver.active is None and not env.driver.events:
            break  # closed loop: every contact is over, the rest of the episode cannot change its scores
    return rec.episode(k + 1, env.stop_time)


class _Follower:
    """A detector run online along a closed loop for a reaction that follows its estimate: `estimate`
    brings it up to a sample of the recording (from where it stands, or from sample 0) and returns its
    per-joint estimate there (`DetectorPolicy.estimate`), or None.

    The detector runs inside a `DetectorPolicy` fed the samples as the environment's observations, so
    that it sees the time stamps the online closed loop gives it (`closed_loop`): the policy rebuilds
    them by summing the observation's ``dt``, which differs in the last bits from the recording's
    ``k dt``, and the detector's step ``t - t_prev`` with them."""

    def __init__(self, detector: Detector) -> None:
        self.policy, self.at = DetectorPolicy(detector), None

    def estimate(self, rec: _Recorder, k: int) -> np.ndarray | None:
        a, dt, policy = rec.arrays, rec.env.sim.control_dt, self.policy

        def obs(j: int) -> np.ndarray:  # what `StopSignalEnv` observes at sample j
            return np.concatenate([a["q"][j], a["dq"][j], a["tau"][j], a["tau_cmd"][j], [dt]])

        if self.at is None:
            policy.reset(obs(0))
            self.at = 0
        for j in range(self.at + 1, k + 1):
            policy(obs(j))
        self.at = max(self.at, k)
        return policy.estimate


def closed_loop(
    scenario: Scenario, detector: Detector, physics: str = "fast", reaction: str | None = None
) -> Episode:
    """The scenario with ``detector`` stopping the arm on its first alarm, with ``reaction``."""
    return run(scenario, DetectorPolicy(detector), physics, reaction)


SNAPSHOT_EVERY_S = 0.05
"""Spacing of the snapshots a `Branching` recording keeps, s: a branch runs at most this long open loop
from its snapshot to its stop."""


class Branching:
    """An open-loop episode recorded once with snapshots of its state every `SNAPSHOT_EVERY_S`, from which
    closed loops branch (`closed_loops`) without recording it again.

    A branch to a stop after sample k puts the environment back in the last snapshot at or before k
    (`_branch`) and runs from there: open loop to k, then stopped. Compiled and stepped stretches give the
    same samples bit for bit wherever they start and end, so the branch equals a rerun from t = 0 with the
    stop (tested)."""

    def __init__(self, scenario: Scenario, physics: str = "fast") -> None:
        if backends.name_of(scenario.task) is not None:
            raise ValueError(
                f"task {scenario.task!r}: closed loops branch in bdob-gym's own environments only"
            )
        self.env = env = make_env(scenario, physics)
        every = max(1, round(SNAPSHOT_EVERY_S / env.sim.control_dt))
        self._snapshots: dict[int, object] = dict.fromkeys(range(0, env.default_steps, every))
        self.episode = run_env(env, scenario.seed, scenario.plant_seed, snapshots=self._snapshots)

    def closed_loops(
        self,
        stop_index: dict[str, int | None],
        reaction: str | None = None,
        follow: Callable[[str], Detector] | None = None,
    ) -> dict[str, Episode]:
        """For each name, the episode in which the arm is stopped from the step after sample
        ``stop_index[name]`` on (latched): a detector's closed loop, since its first alarm is the same in
        open and closed loop. ``None``: never alarmed, the open-loop episode. Names with the same stop
        share one branch.

        ``reaction``: the stop reaction (a `bdob_gym.reactions` name; default the environment's,
        ``brake_hold``). A reaction that follows the detector's estimate (``follows_estimate``) needs
        ``follow``: ``follow(name)`` makes the named detector, which then runs online through the branch
        (from t = 0 on the recorded samples, then on the closed loop's) and feeds ``reaction_estimate``."""
        env, last = self.env, len(self.episode.recording.t) - 1
        follows = False
        if reaction is not None:
            follows = reactions.reaction_class(reaction).follows_estimate
            if follows and follow is None:
                raise ValueError(f"reaction {reaction!r} follows the detector's estimate: pass follow")
        taken = sorted(k for k in self._snapshots if self._snapshots[k] is not None)
        runs: dict[tuple, Episode] = {}
        out: dict[str, Episode] = {}
        for name, k in stop_index.items():
            if k is None or k >= last:
                out[name] = self.episode
                continue
            key = (k, name if follows else None)
            if key not in runs:
                start = taken[bisect.bisect_right(taken, k) - 1]
                rec = _branch(env, self._snapshots[start])
                if reaction is not None:
                    env.sim.controller.set_reaction(reaction)
                follower = _Follower(follow(name)) if follows else None
                runs[key] = _continue(env, rec, start, env.default_steps, None, 0, None, k, None, follower)
            out[name] = runs[key]
        return out

    def close(self) -> None:
        self.env.close()


def closed_loops(
    scenario: Scenario, stop_index: dict[str, int | None], physics: str = "fast"
) -> dict[str, Episode]:
    """`Branching.closed_loops` of ``scenario``'s open loop, recorded for it."""
    branching = Branching(scenario, physics)
    try:
        return branching.closed_loops(stop_index)
    finally:
        branching.close()
