"""Stop-signal environments: an arm does its task while a person touches or hits it; the agent decides,
every control step, whether to stop the arm.

This is what the benchmark runs. The agent is a collision detector (through `DetectorPolicy`) or a learned
policy; it sees exactly what a detector sees.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from bdob_gym import contacts as contacts_mod
from bdob_gym import tasks
from bdob_gym.contacts import ContactDriver, ContactSpec
from bdob_gym.envs.ledger import SafetyLedger
from bdob_gym.envs.rendering import ArmRenderer, check_render_mode
from bdob_gym.reactions import Reaction
from bdob_gym.robots import catalogue
from bdob_gym.robots.robot import Robot
from bdob_gym.simulation import ArmSimulation, Sample
from bdob_gym.simulation.model_error import ModelErrorSpec
from bdob_gym.simulation.sensors import SensorSpec

DEFAULT_STEPS = 8000
# the keys `reset` accepts in ``options`` (`reset_options`)
RESET_OPTIONS = ("plant_seed",)


def split_observation(obs: np.ndarray, dof: int) -> dict[str, Any]:
    """The named parts of a stop-signal observation: ``q``, ``dq``, ``tau``, ``tau_cmd`` (n each), ``dt``."""
    n = dof
    return {
        "q": obs[:n],
        "dq": obs[n : 2 * n],
        "tau": obs[2 * n : 3 * n],
        "tau_cmd": obs[3 * n : 4 * n],
        "dt": float(obs[4 * n]),
    }


def reset_options(options: dict | None, known: tuple[str, ...] = RESET_OPTIONS) -> dict[str, Any]:
    """The ``options`` of a ``reset``, checked before anything is drawn: None or a dict whose keys are all in
    ``known`` (a typo such as ``plant_sed`` would otherwise be ignored silently). ``plant_seed`` is None or a
    non-negative integer (numpy integers accepted and returned as ``int``; bools refused, as a flag is not a
    seed). A bad key or value is a ValueError naming it."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"options must be a dict (or None), got {type(options).__name__}")
    for key in options:
        if key not in known:
            raise ValueError(f"unknown reset option {key!r}; known: {', '.join(known)}")
    checked = dict(options)
    seed = checked.get("plant_seed")
    if seed is not None:
        if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f'options["plant_seed"] must be a non-negative integer (or None), got {seed!r}')
        checked["plant_seed"] = int(seed)
    return checked


def stop_flag(action: Any) -> bool:
    """The stop-signal ``action`` as a flag: exactly 0 or 1, as ``Discrete(2)`` holds them (a Python or numpy
    integer or bool, or a 0-d array of one). Anything else (2, 0.5, 1.0, NaN, inf, None, a complex number, a
    1-element array) is a ValueError: a cast would turn NaN or 0.5 into a decision nobody made."""
    value = action[()] if isinstance(action, np.ndarray) and action.ndim == 0 else action
    if isinstance(value, (int, np.integer, np.bool_)) and (value == 0 or value == 1):
        return bool(value)
    raise ValueError(f"action must be 0 or 1, got {action!r} ({type(action).__name__})")


