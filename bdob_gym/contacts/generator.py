"""Random human-like contacts: what happens, where and when (all draws through a seeded generator).

Contact types:
- ``transient``: a free impact, the body part moving into the arm or the arm running into a part in its
  path; the force is the two-body impact of the region's effective mass on the arm's reflected mass.
- ``push``: a quasi-static push, the part driven into the link through the person's arm (a spring).
- ``clamp``: a quasi-static clamp, the part pinned by a rigid environment (a stiff spring) and squeezed.
- ``guide``: an intended guiding contact, slow and light (a hand guiding the arm); labelled interaction,
  not collision: a detector should not stop the arm for it.

`ContactSpec` is the distribution (validated at construction); `ContactSpec.schedule` draws the events of
one episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bdob_gym.contacts.body_model import REGIONS

KINDS = ("transient", "push", "clamp", "guide")
COLLISION_KINDS = ("transient", "push", "clamp")
DEFAULT_REGIONS = ("hand", "lower_arm", "upper_arm", "chest", "abdomen", "pelvis", "thigh")


def _range(name: str, value: tuple[float, float], low: float = 0.0) -> tuple[float, float]:
    lo, hi = (float(v) for v in value)
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo < low or hi < lo:
        raise ValueError(f"{name} must be a (min, max) pair with {low} <= min <= max, got {value!r}")
    return lo, hi


@dataclass(frozen=True)
class ContactSpec:
    """Distribution of the contacts of an episode.

    Attributes:
        rate_per_s: expected contacts per second of free time (Poisson); 0 switches contacts off.
        mix: relative weights of the contact types (``transient``, ``push``, ``clamp``, ``guide``).
        regions: body regions a collision may hit (guiding contacts always use the hand).
        links: link bodies that may be touched (None: every moving link with a collision geom).
        onsets: fixed onset times, s (overrides ``rate_per_s``), e.g. the paper's (1.005,).
        first_onset_s: earliest onset, s (lets the observers settle after the start).
        first_jitter_s: if given, the first contact is certain, at first_onset_s + U(0, first_jitter_s);
            the later ones follow the Poisson process (short episodes then always hold a contact).
        separation_s: free time after a contact ends before the next may start, s.
        human_speed_m_s: (min, max) speed of a part moving into the arm (transient), m/s.
        run_into_share: share of transient contacts in which the arm runs into a still part in its path.
        push_force: (min, max) target force of a push, as a multiple of the region's quasi-static limit.
        clamp_force: (min, max) target force of a clamp, same units.
        push_speed_m_s: (min, max) mean speed at which a push or clamp advances (raised-cosine profile
            from rest, the part starting in touch), m/s.
        hold_s: (min, max) time a push, clamp or guiding contact holds its force, s.
        guide_force_n: (min, max) force of a guiding contact, N.
        person_stiffness: stiffness of the person's arm behind a push or a guiding hand, N/m.
        clamp_stiffness: stiffness of the environment behind a clamped part, N/m.
        guide_stiffness: stiffness of the relaxed arm behind a guiding hand, N/m.
    """

    rate_per_s: float = 0.2
    mix: dict[str, float] = field(
        default_factory=lambda: {"transient": 0.6, "push": 0.2, "clamp": 0.1, "guide": 0.1}
    )
    regions: tuple[str, ...] = DEFAULT_REGIONS
    links: tuple[str, ...] | None = None
    onsets: tuple[float, ...] | None = None
    first_onset_s: float = 0.5
    first_jitter_s: float | None = None
    separation_s: float = 1.0
    human_speed_m_s: tuple[float, float] = (0.1, 0.5)
    run_into_share: float = 0.5
    push_force: tuple[float, float] = (0.3, 1.2)
    clamp_force: tuple[float, float] = (0.8, 2.0)
    push_speed_m_s: tuple[float, float] = (0.02, 0.08)
    hold_s: tuple[float, float] = (0.2, 0.6)
    guide_force_n: tuple[float, float] = (5.0, 20.0)
    person_stiffness: float = 1e4
    guide_stiffness: float = 500.0
    clamp_stiffness: float = 1e5

    def __post_init__(self) -> None:
        for name in (
            "rate_per_s",
            "first_onset_s",
            "separation_s",
            "person_stiffness",
            "clamp_stiffness",
            "guide_stiffness",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a non-negative number, got {value!r}")
        if min(self.person_stiffness, self.clamp_stiffness, self.guide_stiffness) <= 0:
            raise ValueError("person_stiffness, clamp_stiffness and guide_stiffness must be positive")
        unknown = set(self.mix) - set(KINDS)
        weights = list(self.mix.values())
        if unknown or not weights or any(not math.isfinite(w) or w < 0 for w in weights) or sum(weights) <= 0:
            raise ValueError(f"mix must give non-negative weights to types among {KINDS}, got {self.mix!r}")
        bad = [r for r in self.regions if r not in REGIONS]
        if bad or not self.regions:
            raise ValueError(f"unknown body region(s) {bad} in regions; known: {', '.join(REGIONS)}")
        if self.onsets is not None and any(not math.isfinite(t) or t < 0 for t in self.onsets):
            raise ValueError(f"onsets must be non-negative times in s, got {self.onsets!r}")
        if self.first_jitter_s is not None and not (
            math.isfinite(self.first_jitter_s) and self.first_jitter_s >= 0
        ):
            raise ValueError(f"first_jitter_s must be a non-negative number, got {self.first_jitter_s!r}")
        if not 0 <= self.run_into_share <= 1:
            raise ValueError(f"run_into_share must lie in [0, 1], got {self.run_into_share!r}")
        for name in (
            "human_speed_m_s",
            "push_force",
            "clamp_force",
            "push_speed_m_s",
            "hold_s",
            "guide_force_n",
        ):
            object.__setattr__(self, name, _range(name, getattr(self, name)))
        if self.push_speed_m_s[0] <= 0:
            raise ValueError("push_speed_m_s must be positive")

    @property
    def enabled(self) -> bool:
        return self.onsets is not None or self.rate_per_s > 0

    def schedule(self, rng: np.random.Generator, horizon_s: float, links: list[str]) -> list[ContactEvent]:
        """Draw the contact events of one episode of ``horizon_s`` seconds on the given link bodies."""
        if not self.enabled:
            return []
        allowed = [b for b in links if self.links is None or b in self.links]
        if not allowed:
            raise ValueError(f"links {self.links} names none of the robot's links {links}")
        kinds = list(self.mix)
        weights = np.array([self.mix[k] for k in kinds], dtype=float)
        weights /= weights.sum()
        events: list[ContactEvent] = []
        t = self.first_onset_s
        fixed = list(self.onsets) if self.onsets is not None else None
        while True:
            if fixed is not None:
                if not fixed:
                    break
                t = fixed.pop(0)
            elif not events and self.first_jitter_s is not None:
                t += rng.uniform(0.0, self.first_jitter_s)
            else:
                t += rng.exponential(1.0 / self.rate_per_s)
            if t >= horizon_s:
                break
            event = self._draw(rng, t, kinds[rng.choice(len(kinds), p=weights)], allowed)
            events.append(event)
            t = event.onset + event.duration + self.separation_s
        return events

    def _draw(self, rng: np.random.Generator, onset: float, kind: str, links: list[str]) -> ContactEvent:
        region = "hand" if kind == "guide" else self.regions[rng.integers(len(self.regions))]
        body = REGIONS[region]
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        common = dict(
            onset=float(onset),
            kind=kind,
            region=region,
            link=links[rng.integers(len(links))],
            direction=direction,
            along=float(rng.uniform(0.1, 0.9)),
        )
        if kind == "transient":
            run_into = bool(rng.uniform() < self.run_into_share)
            speed = float(rng.uniform(*self.human_speed_m_s))  # used when the part moves (see the driver)
            return ContactEvent(
                **common,
                speed=speed,
                run_into=run_into,
                target_force=0.0,
                hold=0.0,
                stiffness=0.0,
                duration=0.15,
            )
        if kind == "guide":
            force, k_behind = float(rng.uniform(*self.guide_force_n)), self.guide_stiffness
            speed = float(rng.uniform(0.01, 0.03))
        else:
            scale = self.push_force if kind == "push" else self.clamp_force
            force = float(rng.uniform(*scale)) * body.quasi_static_limit
            k_behind = self.person_stiffness if kind == "push" else self.clamp_stiffness
            speed = float(rng.uniform(*self.push_speed_m_s))
        hold = float(rng.uniform(*self.hold_s)) * (3.0 if kind == "guide" else 1.0)
        k_series = 1.0 / (1.0 / k_behind + 1.0 / body.stiffness)
        advance = force / k_series
        return ContactEvent(
            **common,
            speed=speed,
            run_into=False,
            target_force=force,
            hold=hold,
            stiffness=k_behind,
            duration=2 * (advance + GAP_M) / speed + hold + 0.05,  # ramp in, hold, ramp out
        )


GAP_M = 0.002
"""Initial gap between a placed body part and the link surface, m."""


@dataclass(frozen=True)
class ContactEvent:
    """One scheduled contact.

    Attributes:
        onset: scheduled start, s (the actual first touch is recorded by the driver).
        kind: ``transient``, ``push``, ``clamp`` or ``guide``.
        region: body region name.
        link: link body touched.
        direction: unit vector in the link's frame from which the part approaches (sampled on the sphere).
        along: where along the link (0..1 of its collision geom's extent) the point lies.
        speed: approach speed of the part (transient, m/s) or advance speed (quasi-static, m/s).
        run_into: the arm runs into a still part in its path (transient); when the link is not moving at
            the onset, the part moves into the arm at ``speed`` instead.
        target_force: force a push, clamp or guide aims at, N.
        hold: time the force is held, s.
        stiffness: stiffness behind the part (person's arm or environment), N/m; 0 for a free part.
        duration: time from onset until the part is removed, s.
    """

    onset: float
    kind: str
    region: str
    link: str
    direction: np.ndarray
    along: float
    speed: float
    run_into: bool
    target_force: float
    hold: float
    stiffness: float
    duration: float

    @property
    def is_collision(self) -> bool:
        return self.kind in COLLISION_KINDS

    @property
    def force_limit(self) -> float:
        """The ISO/TS 15066 force limit of this contact, N: the region's transient limit for a transient
        contact, its quasi-static limit otherwise (`bdob_gym.contacts.body_model.BodyRegion.limit`)."""
        return REGIONS[self.region].limit(transient=self.kind == "transient")


PRESETS: dict[str, ContactSpec] = {
    "off": ContactSpec(rate_per_s=0.0),
    "mixed": ContactSpec(),
    "transient": ContactSpec(mix={"transient": 1.0}),
    "quasi_static": ContactSpec(mix={"push": 0.7, "clamp": 0.3}),
    "guiding": ContactSpec(mix={"guide": 1.0}),
    # The paper's simulation: one transient contact at a random point of link 1 at 1.005 s.
    "paper_sim": ContactSpec(onsets=(1.005,), links=("link1",), mix={"transient": 1.0}, run_into_share=0.0),
}


def preset(name: str) -> ContactSpec:
    """The named contact preset: ``off``, ``mixed``, ``transient``, ``quasi_static``, ``guiding`` or
    ``paper_sim``."""
    if name not in PRESETS:
        raise ValueError(f"unknown contacts preset {name!r}; known: {', '.join(PRESETS)}")
    return PRESETS[name]


def resolve(contacts: ContactSpec | str | float, mix: dict[str, float] | None = None) -> ContactSpec:
    """A `ContactSpec` as given, the preset of that name, or a rate (contacts per second) of the default
    mix, or of ``mix`` when given (the ``contacts`` argument of the environments)."""
    if isinstance(contacts, ContactSpec):
        return contacts
    if isinstance(contacts, str):
        return preset(contacts)
    if isinstance(contacts, (int, float)) and not isinstance(contacts, bool):
        if not (math.isfinite(contacts) and contacts >= 0):
            raise ValueError(f"contacts rate must be a non-negative number per second, got {contacts!r}")
        return ContactSpec(rate_per_s=float(contacts), **({} if mix is None else {"mix": dict(mix)}))
    raise ValueError(f"contacts must be a preset name, a ContactSpec or a rate, got {contacts!r}")
