"""The resolved case: immutable dataclasses of what a run needs, every default filled in
(made by parsph.case.loader from a case file)."""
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


@dataclass(frozen=True)
class WallBlock:
    lower: Tuple[float, ...]
    upper: Tuple[float, ...]
    velocity: Tuple[float, ...]   # prescribed, constant
    motion: str = "slide"         # slide: stays in place; translate: moves with its velocity
    mesh: Optional[str] = None    # a [[wall_mesh]]: the resolved mesh file
    points: Optional[np.ndarray] = field(default=None, compare=False, repr=False)   # its particles (k, d), m


@dataclass(frozen=True)
class Probe:
    name: str
    position: Tuple[float, ...]   # m
    walls: bool = False           # wall particles' pressures in the sum


@dataclass(frozen=True)
class Case:
    """A validated case with every default filled in. Lengths in m, times in s."""

    file: str
    name: str
    description: str
    dimension: int
    lower: Tuple[float, ...]
    upper: Tuple[float, ...]
    periodic: Tuple[bool, ...]
    spacing: float
    lattice: str
    fluid: Tuple[FluidBlock, ...]
    walls: Tuple[WallBlock, ...]
    rho0: float
    c: float
    kernel: str
    support: float            # multiple of spacing
    skin_dx: float            # Verlet skin, multiple of spacing
    closure: str
    c1_density: Optional[str]      # C1 only: partition (default), kernel, offset
    targets: str
    background_pressure: float
    jacobian: str
    pc_matrix: str
    closure_petsc: dict
    dt: Optional[float]      # None: CFL rule
    cfl: float
    cfl_force: float
    integrator: str
    viscosity: float
    gravity: Optional[Tuple[float, ...]]   # None: no body force
    artificial_viscosity: float            # Monaghan alpha; 0: off
    viscosity_form: str                    # "normalised" or "morris"
    viscosity_eta: float                   # eta / h of the laminar term
    closure_filter: int                    # Shepard passes of the filtered targets; 0: off
    closure_damping: float                 # tau c / h of the closure damping; 0: off
    free_surface: bool
    surface_threshold: float
    surface_width: float
    wall_tension: bool                     # walls may hold negative pressure (free-surface scenes)
    shifting: float           # A; 0: off
    shifting_tensile: float   # R
    shifting_exponent: int    # n
    shifting_length: float    # l (m) in dr = -A l U dt grad C; 0: the support radius H
    transport: float          # p_b / (rho0 c^2) of the transport velocity; 0: off
    transport_stress: bool    # the artificial stress term of the transport velocity
    wall_repulsion: float     # D / c^2; used only with walls
    wall_model: str           # [walls] model: a key of parsph.case.schema.WALL_MODELS
    wall_repulsion_radius: float   # r0 / dx
    t_end: float
    output_directory: str
    checkpoint_every: Optional[int]
    checkpoint_minutes: Optional[float]
    checkpoint_keep: int
    output_every: int
    progress_every: int
    max_energy_growth: float  # multiple of the energy scale; 0: off
    max_volume_error: float
    probes: Tuple[Probe, ...] = ()
    output_fields: Tuple[str, ...] = ()    # [output] fields: parsph.output_fields beyond the default ones
    probe_every: int = 1
    exact_solution: Optional[str] = None    # [exact] solution (parsph/exact.py), if the case declares one
    exact_channel: Optional[Tuple[float, float]] = None   # y of the Poiseuille channel's walls (m)
    tolerances: Optional[str] = None        # the --tolerances preset, if any
    preset: Tuple[str, ...] = ()            # "section.key = value" the preset set (the case did not)

    # -- derived from the input (never stored, so that replace() cannot leave them stale) --
    @property
    def mass(self):
        """Particle mass rho0 dx^d (kg, per unit depth in 2D)."""
        return self.rho0 * self.spacing ** self.dimension

    @property
    def support_radius(self):
        """H = support dx (m)."""
        return self.support * self.spacing

    @property
    def shift_length(self):
        """l (m) of particle shifting's diffusivity A l |v|max: [shifting] length, or H."""
        return self.shifting_length if self.shifting_length > 0 else self.support_radius

    @property
    def skin(self):
        """The Verlet skin (m)."""
        return self.skin_dx * self.spacing

    def to_dict(self):
        """JSON-ready resolved case (for run.json), derived lengths included."""
        d = asdict(self)
        d["support_radius"], d["skin"] = self.support_radius, self.skin
        d["fluid"] = [asdict(b) for b in self.fluid]
        d["walls"] = [{k: v for k, v in asdict(b).items() if k != "points"} | (
            {"particles": len(b.points)} if b.points is not None else {}) for b in self.walls]
        return d

    def replace(self, **changes):
        """A copy with `changes` (field names), checked again as the loader checks a file."""
        import dataclasses
        new = dataclasses.replace(self, **changes)
        new.check()
        return new

    def check(self):
        """CaseError (naming the case's file and key) if the resolved values contradict each
        other: what load_case checks across keys, for a case changed after loading."""
        for key, value in (("particles.spacing", self.spacing), ("physics.c", self.c), ("time.t_end", self.t_end)):
            if not value > 0:
                raise CaseError(self.file, key, f"= {value:g} is out of range; allowed: a number > 0")
        if self.support <= 1:
            raise CaseError(self.file, "kernel.support", f"= {self.support:g} dx is out of range; allowed: > 1 dx")
        check_periodic(self.file, self.lower, self.upper, self.periodic, self.spacing, self.support_radius)
        if self.dt is not None and self.t_end < self.dt:
            raise CaseError(self.file, "time.t_end", f"= {self.t_end:g} is shorter than one time step dt = {self.dt:g}")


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
