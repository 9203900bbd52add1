"""Turning a `ContactEvent` into physics: a body part in one of the scene's slots (`bdob_gym.robots.scene`).

The part is a sphere of the region's size on a slide joint whose axis points at the contact point on the
link's surface, with the region's effective mass m_H. The contact is an explicit pair with
``solref = (-K_s, 0)``, ``solimp = 0.999 0.999 0.001``: MuJoCo's contact stiffness is mass-normalised, its
force stiffness is mu d K_s with mu the contact's effective mass, so

    K_s = k / (mu d),   mu = (1/m_H + 1/m_R)^-1,   m_R = 1 / (n^T J M^-1 J^T n)

(m_R: the true arm's reflected mass at the contact point along the approach direction n, evaluated when
the part is placed) gives the region's stiffness k (docs/dependencies.md: measured within 0.5 % of the
two-body model). The force then arises in the physics: the arm's motion and its stop reaction shape it.

- transient: the part moves freely (no spring), at the drawn speed toward the link, or stands still in
  the path of the link's motion (``run_into``);
- push, clamp, guide: a spring (the person's arm, or the rigid environment of a clamp, in series with
  the region's own stiffness) drives the part, which starts touching the link at rest: its reference
  advances (raised cosine, the drawn mean speed) until the target force would be reached against a still
  arm, holds, retreats; a moving or yielding arm changes the force, as it would.

Nothing is recompiled: every change is to runtime model fields (``mocap_pos``, ``body_mass``,
``pair_solref``, ``jnt_stiffness``, ``qpos_spring``, ``dof_damping``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from bdob_gym.contacts.body_model import REGIONS, reduced_mass
from bdob_gym.contacts.generator import GAP_M, ContactEvent
from bdob_gym.robots.scene import CONTACT_SOLIMP
from bdob_gym.simulation.plant import Plant

_D_IMPEDANCE = CONTACT_SOLIMP[0]
WATCH_M = 0.02
"""On fast physics, a body part that bounced off the arm is simulated with coarse steps while it is at
least this far (m) from every robot geom: at the speeds of human contacts (below 2 m/s) no part crosses it
in one 1 ms step."""
AIM_CLEARANCE_M = 0.02
"""A placed part keeps at least this distance (m) from every robot geom but the aimed link's, so that it
touches that link alone while it presses a few millimetres in and the arm moves on."""
AIM_REDRAWS = 24
"""Candidate points tried after the event's own when that one is not clear of the other geoms."""
AIM_RADIUS_SCALES = (1.0, 0.6, 0.35)
"""Radii tried, as fractions of the region's (see `ContactDriver._aim`)."""
AIM_MIN_RADIUS_M = 0.03
RUN_INTO_CLOSING_M_S = 0.03
"""A link that runs into a still part must approach it at least this fast (m/s) to close the gap in time."""
ALONG_SPAN = 0.6
"""``along`` in 0..1 spans this fraction of the geom's half-extent on each side of its centre (its ends
lie inside the neighbouring links' geoms)."""


@dataclass
class ActiveContact:
    """State of the event being played, and what was measured of it (for the labels)."""

    event: ContactEvent
    geom: int
    point: np.ndarray
    normal: np.ndarray
    mu: float
    robot_mass: float
    start: float
    touched_at: float | None = None
    peak_force: float = 0.0
    aim_clearance: float = 1.0
    """Distance (m) of the placed part from the nearest robot geom other than the aimed one."""
    radius: float = 0.0
    """Radius of the part's sphere, m (the region's, or smaller where that cannot reach the link alone)."""


@dataclass(frozen=True)
class Aim:
    """One candidate contact point: ``outward`` is the link's surface normal there, ``radius`` (m) the
    part's, ``clearance`` (m) the distance of the placed part from every other robot geom, ``approaching``
    whether the gap closes."""

    geom: int
    point: np.ndarray
    outward: np.ndarray
    part_moves: bool
    radius: float
    clearance: float
    approaching: bool


def _event_words(event: ContactEvent) -> list[int]:
    """Seed words from the event's own drawn values: a re-draw is as deterministic as the event."""
    values = np.array([event.onset, event.along, *np.asarray(event.direction, dtype=float)], dtype=float)
    return np.frombuffer(values.tobytes(), dtype=np.uint32).tolist()