class StopSignalEnv(gym.Env):
    """A simulated arm with a wrong nominal model, imperfect sensors and random human-like contacts.

    ## Description
    The true plant (MuJoCo, with the model error) follows its task under a controller that knows only the
    nominal model (computed torque), at ``control_dt`` (1 ms) with physics at ``physics_dt`` (0.1 ms). A
    person's body parts touch the arm at random (`bdob_gym.contacts`): transient impacts, quasi-static
    pushes and clamps (collisions) and guiding contacts (interaction). The agent stops the arm.

    ## Observation
    ``Box(4n + 1)``, float64, what a joint-torque-sensing controller has at the step: ``[q (rad), q' (rad/s),
    tau (N m, measured, acting over the last step), tau_cmd (N m, commanded for the last step), dt (s)]``
    (`split_observation` names them). Sensor faults may put NaN in it (sensors preset ``faulty``).

    ## Action
    ``Discrete(2)``: 0 continue, 1 stop (a Python or numpy integer or bool, or a 0-d array of one; any other
    value, 1.0 and NaN included, is a ValueError: `stop_flag`). A stop latches and starts the stop
    ``reaction`` (default ``brake_hold``: the arm brakes to standstill within ``stop_time_s`` under its
    torque limits and holds; `bdob_gym.reactions`). Reactions that follow the detector's external-torque
    estimate read ``reaction_estimate`` (N m per joint, None by default), which an agent with a detector
    may set before each step (`bdob_gym.envs.policy.DetectorPolicy.estimate`).

    ## Reward
    ``r = progress - w_force * force_excess - w_false_stop * false_stop``: ``progress`` is the task time
    advanced in the step in seconds (``dt`` while the arm works, 0 once stopped); ``force_excess`` is the
    peak contact force of the step above the body region's ISO/TS 15066 limit, relative to that limit
    (transient limit for an impact, quasi-static otherwise); ``false_stop`` is 1 at the step in which a
    stop starts without a collision in contact or within the last ``false_stop_window_s``.

    ## Costs (``info``)
    ``cost`` = ``cost_force_excess`` + ``cost_false_stop`` (the same terms, unweighted), and
    ``cost_interaction_stop`` (1 when a stop starts during an intended guiding contact): the safety ledger
    that every environment family keeps alike (`bdob_gym.envs.ledger.SafetyLedger`, ``env.ledger``; its
    `totals` count the episode's stops, false stops and collisions).

    ## Labels (``info``, ground truth for scoring only)
    ``contact`` (a body part touches), ``collision`` (a collision type touches), ``interaction`` (a guiding
    contact touches), ``contact_kind``, ``body_region``, ``link``, ``contact_force`` (3, N, world frame, end
    of step), ``contact_force_peak`` (N, over the physics substeps of the step), ``force_limit`` (N),
    ``tau_ext`` (n, N m), ``contact_onset`` (s, first touch of the current contact, None if none),
    ``stopped``, ``stop_time`` (s, None before a stop), ``sensor_faults`` (kinds active), ``t`` (s).

    ## Reset options
    ``options={"plant_seed": k}`` draws the robot itself (model error, sensor offsets) from ``k`` instead of
    the episode seed: several episodes on the same physical robot, as calibration needs. ``k`` is a
    non-negative integer (None: the episode seed); any other key is a ValueError naming it
    (`reset_options`).

    ## Episode end
    Terminated once the arm has been stopped for ``hold_after_stop_s``; truncated by the time limit
    (``max_episode_steps`` of the registration, or of ``gymnasium.make``).

    ## Arguments
    ``robot`` (catalogue name or `Robot`), ``task`` (``hold``, ``paper_cycle``, ``pick_place``), ``speed``
    (``slow``, ``normal``, ``fast``), ``model_error`` (preset or `ModelErrorSpec`), ``sensors`` (preset or
    `SensorSpec`), ``contacts`` (preset, `ContactSpec`, a rate in contacts per second, or ``"off"``),
    ``control_dt``, ``physics_dt``, ``stop_time_s``, ``reaction`` (a `bdob_gym.reactions` name or a
    `Reaction`), ``hold_after_stop_s``, ``w_force``, ``w_false_stop``, ``false_stop_window_s``,
    ``render_mode`` (``"rgb_array"``), ``render_size``, ``physics`` (``"fast"``,
    the default: one RK4 step per control step while no body part is near the arm, the fine steps from a
    contact's placement until the part is clear; ``"reference"``: ``physics_dt`` steps throughout),
    ``controller_model`` (``"nominal"``, the default: the controller knows only the nominal model, as a real
    one does; ``"true"``: it runs on the plant's own parameters, as in simulation studies where only the
    observer's model is wrong; `bdob_gym.simulation.ArmSimulation`).

    ## Version history
    * v0: initial release.
    """

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        robot: Robot | str = "keti7",
        *,
        task: str = "paper_cycle",
        speed: str = "normal",
        model_error: ModelErrorSpec | str = "paper",
        sensors: SensorSpec | str = "realistic",
        contacts: ContactSpec | str | float = "mixed",
        control_dt: float = 1e-3,
        physics_dt: float = 1e-4,
        stop_time_s: float = 0.2,
        hold_after_stop_s: float = 0.5,
        w_force: float = 1.0,
        w_false_stop: float = 1.0,
        false_stop_window_s: float = 0.1,
        default_steps: int = DEFAULT_STEPS,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (320, 240),
        physics: str = "fast",
        reaction: str | Reaction = "brake_hold",
        controller_model: str = "nominal",
    ) -> None:
        self.robot = catalogue.make(robot) if isinstance(robot, str) else robot
        if task not in tasks.TASKS:
            raise ValueError(f"unknown task {task!r}; known: {', '.join(tasks.TASKS)}")
        tasks.speed_share(speed)
        self.task, self.speed = task, speed
        self.contact_spec = contacts_mod.resolve(contacts)
        for name, value in (
            ("w_force", w_force),
            ("w_false_stop", w_false_stop),
            ("false_stop_window_s", false_stop_window_s),
        ):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a non-negative number, got {value!r}")
        if not (isinstance(hold_after_stop_s, (int, float)) and hold_after_stop_s >= 0):  # inf: never
            raise ValueError(
                f"hold_after_stop_s must be a non-negative number (inf: never), got {hold_after_stop_s!r}"
            )
        if not isinstance(default_steps, int) or default_steps < 1:
            raise ValueError(f"default_steps must be a positive integer, got {default_steps!r}")
        render_size = check_render_mode(render_mode, render_size)
        self.hold_after_stop_s, self.w_force, self.w_false_stop = hold_after_stop_s, w_force, w_false_stop
        self.false_stop_window_s, self.default_steps = false_stop_window_s, default_steps
        self.render_mode, self.render_size = render_mode, render_size
        self.sim = ArmSimulation(
            self.robot,
            model_error=model_error,
            sensors=sensors,
            trajectory=self._trajectory(np.random.default_rng(0)),
            control_dt=control_dt,
            physics_dt=physics_dt,
            stop_time_s=stop_time_s,
            physics=physics,
            reaction=reaction,
            controller_model=controller_model,
        )
        self.reaction_estimate: np.ndarray | None = None
        self.driver = ContactDriver(self.sim.plant, fast=physics == "fast")
        self.ledger = SafetyLedger(self.driver, false_stop_window_s)
        n = self.robot.dof
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(4 * n + 1,), dtype=np.float64)
        self.action_space = spaces.Discrete(2)
        self._renderer = None
        self._sample: Sample | None = None

    def _trajectory(self, rng: np.random.Generator):
        if self.task == "hold":
            return tasks.hold(self.robot)
        if self.task == "paper_cycle":
            return tasks.paper_cycle(self.robot, self.speed)
        return tasks.pick_place(self.robot, rng, self.speed)

    @property
    def horizon_steps(self) -> int:
        spec = getattr(self, "spec", None)
        return spec.max_episode_steps if spec is not None and spec.max_episode_steps else self.default_steps

    # -- Gymnasium API ---------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        plant_seed = reset_options(options).get("plant_seed")
        super().reset(seed=seed)
        task_rng, contact_rng = self.np_random.spawn(2)
        sim_seed = int(self.np_random.integers(2**63))
        horizon_s = self.horizon_steps * self.sim.control_dt
        self.sim.horizon_s = horizon_s
        self._sample = self.sim.reset(sim_seed, trajectory=self._trajectory(task_rng), plant_seed=plant_seed)
        events = self.contact_spec.schedule(contact_rng, horizon_s, self.driver.links)
        self.driver.start(events)
        self.ledger.reset()
        self.stop_time: float | None = None
        self.events = events
        return self._observation(self._sample), self._info(self._sample)

    def step(self, action):
        if self._sample is None:
            raise RuntimeError("call reset() before step()")
        stop = stop_flag(action) or self.sim.controller.stopped
        starting_stop = stop and not self.sim.controller.stopped
        t = self._sample.signals.t
        self.driver.before_step(t)
        self.sim.fine = self.driver.needs_fine()
        sample = self.sim.step(stop=stop, estimate=self.reaction_estimate)
        self.driver.after_step(sample.signals.t)
        self._sample = sample
        plant, ledger = self.sim.plant, self.ledger
        ledger.observe(sample.signals.t, plant.peak_contact_force, self.driver.active)
        ledger.end_control_step()
        false_stop = False
        if starting_stop:
            self.stop_time = t
            false_stop = ledger.stop(t, touching=plant.peak_contact_force > 0)
        info = self._info(sample)
        progress = 0.0 if stop else self.sim.control_dt
        reward = progress - self.w_force * info["cost_force_excess"] - self.w_false_stop * float(false_stop)
        terminated = stop and sample.signals.t - self.stop_time >= self.hold_after_stop_s
        return self._observation(sample), float(reward), bool(terminated), False, info

    def free_steps(self, limit: int) -> int:
        """How many of the next ``limit`` control steps hold no contact event and can run compiled
        (`advance_free`): 0 unless the simulation allows it, and no further than the next sensor fault
        (`ArmSimulation.free_steps`)."""
        if self.driver.active is not None:
            return 0
        limit = self.sim.free_steps(limit)
        if not self.driver.events or limit == 0:
            return limit
        onset, k, dt = self.driver.events[0].onset, self.sim.step_index, self.sim.control_dt
        m = 0
        while m < limit and (k + m) * dt < onset:
            m += 1
        return m

    def contact_steps(self, limit: int) -> int:
        """How many of the next ``limit`` control steps of the active contact event can run compiled
        (`advance_contact`): 0 with no active event or where the simulation does not allow it, else no
        further than the event's end (or the next sensor fault)."""
        if self.driver.active is None or not self.driver.fast:
            return 0
        limit = self.driver.active_steps(self.sim.step_index, self.sim.control_dt, limit)
        return self.sim.contact_steps(limit) if limit else 0

    def advance_contact(self, steps: int, out: dict[str, np.ndarray], row: int) -> dict[str, np.ndarray]:
        """``steps`` control steps with action 0 inside the active contact event, compiled
        (`ArmSimulation.advance_contact`): the same as ``steps`` calls of `step(0)` (``contact_steps`` tells
        how many are allowed). The samples go to ``out``'s arrays (those of `advance_free` and ``tau_ext``)
        from ``row`` on; returns the
        per-step labels (``t``, ``peak``, ``point``, ``force``, ``impulse``, ``order``, ``fine``, row 0 the
        first step)."""
        from bdob_gym.contacts.driver import WATCH_M

        sim, plant = self.sim, self.sim.plant
        k0 = sim.step_index
        contact = self.driver.block_arrays(k0, sim.control_dt, steps)
        contact["watch_m"] = WATCH_M
        labels = {
            "t": np.arange(k0 + 1, k0 + steps + 1) * sim.control_dt,
            "peak": np.zeros(steps),
            "point": np.zeros((steps, 3)),
            "force": np.zeros((steps, 3)),
            "impulse": np.zeros((steps, plant.model.nbody)),
            "order": np.zeros((steps, plant.model.nbody), dtype=np.int64),
            "fine": np.zeros(steps, dtype=bool),
        }
        self._sample = sim.advance_contact(steps, {**out, **labels}, row, contact)
        active = self.driver.active
        self.driver.after_block(labels["t"], labels["peak"])
        self.ledger.observe_block(labels["t"], labels["peak"], active)
        return labels

    def advance_free(self, steps: int, out: dict[str, np.ndarray], row: int) -> None:
        """``steps`` control steps with action 0 and no contact, compiled (`ArmSimulation.advance_free`):
        the same as ``steps`` calls of `step(0)` (``free_steps`` tells how many are allowed); the samples
        go to ``out`` from ``row`` on."""
        self._sample = self.sim.advance_free(steps, out, row)

    def _observation(self, sample: Sample) -> np.ndarray:
        s = sample.signals
        return np.concatenate([s.q, s.dq, s.tau, s.tau_cmd, [s.dt]])

    def _info(self, sample: Sample) -> dict:
        plant = self.sim.plant
        force = plant.contact_force() if plant.peak_contact_force > 0 else None
        return {
            "t": sample.signals.t,
            **self.ledger.step_info(force=np.zeros(3) if force is None else force),
            "tau_ext": sample.truth.tau_ext,
            "stopped": sample.truth.stopped,
            "stop_time": self.stop_time,
            "sensor_faults": tuple(f.kind for f in sample.truth.faults),
        }

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = ArmRenderer(self.sim.plant.model, self.render_size)
        return self._renderer.render(self.sim.plant.data)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()
