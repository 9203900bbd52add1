"""Ablation of the adaptive band (Jung et al. 2014, eq. 20) against its alternatives, scored with the
benchmark's metrics (issue 6, item 5).

    Q_band(s) = s K_noise / ((s + K_noise)(s + V w_max(t) + U)),   w_max = max_i |q'_i|,   V = 2(n - 1)

One factor at a time around the paper's choice (``bdob`` with its defaults: V = 2(n - 1), U = 2 rad/s,
K_noise = 100 rad/s, model-compensated momentum base):

- ``V``: 0 .. 2 x 2(n - 1) (V = 0 is a fixed band at w_L = U);
- ``U``: the corner at standstill;
- ``K_noise``: the low-pass corner against sensor noise;
- ``band``: the fixed band of Jung et al. 2012 (constant w_L) against the adaptive band;
- ``base``: the model-compensated base (momentum residual with the nominal M, C, G) against the model-free
  DOB base (diagonal inertia, no model compensation), with ROB and DOB themselves for reference.

Protocol (the benchmark's, `bdob_gym.benchmark.runner`): per physical robot (``plant_seed``: a model-error
and sensor-offset draw) collision-free episodes are recorded for calibration and test episodes with
transient human contacts (`bdob_gym.benchmark.episodes`); every episode is recorded **once** and every
variant is replayed offline over the same recordings. Each variant is calibrated on the collision-free
recordings of the same robot (thresholds 25 % above the collision-free peak), then scored on the test
recordings with the benchmark's event matching (`bdob_gym.benchmark.matching`) and metrics
(`bdob_gym.benchmark.report.summarize`): detection rate, false alarms per hour of collision-free time,
median and 95th-percentile delay from the first touch, ROC AUC. Closed-loop force metrics need a
simulation per variant and are left out (open-loop replay only). The false-alarm / delay trade-off is the
same scoring at the threshold scales ``TRADEOFF_SCALES`` x the calibrated thresholds.

`record` records, `run` scores; `bdob_gym.paper.ablation_report` renders the result (both used by
`bdob_gym.paper.reproduce`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from bdob_gym import detectors
from bdob_gym.benchmark import episodes, matching, report
from bdob_gym.benchmark.runner import CALIBRATION_MARGIN, _replay
from bdob_gym.benchmark.suites import Scenario, stable_seed
from bdob_gym.detectors.base import Recording, StopRule
from bdob_gym.envs.stop_signal import StopSignalEnv
from bdob_gym.nominal import NominalModel, TermsBatch
from bdob_gym.robots import catalogue

GROUPS = ("V", "U", "K_noise", "band", "base")
TRADEOFF_SCALES = (0.5, 0.71, 1.0, 1.41, 2.0, 2.83, 4.0)
"""Threshold scales (x the calibrated thresholds) of the false-alarm / delay trade-off."""
KINDS = {"transient": ("transient",), "quasi_static": ("push", "clamp")}
"""Collision kinds reported apart: impacts, and quasi-static pushes and clamps."""
PAPER_U = 2.0
PAPER_K_NOISE = 100.0
TASKS = {"keti7": "paper_cycle"}
DISTAL_LINKS = ("link3", "link4", "link5", "link6", "link7")
"""Links the sweep's contacts hit: beyond the first two joints. A contact on the base or shoulder links
(within about 0.1 m of the first two axes on keti7 and panda) loads mostly the base: its joint torques lie
at the noise level for any joint-torque detector (measured: a 280 N thigh impact on keti7's link2 moves
BdDOB by 0.6 N m), so it would dilute every variant's detection rate alike."""


@dataclass(frozen=True)
class Variant:
    """One detector configuration of the sweep.

    Attributes:
        group: the factor it varies (one of ``GROUPS``).
        label: short name for tables and plots.
        detector: registry name (``bdob``, ``fixed_band_dob``, ``rob``, ``dob``).
        params: keyword parameters of the detector (its ``Params`` fields).
        value: the swept value (for plots), or None for a categorical one.
        paper: True for the paper's choice (the reference point of every group).
    """

    group: str
    label: str
    detector: str
    params: dict = field(default_factory=dict)
    value: float | None = None
    paper: bool = False

    def __post_init__(self) -> None:
        if self.group not in GROUPS:
            raise ValueError(f"group must be one of {GROUPS}, got {self.group!r}")
        detectors.detector_class(self.detector)  # an unknown name fails here

    def make(self, robot, nominal: NominalModel, stop: StopRule | None = None) -> detectors.Detector:
        return detectors.make(self.detector, robot, nominal=nominal, stop=stop, **self.params)