def series_stiffness(event: ContactEvent) -> float:
    """The stiffness behind the part (person's arm or environment) in series with the region's, N/m."""
    return 1.0 / (1.0 / event.stiffness + 1.0 / REGIONS[event.region].stiffness)


def quasi_static_advance(event: ContactEvent) -> float:
    """Depth (m) by which the spring reference advances: the target force against a still arm."""
    return event.target_force / series_stiffness(event)


def _quat_x_to(direction: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) rotating the x axis onto ``direction``."""
    x = np.array([1.0, 0.0, 0.0])
    axis = np.cross(x, direction)
    s, c = np.linalg.norm(axis), float(x @ direction)
    if s < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0]) if c > 0 else np.array([0.0, 0.0, 0.0, 1.0])
    angle = np.arctan2(s, c)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis / s])


class ContactDriver:
    """Plays a list of contact events in slot ``slot`` of ``plant``'s scene, one at a time."""

    def __init__(self, plant: Plant, slot: int = 0, fast: bool = False) -> None:
        """``fast``: the simulation takes coarse steps away from contacts (pairs report `WATCH_M`)."""
        if not plant.scene.slots:
            raise ValueError("the scene has no body slot: build it with n_body_slots >= 1")
        self.plant, self.slot, self.fast = plant, plant.scene.slots[slot], fast
        model = plant.model
        self.link_geoms = {
            model.body(int(model.geom_bodyid[g])).name: [
                int(h) for h in plant.scene.robot_geom_ids if model.geom_bodyid[h] == model.geom_bodyid[g]
            ]
            for g in plant.scene.robot_geom_ids
            if model.geom_bodyid[g] in set(plant.scene.link_body_ids)
        }
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self.events: list[ContactEvent] = []
        self.active: ActiveContact | None = None
        self.finished: list[ActiveContact] = []

    @property
    def links(self) -> list[str]:
        """Link bodies that can be touched (moving links with collision geoms)."""
        return list(self.link_geoms)

    def start(self, events: list[ContactEvent]) -> None:
        """Begin an episode with ``events`` (sorted by onset)."""
        self.events = sorted(events, key=lambda e: e.onset)
        self.active, self.finished = None, []
        self._park()

    def before_step(self, t: float) -> None:
        """Advance the contact timeline to time ``t`` (call before each control step)."""
        if self.active is not None:
            contact = self.active
            if t >= contact.start + contact.event.duration:
                self.finished.append(contact)
                self.active = None
                self._park()
            elif contact.event.stiffness:
                self._drive(contact, t)
        if self.active is None and self.events and t >= self.events[0].onset:
            self.active = self._place(self.events.pop(0), t)

    def needs_fine(self) -> bool:
        """Whether the next control step needs the fine reference steps: a body part is placed and it
        touches or is within `WATCH_M` of the arm, or has not touched yet (a part that bounced off a
        transient impact and is clear of the arm is simulated with coarse steps)."""
        contact = self.active
        if contact is None:
            return False
        if contact.event.kind == "transient" and contact.touched_at is not None:
            if self.plant.peak_contact_force > 0:
                return True
            model, data = self.plant.model, self.plant.data
            return any(
                mujoco.mj_geomDistance(model, data, g, self.slot.geom_id, WATCH_M, None) < WATCH_M
                for g in self.slot.pair_geoms
            )
        return True

    def after_step(self, t: float) -> None:
        """Record the first touch and the peak force of the active contact (call after each control step)."""
        contact, force = self.active, self.plant.peak_contact_force
        if contact is not None and force > 0:
            if contact.touched_at is None:
                contact.touched_at = t
            contact.peak_force = max(contact.peak_force, force)

    # -- placement -----------------------------------------------------------------------------------
    def _place(self, event: ContactEvent, t: float) -> ActiveContact:
        plant, model, data, slot = self.plant, self.plant.model, self.plant.data, self.slot
        body = REGIONS[event.region]
        geoms = self.link_geoms.get(event.link)
        if not geoms:
            raise ValueError(f"link {event.link!r} has no collision geom; links: {', '.join(self.links)}")
        data.qpos[slot.qpos_adr] = 0.0
        gap = GAP_M if event.kind == "transient" else 0.0  # a push starts touching, at rest
        aim = self._aim(event, geoms, body.radius, gap)
        geom, point, outward, radius = aim.geom, aim.point, aim.outward, aim.radius
        part_moves = aim.part_moves
        self._size_part(radius)
        normal = -outward  # the part's direction of motion, into the link
        robot_mass = self._reflected_mass(int(model.geom_bodyid[geom]), point, normal)
        mu = reduced_mass(body.mass, robot_mass)
        center = point + outward * (radius + gap)
        data.mocap_pos[slot.mocap_id] = center
        data.mocap_quat[slot.mocap_id] = _quat_x_to(normal)
        # Where no candidate is clear of the arm's other geoms: back out along the normal until every pair
        # starts with at least the gap.
        for _ in range(20):
            mujoco.mj_kinematics(model, data)
            clearance = min(
                mujoco.mj_geomDistance(model, data, g, slot.geom_id, 1.0, None) for g in slot.pair_geoms
            )
            if clearance >= 0.99 * gap - 1e-9:
                break
            center = center + outward * (gap - clearance)
            data.mocap_pos[slot.mocap_id] = center
        data.qvel[slot.dof_adr] = event.speed if event.kind == "transient" and part_moves else 0.0
        model.body_mass[slot.body_id] = body.mass
        model.body_inertia[slot.body_id] = 0.4 * body.mass * radius**2
        model.pair_solref[list(slot.pair_ids)] = [-body.stiffness / (mu * _D_IMPEDANCE), 0.0]
        plant.watch = True
        plant.reset_contact_log()
        # Quasi-static contacts: MuJoCo's soft contact is nearly rigid against a steady load (its static
        # compliance comes from the impedance regulariser, about 1/1000 of the dynamic one at d = 0.999), so
        # the region's compliance goes into the drive spring, in series with what is behind the part.
        spring = series_stiffness(event) if event.stiffness else 0.0
        model.jnt_stiffness[slot.joint_id] = spring
        model.dof_damping[slot.dof_adr] = 2 * 0.7 * np.sqrt(spring * body.mass)
        model.qpos_spring[slot.qpos_adr] = 0.0
        plant.refresh_constants()
        mujoco.mj_forward(model, data)
        return ActiveContact(
            event, geom, point, normal, mu, robot_mass, start=t, aim_clearance=aim.clearance, radius=radius
        )

    def _size_part(self, radius: float) -> None:
        model, slot = self.plant.model, self.slot
        model.geom_size[slot.geom_id, 0] = radius
        model.geom_rbound[slot.geom_id] = radius

    def _aim(self, event: ContactEvent, geoms: list[int], radius: float, gap: float) -> Aim:
        """Where the part touches the link: the event's own point and direction if the part placed there is
        at least `AIM_CLEARANCE_M` from every other robot geom (neighbouring links overlap near the joints,
        the fixed base lies below the first links) and the gap closes, else the first of `AIM_REDRAWS`
        re-draws (seeded by the event's own values) that is; where none is at the region's radius, the
        same at the smaller radii of `AIM_RADIUS_SCALES` (a large part, a chest against an elbow, cannot
        reach one link alone: what touches is a patch of it, e.g. a shoulder); else the candidate with the
        largest clearance."""
        best: Aim | None = None
        for scale in AIM_RADIUS_SCALES:
            size = max(radius * scale, min(radius, AIM_MIN_RADIUS_M))
            self._size_part(size)
            rng = np.random.default_rng(_event_words(event))
            for i in range(1 + AIM_REDRAWS):
                if i == 0:
                    along, direction = event.along, np.asarray(event.direction, dtype=float)
                else:
                    along = float(rng.uniform(0.1, 0.9))
                    direction = rng.normal(size=3)
                geom = geoms[int(along * len(geoms)) % len(geoms)]
                aim = self._candidate(event, geom, along, direction, size, gap, redraw=i > 0)
                if aim.approaching and aim.clearance >= AIM_CLEARANCE_M:
                    return aim
                if best is None or (aim.approaching, aim.clearance) > (best.approaching, best.clearance):
                    best = aim
        return best

    def _candidate(
        self,
        event: ContactEvent,
        geom: int,
        along: float,
        direction: np.ndarray,
        radius: float,
        gap: float,
        redraw: bool,
    ) -> Aim:
        """The part placed at one candidate point: the nearest points between the link geom and the sphere
        out along the approach ray give the contact point and the surface normal, the part's slide axis."""
        model, data, slot = self.plant.model, self.plant.data, self.slot
        rot = data.geom_xmat[geom].reshape(3, 3)
        aabb = model.geom_aabb[geom]
        axis = int(np.argmax(aabb[3:]))
        local = aabb[:3].copy()
        local[axis] += (2 * along - 1) * ALONG_SPAN * aabb[3 + axis]
        if redraw:  # across the link rather than from its ends, where the neighbours are
            direction = direction.copy()
            direction[axis] *= 0.3
        direction = direction / max(np.linalg.norm(direction), 1e-12)
        target = data.geom_xpos[geom] + rot @ local
        approach_from, part_moves = self._approach(event, target, rot @ direction, redraw)
        start = target + approach_from * (model.geom_rbound[geom] * 2 + 0.1)
        hit = self._ray(geom, start, -approach_from)
        data.mocap_pos[slot.mocap_id] = hit + approach_from * (radius + 0.05)
        mujoco.mj_kinematics(model, data)
        fromto = np.zeros(6)
        mujoco.mj_geomDistance(model, data, geom, slot.geom_id, 1.0, fromto)
        point, outward = fromto[:3].copy(), fromto[3:] - fromto[:3]
        length = np.linalg.norm(outward)
        outward = outward / length if length > 1e-9 else approach_from
        data.mocap_pos[slot.mocap_id] = point + outward * (radius + gap)
        mujoco.mj_kinematics(model, data)
        clearance = min(
            (
                mujoco.mj_geomDistance(model, data, g, slot.geom_id, 1.0, None)
                for g in slot.pair_geoms
                if g != geom
            ),
            default=1.0,
        )
        # The gap must close: the link's surface speed toward the part, plus the part's own speed.
        closing = float(self._point_velocity(event.link, point) @ outward)
        if event.kind == "transient":
            closing += event.speed if part_moves else 0.0
            approaching = closing >= (0.5 * event.speed if part_moves else RUN_INTO_CLOSING_M_S)
        else:
            approaching = True
        return Aim(geom, point, outward, part_moves, radius, float(clearance), approaching)

    def _approach(
        self, event: ContactEvent, target: np.ndarray, direction: np.ndarray, redraw: bool = False
    ) -> tuple[np.ndarray, bool]:
        """Unit vector from the contact point toward where the part comes from, and whether the part moves
        (it stands still in the path of a moving link when the arm runs into it; a re-draw tilts the path
        toward ``direction``, the part still ahead of the link)."""
        if event.kind == "transient" and event.run_into:
            velocity = self._point_velocity(event.link, target)
            speed = np.linalg.norm(velocity)
            if speed > 0.02:  # m/s: the part stands in the path of the link's motion
                ahead = velocity / speed
                if redraw:
                    ahead = ahead + 0.8 * direction
                    ahead /= max(np.linalg.norm(ahead), 1e-12)
                return ahead, False
        return direction, True

    def _point_velocity(self, link: str, point: np.ndarray) -> np.ndarray:
        model, data = self.plant.model, self.plant.data
        mujoco.mj_jac(model, data, self._jacp, None, point, model.body(link).id)
        return self._jacp @ data.qvel

    def _ray(self, geom: int, start: np.ndarray, direction: np.ndarray) -> np.ndarray:
        model, data = self.plant.model, self.plant.data
        if int(model.geom_type[geom]) == int(mujoco.mjtGeom.mjGEOM_MESH):
            distance = mujoco.mj_rayMesh(model, data, geom, start, direction)
        else:
            distance = mujoco.mju_rayGeom(
                data.geom_xpos[geom],
                data.geom_xmat[geom],
                model.geom_size[geom],
                start,
                direction,
                int(model.geom_type[geom]),
            )
        if distance < 0:  # missed (a concave mesh): aim at the geom's centre instead
            return data.geom_xpos[geom].copy()
        return start + distance * direction

    def _reflected_mass(self, body: int, point: np.ndarray, normal: np.ndarray) -> float:
        """m_R = 1 / (n^T J M^-1 J^T n) of the true arm at ``point`` along ``normal``, kg."""
        model, data = self.plant.model, self.plant.data
        mujoco.mj_jac(model, data, self._jacp, None, point, body)
        y = self._jacp.T @ normal
        x = np.zeros(model.nv)
        mujoco.mj_solveM(model, data, x.reshape(1, -1), y.reshape(1, -1))
        return 1.0 / max(float(y @ x), 1e-12)

    # -- quasi-static drive -----------------------------------------------------------------------------
    def _drive(self, contact: ActiveContact, t: float) -> None:
        self.plant.model.qpos_spring[self.slot.qpos_adr] = self.spring_reference(contact, t)

    def spring_reference(self, contact: ActiveContact, t: float) -> float:
        """The spring reference at ``t``, m: a raised-cosine advance (mean speed ``speed``) to the depth that
        gives the target force against a still arm, hold, and the same back to a retreat of one gap."""
        event = contact.event
        advance = quasi_static_advance(event)
        ramp = advance / event.speed
        tau = t - contact.start
        if tau < ramp:
            reference = advance * 0.5 * (1.0 - np.cos(np.pi * tau / ramp))
        elif tau < ramp + event.hold:
            reference = advance
        else:
            s = min((tau - ramp - event.hold) / ramp, 1.0)
            reference = (advance + GAP_M) * 0.5 * (1.0 + np.cos(np.pi * s)) - GAP_M
        return reference

    def active_steps(self, k0: int, dt: float, limit: int) -> int:
        """How many of the next ``limit`` control steps from sample ``k0`` (``dt`` s apart) the active event
        lasts (`before_step` ends it at the first step at or after its end); 0 with no active event."""
        contact = self.active
        if contact is None:
            return 0
        end = contact.start + contact.event.duration
        m = 0
        while m < limit and (k0 + m) * dt < end:
            m += 1
        return m

    def block_arrays(self, k0: int, dt: float, steps: int) -> dict:
        """What the compiled contact steps (`bdob_gym.simulation.compiled.contact.contact_block`) need of the
        active event for ``steps`` control steps from sample ``k0``: the spring reference per step (empty
        without a drive spring), the slot, the pair geoms, whether it is a transient impact."""
        contact = self.active
        refs = np.zeros(0)
        if contact.event.stiffness:
            refs = np.array([self.spring_reference(contact, (k0 + j) * dt) for j in range(steps)])
        return {
            "spring_ref": refs,
            "spring_adr": int(self.slot.qpos_adr),
            "pair_geoms": np.asarray(self.slot.pair_geoms, dtype=np.int64),
            "slot_geom": int(self.slot.geom_id),
            "transient": contact.event.kind == "transient",
            "touched": contact.touched_at is not None,
        }

    def after_block(self, t: np.ndarray, peak: np.ndarray) -> None:
        """`after_step` of each step of a compiled block: ``t`` the samples' times (s), ``peak`` their peak
        forces (N)."""
        contact = self.active
        touching = np.flatnonzero(peak > 0)
        if contact is None or not len(touching):
            return
        if contact.touched_at is None:
            contact.touched_at = float(t[touching[0]])
        contact.peak_force = max(contact.peak_force, float(np.max(peak[touching])))

    def _park(self) -> None:
        model, data, slot = self.plant.model, self.plant.data, self.slot
        self.plant.watch = False
        data.mocap_pos[slot.mocap_id] = model.body_pos[model.body_parentid[slot.body_id]]
        data.qpos[slot.qpos_adr] = 0.0
        data.qvel[slot.dof_adr] = 0.0
        model.jnt_stiffness[slot.joint_id] = 0.0
        model.dof_damping[slot.dof_adr] = 0.0
        model.qpos_spring[slot.qpos_adr] = 0.0
