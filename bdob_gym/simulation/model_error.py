"""Model error: how the true plant differs from the nominal model (docs/design.md; Jung et al. 2014, eq. 8).

``tau_err = dM q'' + dC q' + dG + tau_f,true - tau_f,nominal`` with ``dX = X_true - X_nominal``. The error is
applied to the plant only (MuJoCo arrays, no recompiling); the nominal model keeps the catalogue values.

`ModelErrorSpec` states the error as distributions (validated at construction); `ModelErrorSpec.sample`
draws a concrete `ModelError` from a seeded generator; `ModelError.apply` writes it into a MuJoCo model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from bdob_gym.robots.scene import Scene


def _check(
    name: str, value: float, low: float = 0.0, high: float = math.inf, high_open: bool = False
) -> None:
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if value < low or value > high or (high_open and value >= high):
        bound = f"[{low}, {high})" if high_open else f"[{low}, {high}]"
        raise ValueError(f"{name} must lie in {bound}, got {value!r}")


@dataclass(frozen=True)
class ModelErrorSpec:
    """Distribution of the model error, per link and per joint.

    Attributes:
        mass_scale: half-width a of the link mass factor, true mass = nominal * U(1 - a, 1 + a); in [0, 1).
        inertia_scale: half-width of the factor on each link's rotational inertia about its centre of mass.
        com_offset_m: each link's centre of mass moves by U(-c, c) per axis, m (body frame).
        payload_mass_kg: unmodelled payload welded to the flange, kg (the paper's simulation: 5 kg).
        payload_com_m: payload centre of mass in the flange frame, m.
        payload_radius_m: the payload is a solid sphere of this radius (inertia 2/5 m r^2), m.
        viscous_friction: unmodelled viscous friction per joint, U(0, b), N m s/rad.
        coulomb_friction: unmodelled Coulomb friction per joint, U(0, c), N m.
        armature_scale: half-width of the factor on each joint's reflected rotor inertia (armature).
    """

    mass_scale: float = 0.0
    inertia_scale: float = 0.0
    com_offset_m: float = 0.0
    payload_mass_kg: float = 0.0
    payload_com_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    payload_radius_m: float = 0.05
    viscous_friction: float = 0.0
    coulomb_friction: float = 0.0
    armature_scale: float = 0.0

    def __post_init__(self) -> None:
        _check("mass_scale", self.mass_scale, high=1.0, high_open=True)
        _check("inertia_scale", self.inertia_scale, high=1.0, high_open=True)
        _check("armature_scale", self.armature_scale, high=1.0, high_open=True)
        for name in ("com_offset_m", "payload_mass_kg", "viscous_friction", "coulomb_friction"):
            _check(name, getattr(self, name))
        _check("payload_radius_m", self.payload_radius_m)
        com = tuple(float(c) for c in self.payload_com_m)
        if len(com) != 3 or not all(math.isfinite(c) for c in com):
            raise ValueError(f"payload_com_m must be 3 finite numbers, got {self.payload_com_m!r}")
        object.__setattr__(self, "payload_com_m", com)

    def sample(self, scene: Scene, rng: np.random.Generator) -> ModelError:
        """Draw one concrete error for ``scene``'s links and joints from ``rng``."""
        n_links, n = len(scene.link_body_ids), scene.robot.dof
        return ModelError(
            mass_factor=rng.uniform(1 - self.mass_scale, 1 + self.mass_scale, n_links),
            inertia_factor=rng.uniform(1 - self.inertia_scale, 1 + self.inertia_scale, n_links),
            com_offset=rng.uniform(-self.com_offset_m, self.com_offset_m, (n_links, 3)),
            payload_mass=self.payload_mass_kg,
            payload_com=np.array(self.payload_com_m),
            payload_radius=self.payload_radius_m,
            viscous=rng.uniform(0.0, self.viscous_friction, n),
            coulomb=rng.uniform(0.0, self.coulomb_friction, n),
            armature_factor=rng.uniform(1 - self.armature_scale, 1 + self.armature_scale, n),
        )


PRESETS: dict[str, ModelErrorSpec] = {
    "exact": ModelErrorSpec(),
    "moderate": ModelErrorSpec(
        mass_scale=0.1,
        inertia_scale=0.1,
        com_offset_m=0.005,
        payload_mass_kg=0.5,
        viscous_friction=0.05,
        coulomb_friction=0.2,
        armature_scale=0.1,
    ),
    # The paper's experiment (section 4.2): mass and inertia of every link wrong by about 30%, plus the
    # friction and rotor inertia a real arm has and its model lacks.
    "paper": ModelErrorSpec(
        mass_scale=0.3,
        inertia_scale=0.3,
        com_offset_m=0.01,
        viscous_friction=0.1,
        coulomb_friction=0.5,
        armature_scale=0.2,
    ),
    # The paper's simulation (section 4.1): a 5 kg mass at the end effector that the model does not contain.
    "paper_sim": ModelErrorSpec(payload_mass_kg=5.0),
}


def preset(name: str) -> ModelErrorSpec:
    """The named model-error preset: ``exact``, ``moderate``, ``paper`` or ``paper_sim``."""
    if name not in PRESETS:
        raise ValueError(f"unknown model error preset {name!r}; known: {', '.join(PRESETS)}")
    return PRESETS[name]


def resolve(model_error: ModelErrorSpec | str) -> ModelErrorSpec:
    """A `ModelErrorSpec` as given, or the preset of that name (the ``model_error`` argument of the
    simulations and environments)."""
    if isinstance(model_error, str):
        return preset(model_error)
    if not isinstance(model_error, ModelErrorSpec):
        raise ValueError(f"model_error must be a ModelErrorSpec or a preset name, got {model_error!r}")
    return model_error


@dataclass(frozen=True)
class ModelError:
    """One concrete model error (arrays per link of ``Scene.link_body_ids`` or per joint)."""

    mass_factor: np.ndarray
    inertia_factor: np.ndarray
    com_offset: np.ndarray
    payload_mass: float
    payload_com: np.ndarray
    payload_radius: float
    viscous: np.ndarray
    coulomb: np.ndarray
    armature_factor: np.ndarray

    def __post_init__(self) -> None:
        for f in fields(self):
            value = np.asarray(getattr(self, f.name), dtype=float)
            if not np.all(np.isfinite(value)):
                raise ValueError(f"model error {f.name} must be finite, got {value}")
            object.__setattr__(self, f.name, value if value.ndim else float(value))
        for name in ("mass_factor", "inertia_factor", "armature_factor"):
            if np.any(getattr(self, name) <= 0):
                raise ValueError(f"model error {name} must be positive, got {getattr(self, name)}")
        for name in ("payload_mass", "payload_radius", "viscous", "coulomb"):
            if np.any(np.asarray(getattr(self, name)) < 0):
                raise ValueError(f"model error {name} must be non-negative")

    def check_shapes(self, scene: Scene) -> None:
        n_links, n = len(scene.link_body_ids), scene.robot.dof
        expected = {
            "mass_factor": (n_links,),
            "inertia_factor": (n_links,),
            "com_offset": (n_links, 3),
            "payload_com": (3,),
            "viscous": (n,),
            "coulomb": (n,),
            "armature_factor": (n,),
        }
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                raise ValueError(
                    f"model error {name} has shape {getattr(self, name).shape}, expected {shape}"
                )

    def apply(self, scene: Scene, model, nominal: CatalogueValues) -> None:
        """Write the true parameters into ``model`` (a compiled copy of ``scene.model``).

        Starts from the catalogue values in ``nominal`` every time, so applying a new error per episode
        never accumulates.
        """
        self.check_shapes(scene)
        nominal.restore(model)
        links = scene.link_body_ids
        model.body_mass[links] = nominal.body_mass[links] * self.mass_factor
        model.body_inertia[links] = nominal.body_inertia[links] * self.inertia_factor[:, None]
        model.body_ipos[links] = nominal.body_ipos[links] + self.com_offset
        b = scene.payload_body_id
        model.body_mass[b] = self.payload_mass
        model.body_inertia[b] = 0.4 * self.payload_mass * self.payload_radius**2
        model.body_ipos[b] = self.payload_com
        dofs = scene.dof_adr
        model.dof_damping[dofs] = nominal.dof_damping[dofs] + self.viscous
        model.dof_armature[dofs] = nominal.dof_armature[dofs] * self.armature_factor


@dataclass(frozen=True)
class CatalogueValues:
    """Copies of the MuJoCo arrays that a model error changes, as compiled from the catalogue MJCF."""

    body_mass: np.ndarray
    body_inertia: np.ndarray
    body_ipos: np.ndarray
    dof_damping: np.ndarray
    dof_armature: np.ndarray

    @classmethod
    def of(cls, model) -> CatalogueValues:
        return cls(**{f.name: getattr(model, f.name).copy() for f in fields(cls)})

    def restore(self, model) -> None:
        for f in fields(self):
            getattr(model, f.name)[:] = getattr(self, f.name)
