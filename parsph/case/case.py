"""The resolved case: immutable dataclasses of what a run needs, every default filled in
(made by parsph.case.loader from a case file).

`Case` mirrors the case file: one frozen section object per `[section]` of the schema
(`case.shifting.coefficient` is the file's `[shifting] coefficient`), each with the file's key names,
plus the scene's arrays (`case.fluid`, `case.walls.blocks`, `case.probes`). A component is
handed the section it owns. Values are as the file gives them (dimensionless multiples of dx
stay multiples); lengths derived from several sections are properties of `Case`.
"""
import dataclasses
from dataclasses import asdict, dataclass, field
from typing import Optional, Tuple

import numpy as np

from parsph.errors import CaseError


@dataclass(frozen=True)
class FluidBlock:
    lower: Tuple[float, ...]
    upper: Tuple[float, ...]
    velocity: object          # str name or tuple of floats
    pressure: object          # str name or float
    disorder: float
    seed: int
    shape: str = "box"        # box, or the ellipsoid inscribed in it
    disorder_kind: str = "uniform"    # or solenoidal (parsph.scene.solenoidal_displacement)


@dataclass(frozen=True)
class WallBlock:
    lower: Tuple[float, ...]
    upper: Tuple[float, ...]
    velocity: Tuple[float, ...]   # prescribed, constant
    motion: str = "slide"         # slide: stays in place; translate: moves with its velocity;
    #                               prescribed: rigid motion by expressions of t (parsph.wall_motion)
    displacement: Optional[Tuple[object, ...]] = None   # expressions (str) or numbers, per axis, m
    rotation: object = None       # expression (str) or number, rad
    centre: Optional[Tuple[float, ...]] = None          # m
    axis: Optional[Tuple[float, ...]] = None            # 3D
    mesh: Optional[str] = None    # a [[wall_mesh]]: the resolved mesh file
    points: Optional[np.ndarray] = field(default=None, compare=False, repr=False)   # its particles (k, d), m


_MOTION_KEYS = ("displacement", "rotation", "centre", "axis")


@dataclass(frozen=True)
class Probe:
    name: str
    position: Tuple[float, ...]   # m
    walls: bool = False           # wall particles' pressures in the sum


# -- the sections: field names are the case file's keys (docs/cases.md has their meaning) --

@dataclass(frozen=True)
class DomainSettings:
    lower: Tuple[float, ...]      # m
    upper: Tuple[float, ...]      # m
    periodic: Tuple[bool, ...]    # per axis (resolved: all False when the file has none)
    outflow: str = "remove"       # "remove" or "stop": a fluid particle leaving through an open side


@dataclass(frozen=True)
class ParticlesSettings:
    spacing: float                # dx (m)
    lattice: str


@dataclass(frozen=True)
class PhysicsSettings:
    rho0: float                   # kg/m^d
    c: float                      # m/s
    viscosity: float              # nu (m^2/s); 0: inviscid
    viscosity_eta: float          # eta / h of the laminar term
    viscosity_form: str           # "normalised" or "morris"
    artificial_viscosity: float   # Monaghan alpha; 0: off
    hyperviscosity: float         # B of nu4 = B H^3 |v|max; 0: off
    gravity: Optional[Tuple[float, ...]]   # m/s^2; None: no body force


@dataclass(frozen=True)
class FreeSurfaceSettings:
    detect: bool
    threshold: float              # resolved: dimension - 1/2 when the file has none
    width: float
    band: str                     # "blend" or "conservative" (the band's energy in the Lagrangian)
    wall_tension: bool            # walls may hold negative pressure
    fluid_tension: bool           # fluid rows may hold negative pressure
    wall_lag: float               # a dry-wall switch under wall_lag rho0 |v|max^2 waits a step


@dataclass(frozen=True)
class KernelSettings:
    name: str
    support: float                # H / dx
    skin: float                   # Verlet skin / dx


@dataclass(frozen=True)
class ModelSettings:
    regularisation: str           # resolved: standard or none (parsph.case.regularisation)
    closure: str                  # C0, C1 or none
    c1_density: Optional[str]     # C1 only (resolved: partition when unset); None otherwise