@dataclass(frozen=True)
class Grid:
    """The swept values. ``V_factors`` are multiples of 2(n - 1); the others are rad/s."""

    V_factors: tuple[float, ...] = (0.0, 0.25, 0.5, 1.0, 1.5, 2.0)
    U: tuple[float, ...] = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0)
    K_noise: tuple[float, ...] = (25.0, 50.0, 100.0, 200.0, 400.0)
    w_low: tuple[float, ...] = (2.0, 5.0, 10.0, 20.0, 50.0)

    def __post_init__(self) -> None:
        for name in ("V_factors", "U", "K_noise", "w_low"):
            values = getattr(self, name)
            if not values or any(not (math.isfinite(v) and v >= 0) for v in values):
                raise ValueError(f"{name} must be a non-empty tuple of non-negative numbers, got {values!r}")
        for name in ("U", "K_noise", "w_low"):
            if min(getattr(self, name)) <= 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")


QUICK_GRID = Grid(V_factors=(0.0, 1.0, 2.0), U=(2.0, 20.0), K_noise=(50.0, 100.0), w_low=(10.0,))


def variants(dof: int, grid: Grid = Grid()) -> list[Variant]:
    """The sweep for an arm of ``dof`` joints: one factor at a time around the paper's choice; the paper's
    choice appears once per group (so every group's table holds its reference)."""
    v_paper = 2.0 * (dof - 1)
    out: list[Variant] = []
    for f in grid.V_factors:
        V = f * v_paper
        out.append(Variant("V", f"V={V:g}", "bdob", {"V": V}, V, paper=math.isclose(V, v_paper)))
    for U in grid.U:
        out.append(Variant("U", f"U={U:g}", "bdob", {"U": U}, U, paper=math.isclose(U, PAPER_U)))
    for k in grid.K_noise:
        out.append(
            Variant(
                "K_noise", f"K_noise={k:g}", "bdob", {"k_noise": k}, k, paper=math.isclose(k, PAPER_K_NOISE)
            )
        )
    out.append(Variant("band", "adaptive (paper)", "bdob", {}, None, paper=True))
    for w in grid.w_low:
        out.append(Variant("band", f"fixed w_L={w:g}", "fixed_band_dob", {"w_low": w}, w))
    out += [
        Variant("base", "BdDOB momentum (paper)", "bdob", {}, None, paper=True),
        Variant("base", "BdDOB model-free (DOB base)", "bdob", {"base": "dob"}),
        Variant("base", "fixed band, DOB base", "fixed_band_dob", {"base": "dob"}),
        Variant("base", "ROB", "rob"),
        Variant("base", "DOB", "dob"),
    ]
    return out


@dataclass(frozen=True)
class Plant:
    """Recordings of one physical robot: collision-free calibration runs and test runs with contacts,
    each with its nominal terms (computed once, shared by every variant)."""

    plant_seed: int
    calibration: tuple[tuple[Recording, TermsBatch], ...]
    tests: tuple[tuple[episodes.Episode, TermsBatch], ...]


@dataclass(frozen=True)
class Dataset:
    """Everything the sweep replays on one robot."""

    robot: str
    task: str
    model_error: str
    sensors: str
    duration_s: float
    contacts: tuple[str, ...]
    plants: tuple[Plant, ...]

    @property
    def collisions(self) -> int:
        return sum(sum(c.collision for c in e.contacts) for p in self.plants for e, _ in p.tests)


def record(
    robot: str,
    *,
    plants: int = 3,
    calibration_episodes: int = 2,
    test_episodes: int = 3,
    duration_s: float = 8.0,
    model_error: str = "paper",
    sensors: str = "realistic",
    contacts: tuple[str, ...] = ("transient", "quasi_static"),
    links: tuple[str, ...] | None = DISTAL_LINKS,
) -> Dataset:
    """Record the sweep's episodes on ``robot`` (benchmark scenarios, seeds from the names, so a rerun
    gives the same data): ``plants`` physical robots, each with ``calibration_episodes`` collision-free
    and ``test_episodes`` contact episodes per benchmark contact preset in ``contacts`` (transient impacts
    and quasi-static pushes and clamps by default: a high-pass corner that suits impacts may miss a slowly
    rising push), ``duration_s`` seconds each, the contacts on ``links`` (None: every link)."""
    if not contacts or "off" in contacts:
        raise ValueError(f"contacts must name contact presets (not 'off'), got {contacts!r}")
    for name, value in (
        ("plants", plants),
        ("calibration_episodes", calibration_episodes),
        ("test_episodes", test_episodes),
    ):
        if not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    if not (math.isfinite(duration_s) and duration_s >= 1.0):
        raise ValueError(f"duration_s must be at least 1 s, got {duration_s!r}")
    rob = catalogue.make(robot)
    nominal = NominalModel(rob)
    task = TASKS.get(robot, "pick_place")
    out = []
    for p in range(plants):
        plant_seed = stable_seed("ablation", robot, model_error, sensors, p)

        def scenario(kind: str, i: int, _p: int = plant_seed) -> Scenario:
            seed = stable_seed("ablation", robot, kind, _p, i)
            return Scenario(robot, task, "normal", model_error, sensors, kind, duration_s, seed, _p)

        def with_terms(e: episodes.Episode):
            return nominal.terms_batch(e.recording.q, e.recording.dq)

        cal = [_run(scenario("off", i), None) for i in range(calibration_episodes)]
        tests = [_run(scenario(kind, i), links) for kind in contacts for i in range(test_episodes)]
        out.append(
            Plant(
                plant_seed,
                tuple((e.recording, with_terms(e)) for e in cal),
                tuple((e, with_terms(e)) for e in tests),
            )
        )
    return Dataset(robot, task, model_error, sensors, duration_s, tuple(contacts), tuple(out))


