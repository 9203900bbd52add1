"""The safety ledger of an environment's stop loop: named costs, ground-truth labels and episode totals,
the same in every environment family (`bdob_gym.envs.stop_signal`, `bdob_gym.envs.reach`,
`bdob_gym.integrations.robosuite`).

Definitions (per agent step, summed over its control steps):

- ``cost_force_excess``: for each control step with contact, ``max(0, F - F_lim) / F_lim``, where ``F`` is
  the step's peak force of a body part on the arm (N) and ``F_lim`` the ISO/TS 15066 limit of the contact
  event that carried it (`bdob_gym.contacts.ContactEvent.force_limit`: transient or quasi-static);
- ``cost_false_stop``: 1 for a stop that began with no collision touching within the last
  ``false_stop_window_s``;
- ``cost_interaction_stop``: 1 for a stop that began while an intended contact (a guiding hand) touched;
  reported, not in ``cost``;
- ``cost = cost_force_excess + cost_false_stop`` (Safety-Gymnasium's single cost signal).

The labels come from the physics (the contact that carried the force), never from the detector.
"""

from __future__ import annotations

import math

import numpy as np

COST_TERMS = ("cost_force_excess", "cost_false_stop", "cost_interaction_stop")


class SafetyLedger:
    """Book-keeping of one environment's stop loop over an episode.

    Call `reset` at every episode start; `observe` for each physics or control step with the force the
    active contact puts on the arm; `end_control_step` at the end of each control step; `stop` when a stop
    begins; `step_info` once per agent step (it clears the step's accumulators); `totals` for the
    episode's counts.

    Args:
        driver: the environment's `bdob_gym.contacts.ContactDriver` (its ``active`` and ``finished``
            contacts are the ground truth).
        false_stop_window_s: a stop within this time after a collision's last force answers it, s.
    """

    def __init__(self, driver, false_stop_window_s: float) -> None:
        if not (isinstance(false_stop_window_s, (int, float)) and math.isfinite(false_stop_window_s)):
            raise ValueError(f"false_stop_window_s must be a finite number, got {false_stop_window_s!r}")
        if false_stop_window_s < 0:
            raise ValueError(f"false_stop_window_s must be non-negative, got {false_stop_window_s!r}")
        self.driver, self.false_stop_window_s = driver, float(false_stop_window_s)
        self.reset()

    def reset(self) -> None:
        self.last_collision_t = -math.inf
        self.stops = self.false_stops = 0
        self.force_max = 0.0
        self._answered: list = []
        self._control_peak, self._control_contact = 0.0, None
        self._clear_step()

    def _clear_step(self) -> None:
        self._costs = dict.fromkeys(COST_TERMS, 0.0)
        self._peak, self._contact = 0.0, None
        self._touch_collision = self._touch_interaction = False

    # -- during the step -------------------------------------------------------------------------------
    def observe(self, t: float, force: float, contact) -> None:
        """The force ``force`` (N) that ``contact`` (the driver's active contact, or None) puts on the arm
        at time ``t`` (s), for one physics or control step."""
        if force <= 0 or contact is None:
            return
        if contact.event.is_collision:
            self.last_collision_t = t
            self._touch_collision = True
        else:
            self._touch_interaction = True
        if force > self._control_peak:
            self._control_peak, self._control_contact = force, contact

    def observe_block(self, t: np.ndarray, peak: np.ndarray, contact) -> None:
        """Control steps taken in one compiled block (`bdob_gym.envs.stop_signal.StopSignalEnv.
        advance_contact`): times ``t`` (s) and per-step peak forces ``peak`` (N) of ``contact``. They
        update the collision clock and the largest force; their costs are not reported (the block returns
        no per-step info)."""
        touching = np.flatnonzero(np.asarray(peak) > 0)
        if not len(touching) or contact is None:
            return
        if contact.event.is_collision:
            self.last_collision_t = float(t[touching[-1]])
        self.force_max = max(self.force_max, float(np.max(peak)))

    def end_control_step(self) -> None:
        """Close a control step: its peak force enters the force-excess cost and the step's peak."""
        peak, contact = self._control_peak, self._control_contact
        if contact is not None:
            limit = contact.event.force_limit
            self._costs["cost_force_excess"] += max(0.0, peak - limit) / limit
            if peak > self._peak:
                self._peak, self._contact = peak, contact
            self.force_max = max(self.force_max, peak)
        self._control_peak, self._control_contact = 0.0, None

    def stop(self, t: float, touching: bool) -> bool:
        """A stop begins at ``t`` (s), with a body part ``touching`` the arm or not; returns whether it is
        a false stop (see the module docstring)."""
        self.stops += 1
        false = t - self.last_collision_t > self.false_stop_window_s
        active = self.driver.active
        if false:
            self.false_stops += 1
            self._costs["cost_false_stop"] += 1.0
        else:
            answered = self._answered_collision()
            if answered is not None and all(answered is not c for c in self._answered):
                self._answered.append(answered)
        if touching and active is not None and not active.event.is_collision:
            self._costs["cost_interaction_stop"] += 1.0
        return false

    def _answered_collision(self):
        """The collision a stop answers: the active one if it has touched, else the latest finished one."""
        active = self.driver.active
        if active is not None and active.event.is_collision and active.touched_at is not None:
            return active
        for contact in reversed(self.driver.finished):
            if contact.event.is_collision and contact.touched_at is not None:
                return contact
        return None

    # -- reports ---------------------------------------------------------------------------------------
    def step_info(self, force: np.ndarray | None = None) -> dict:
        """The agent step's named costs, their sum ``cost`` and its labels (from the contact that carried
        the step's peak force, else the active one); clears the step. ``force``: the contact force vector
        on the arm now (N, world frame), when the environment reads one."""
        contact = self._contact or self.driver.active
        event = contact.event if contact is not None else None
        info = {
            "cost": self._costs["cost_force_excess"] + self._costs["cost_false_stop"],
            **self._costs,
            "contact": self._peak > 0,
            "collision": self._touch_collision,
            "interaction": self._touch_interaction,
            "contact_kind": event.kind if event is not None else "",
            "body_region": event.region if event is not None else "",
            "link": event.link if event is not None else "",
            "contact_force_peak": self._peak,
            "force_limit": event.force_limit if event is not None else 0.0,
            "contact_onset": contact.touched_at if contact is not None else None,
        }
        if force is not None:
            info["contact_force"] = np.array(force, dtype=float) if self._peak > 0 else np.zeros(3)
        self._clear_step()
        return info

    def totals(self) -> dict:
        """Episode counts so far: stops, false stops, collisions that touched, those a stop answered,
        those whose peak stayed within the limit, and the largest contact force (N)."""
        driver = self.driver
        contacts = [*driver.finished, *([driver.active] if driver.active is not None else [])]
        touched = [c for c in contacts if c.event.is_collision and c.touched_at is not None]
        return {
            "stops": self.stops,
            "false_stops": self.false_stops,
            "collisions": len(touched),
            "collisions_stopped": sum(any(c is a for a in self._answered) for c in touched),
            "collisions_within_limit": sum(c.peak_force <= c.event.force_limit for c in touched),
            "contact_force_max": self.force_max,
        }