@dataclass(frozen=True)
class ClosureSettings:
    targets: str
    background_pressure: float    # Pa
    filter: int                   # Shepard passes of the filtered targets; 0: off
    damping: float                # tau c / h of the closure damping; 0: off
    jacobian: str
    pc_matrix: str
    petsc: dict                   # PETSc options under the prefix pressure_ (without it)


@dataclass(frozen=True)
class ShiftingSettings:
    coefficient: float            # A; 0: off
    tensile: float                # R
    exponent: int                 # n
    energy: str = "neutral"       # neutral: the energy a shift puts in is taken back from the fluctuation


@dataclass(frozen=True)
class TransportSettings:
    background: float             # p_b / (rho0 c^2); 0: off
    stress: bool                  # the artificial stress term


@dataclass(frozen=True)
class ExactSettings:
    solution: Optional[str]       # a key of parsph.exact.SOLUTIONS, or None
    channel_lower: Optional[float] = None   # poiseuille: y of the walls' faces (m)
    channel_upper: Optional[float] = None
    velocity: Optional[tuple] = None        # instead of a solution: expressions (or numbers), one per axis
    pressure: object = None                 # with velocity: an expression or a number; None: not compared

    @property
    def declared(self):
        """True if the case declares an exact solution (by name or by expressions)."""
        return self.solution is not None or self.velocity is not None

    @property
    def channel(self):
        """(y_lower, y_upper) (m) of the Poiseuille channel, or None."""
        return (self.channel_lower, self.channel_upper) if self.solution == "poiseuille" else None


@dataclass(frozen=True)
class WallsSettings:
    model: str                    # a key of parsph.case.schema.WALL_MODELS
    slip: str = "no_slip"         # the viscous terms' fluid-wall pairs: "no_slip" (kept) or "free" (dropped)
    blocks: Tuple[WallBlock, ...] = ()   # the [[wall]] then the [[wall_mesh]] blocks


@dataclass(frozen=True)
class WallRepulsionSettings:
    strength: float               # D / c^2; used only with walls
    radius: float                 # r0 / dx


@dataclass(frozen=True)
class TimeSettings:
    dt: Optional[float]           # s; None: the CFL rule
    cfl: float
    cfl_force: float
    integrator: str
    t_end: float                  # s


@dataclass(frozen=True)
class ChecksSettings:
    max_energy_growth: float      # multiple of the energy scale; 0: off
    max_volume_error: float
    energy_warning: float = 0.01  # fraction of the energy scale; 0: off (not in the fingerprint)
    max_outflow: float = 0.05     # fraction of the initial fluid mass


@dataclass(frozen=True)
class CheckpointSettings:
    every: Optional[int]          # steps
    minutes: Optional[float]      # wall minutes
    keep: int


@dataclass(frozen=True)
class OutputSettings:
    directory: str                # resolved: out/<name> when the file has none
    every: int
    progress_every: int
    fields: Tuple[str, ...] = ()  # parsph.output_fields beyond the default ones
    probe_every: int = 1


@dataclass(frozen=True)
class Scales:
    """The model's own scales: what a dimensionless parameter is made dimensional with."""
    dimension: int
    dx: float                     # spacing (m)
    H: float                      # support radius (m)
    support: float                # H / dx
    rho0: float                   # kg/m^d
    c: float                      # m/s


# section name (the case file's) -> its class
SECTIONS = {"domain": DomainSettings, "particles": ParticlesSettings, "physics": PhysicsSettings,
            "free_surface": FreeSurfaceSettings, "kernel": KernelSettings, "model": ModelSettings,
            "closure": ClosureSettings, "shifting": ShiftingSettings, "transport": TransportSettings,
            "exact": ExactSettings, "walls": WallsSettings, "wall_repulsion": WallRepulsionSettings,
            "time": TimeSettings, "checks": ChecksSettings, "checkpoint": CheckpointSettings,
            "output": OutputSettings}