def _run(scenario: Scenario, links: tuple[str, ...] | None) -> episodes.Episode:
    """`bdob_gym.benchmark.episodes.run` with the contacts restricted to ``links``."""
    spec = episodes.contact_spec(scenario.contacts)
    if links is not None and spec.enabled:
        spec = dataclasses.replace(spec, links=links)
    env = StopSignalEnv(
        scenario.robot,
        task=scenario.task,
        speed=scenario.speed,
        model_error=scenario.model_error,
        sensors=scenario.sensors,
        contacts=spec,
        default_steps=round(scenario.duration_s / 1e-3),
        hold_after_stop_s=math.inf,  # as the benchmark's make_env
    )
    episode = episodes.run_env(env, scenario.seed, scenario.plant_seed)
    env.close()
    return episode


def score(data: Dataset, variant: Variant) -> dict:
    """Calibrate ``variant`` per plant, replay it on every test recording, and summarise with the
    benchmark's metrics; adds the trade-off points (``tradeoff``: per threshold scale, false alarms per
    hour, median delay, detection rate) and the mean calibrated threshold (``threshold_nm_mean``)."""
    rob = catalogue.make(data.robot)
    nominal = NominalModel(rob)
    rows, thresholds = [], []
    per_scale = {
        s: {
            "false_alarms": 0,
            "free_s": 0.0,
            "windows": 0,
            "false_windows": 0,
            "delays": [],
            "detected": 0,
            "collisions": 0,
        }
        for s in TRADEOFF_SCALES
    }
    for plant in data.plants:
        det = variant.make(rob, nominal)
        rule = detectors.calibrate(det, plant.calibration, margin=CALIBRATION_MARGIN)
        thresholds.append(rule.thresholds)
        for k, (episode, terms) in enumerate(plant.tests):
            row = {"status": "ok", "key": f"{plant.plant_seed}|{k}", "closed": {"collisions": []}}
            row.update(_replay(det, episode, terms, rule.thresholds))
            rows.append(row)
            signal = det.evaluate(episode.recording, terms)
            fault = signal.fault != ""
            finite = np.where(np.isfinite(signal.signal), signal.signal, 0.0)
            for s in TRADEOFF_SCALES:
                alarm = (StopRule(thresholds=rule.thresholds * s).levels(finite) == 2) | fault
                m = matching.match(episode.recording.t, alarm, fault, episode.contacts)
                acc = per_scale[s]
                acc["false_alarms"] += m.false_alarms
                acc["free_s"] += m.free_time_s
                acc["windows"] += m.free_windows
                acc["false_windows"] += m.false_windows
                acc["delays"] += [d for d in m.delay_ms if d is not None]
                acc["detected"] += sum(m.detected)
                acc["collisions"] += len(m.detected)
    summary = report.summarize(rows, variant.label, f"ablation-{data.robot}")
    for kind, names in KINDS.items():
        hits = [c["detected"] for r in rows for c in r["collisions"] if c["kind"] in names]
        summary[f"detection_rate_{kind}"] = sum(hits) / len(hits) if hits else None
        summary[f"collisions_{kind}"] = len(hits)
    summary.pop("roc", None)
    summary.update(
        robot=data.robot,
        group=variant.group,
        label=variant.label,
        detector_name=variant.detector,
        params=dict(variant.params),
        value=variant.value,
        paper=variant.paper,
        threshold_nm_mean=float(np.mean(thresholds)),
        free_time_s=float(sum(r["free_time_s"] for r in rows)),
        tradeoff=[
            {
                "scale": s,
                "false_alarms_per_hour": (
                    acc["false_alarms"] / (acc["free_s"] / 3600.0) if acc["free_s"] else None
                ),
                "false_positive_rate": acc["false_windows"] / acc["windows"] if acc["windows"] else None,
                "delay_ms_median": float(np.median(acc["delays"])) if acc["delays"] else None,
                "detection_rate": acc["detected"] / acc["collisions"] if acc["collisions"] else None,
            }
            for s, acc in per_scale.items()
        ],
    )
    return {k: report._nan_to_none(v) for k, v in summary.items()}


def run(datasets: list[Dataset], grid: Grid = Grid()) -> list[dict]:
    """Score every variant of ``grid`` on every dataset; one row per (robot, variant), in grid order."""
    rows = []
    for data in datasets:
        dof = catalogue.make(data.robot).dof
        rows += [score(data, v) for v in variants(dof, grid)]
    return rows