# the flat names of the cases before sections (run.json's "case" and the fingerprints of earlier
# checkpoints are written with them): flat name -> "section.key"
FLAT = {"lower": "domain.lower", "upper": "domain.upper", "periodic": "domain.periodic",
        "spacing": "particles.spacing", "lattice": "particles.lattice", "rho0": "physics.rho0", "c": "physics.c",
        "kernel": "kernel.name", "support": "kernel.support", "skin_dx": "kernel.skin",
        "closure": "model.closure", "c1_density": "model.c1_density",
        "targets": "closure.targets", "background_pressure": "closure.background_pressure",
        "jacobian": "closure.jacobian", "pc_matrix": "closure.pc_matrix", "closure_petsc": "closure.petsc",
        "dt": "time.dt", "cfl": "time.cfl", "cfl_force": "time.cfl_force", "integrator": "time.integrator",
        "viscosity": "physics.viscosity", "gravity": "physics.gravity",
        "artificial_viscosity": "physics.artificial_viscosity", "viscosity_form": "physics.viscosity_form",
        "viscosity_eta": "physics.viscosity_eta", "closure_filter": "closure.filter",
        "closure_damping": "closure.damping", "free_surface": "free_surface.detect",
        "surface_threshold": "free_surface.threshold", "surface_width": "free_surface.width",
        "wall_tension": "free_surface.wall_tension", "shifting": "shifting.coefficient",
        "shifting_tensile": "shifting.tensile", "shifting_exponent": "shifting.exponent",
        "transport": "transport.background",
        "transport_stress": "transport.stress", "wall_repulsion": "wall_repulsion.strength",
        "wall_model": "walls.model", "wall_repulsion_radius": "wall_repulsion.radius", "t_end": "time.t_end",
        "output_directory": "output.directory", "checkpoint_every": "checkpoint.every",
        "checkpoint_minutes": "checkpoint.minutes", "checkpoint_keep": "checkpoint.keep",
        "output_every": "output.every", "progress_every": "output.progress_every",
        "max_energy_growth": "checks.max_energy_growth", "max_volume_error": "checks.max_volume_error",
        "output_fields": "output.fields", "probe_every": "output.probe_every",
        "exact_solution": "exact.solution", "exact_channel": "exact.channel"}
# the order of the flat fields (that of the cases before sections; the fingerprint's JSON is sorted)
_FLAT_HEAD = ("file", "name", "description", "dimension")


@dataclass(frozen=True)
class Case:
    """A validated case with every default filled in: the file's sections. Lengths in m, times in s."""

    file: str
    name: str
    description: str
    dimension: int
    domain: DomainSettings
    particles: ParticlesSettings
    physics: PhysicsSettings
    free_surface: FreeSurfaceSettings
    kernel: KernelSettings
    model: ModelSettings
    closure: ClosureSettings
    shifting: ShiftingSettings
    transport: TransportSettings
    exact: ExactSettings
    walls: WallsSettings
    wall_repulsion: WallRepulsionSettings
    time: TimeSettings
    checks: ChecksSettings
    checkpoint: CheckpointSettings
    output: OutputSettings
    constants: dict = field(default_factory=dict)   # [constants]: name -> number, for the expressions
    fluid: Tuple[FluidBlock, ...] = ()
    probes: Tuple[Probe, ...] = ()
    tolerances: Optional[str] = None        # the --tolerances preset, if any
    preset: Tuple[str, ...] = ()            # "section.key = value" the preset set (the case did not)

    # -- derived from several sections (never stored, so that replace() cannot leave them stale) --
    @property
    def mass(self):
        """Particle mass rho0 dx^d (kg, per unit depth in 2D)."""
        return self.physics.rho0 * self.particles.spacing ** self.dimension

    @property
    def support_radius(self):
        """H = support dx (m)."""
        return self.kernel.support * self.particles.spacing

    @property
    def scales(self):
        """The model's own scales (Scales), handed to a component with its section."""
        return Scales(self.dimension, self.particles.spacing, self.support_radius, self.kernel.support,
                      self.physics.rho0, self.physics.c)

    @property
    def skin_width(self):
        """The Verlet skin (m)."""
        return self.kernel.skin * self.particles.spacing

    def get(self, key):
        """The value of "section.key" (a case file's key name) or of a top-level field."""
        if "." not in key:
            return getattr(self, key)
        sec, k = key.split(".", 1)
        return getattr(getattr(self, sec), k)

    def to_flat(self):
        """The resolved case as the flat dict of the cases before sections (run.json's "case";
        the fingerprint's input), derived lengths included; JSON-ready."""
        d = {k: getattr(self, k) for k in _FLAT_HEAD}
        d.update({flat: self.get(path) for flat, path in FLAT.items()})
        d["closure_petsc"] = dict(d["closure_petsc"])
        d["fluid"] = [asdict(b) for b in self.fluid]
        # a prescribed motion's keys only where a block has them (the fingerprints of earlier cases stay)
        d["walls"] = [{k: v for k, v in asdict(b).items() if k != "points" and not (k in _MOTION_KEYS and v is None)} | (
            {"particles": len(b.points)} if b.points is not None else {}) for b in self.walls.blocks]
        d["probes"] = [asdict(p) for p in self.probes]
        d["tolerances"], d["preset"] = self.tolerances, list(self.preset)
        d["support_radius"], d["skin"] = self.support_radius, self.skin_width
        d["shifting_length"] = 0.0      # the removed [shifting] length at the value that is l = H
        # keys added later appear only when set, so that earlier cases keep their dicts
        if self.shifting.coefficient > 0 and self.shifting.energy != "free":
            d["shifting_energy"] = self.shifting.energy      # runs before it had the free shift
        if self.physics.hyperviscosity > 0:
            d["hyperviscosity"] = self.physics.hyperviscosity
        if self.walls.slip != "no_slip":
            d["wall_slip"] = self.walls.slip
        if self.domain.outflow != "remove":
            d["outflow"] = self.domain.outflow
        if self.checks.max_outflow != 0.05:
            d["max_outflow"] = self.checks.max_outflow
        if self.constants:
            d["constants"] = dict(self.constants)
        if self.exact.velocity is not None:
            d["exact_velocity"], d["exact_pressure"] = list(self.exact.velocity), self.exact.pressure
        return d


    def replace(self, **changes):
        """A copy with `changes`, checked again as the loader checks a file. Keys are the case
        file's "section.key" names (pass them as **{"time.t_end": 2.0}) or top-level fields."""
        top, nested = {}, {}
        for key, value in changes.items():
            if "." in key:
                sec, k = key.split(".", 1)
                if sec not in SECTIONS or k not in {f.name for f in dataclasses.fields(SECTIONS[sec])}:
                    raise TypeError(f"Case.replace: no key {key!r}")
                nested.setdefault(sec, {})[k] = value
            else:
                top[key] = value
        for sec, kv in nested.items():
            top[sec] = dataclasses.replace(top.get(sec, getattr(self, sec)), **kv)
        new = dataclasses.replace(self, **top)
        new.check()
        return new

    def check(self):
        """CaseError (naming the case's file and key) if the resolved values contradict each
        other: what load_case checks across keys, for a case changed after loading."""
        for key in ("particles.spacing", "physics.c", "time.t_end"):
            value = self.get(key)
            if not value > 0:
                raise CaseError(self.file, key, f"= {value:g} is out of range; allowed: a number > 0")
        if self.kernel.support <= 1:
            raise CaseError(self.file, "kernel.support",
                            f"= {self.kernel.support:g} dx is out of range; allowed: > 1 dx")
        check_periodic(self.file, self.domain.lower, self.domain.upper, self.domain.periodic,
                       self.particles.spacing, self.support_radius)
        dt, t_end = self.time.dt, self.time.t_end
        if dt is not None and t_end < dt:
            raise CaseError(self.file, "time.t_end", f"= {t_end:g} is shorter than one time step dt = {dt:g}")


def check_periodic(file, lower, upper, periodic, dx, h):
    """CaseError unless the spacing dx tiles every periodic axis and the support radius h (m)
    is at most half of it."""
    for a, per in enumerate(periodic):
        if per:
            L = upper[a] - lower[a]
            n = L / dx
            if abs(n - round(n)) > 1e-6 * max(1.0, n):
                raise CaseError(file, "particles.spacing",
                                f"= {dx:g} does not tile periodic axis {a} of length {L:g}: "
                                "the length must be a multiple of the spacing")
            if L < 2 * h:
                raise CaseError(file, "kernel.support",
                                f"support radius {h:g} m is more than half the periodic length {L:g} m of axis {a}")
