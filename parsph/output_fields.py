"""The output-field registry: every field a run can write, one entry each.

A field has a name, a shape ("scalar", or "vector": d components, written as 3 for ParaView),
a dtype, a unit and a source: a Particles array (state that migrates, has ghosts and goes
into checkpoints) or a function of the Simulation (derived when an output step is written;
collective). The HDF5 writer, the XDMF index and `python -m parsph.plot` read this table; a
case asks for the fields beyond the default ones with `[output] fields = [...]`. Fields the
model derives during an evaluation (p-bar) come from `Model.output_field(name)`: the model
keeps them only when the case asks (parsph.models.c0).
"""
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np


@dataclass(frozen=True)
class Field:
    """One output field. array: the Particles array it is, or None; compute: f(sim, case) ->
    (n_owned,) or (n_owned, d) array (collective), for derived fields; default: written by
    every run whose case can have it; available: f(case) -> bool; fluid_only: defined on
    the fluid only (NaN on walls; plot colours the fluid only)."""
    name: str
    shape: str
    dtype: str
    unit: str
    doc: str
    array: Optional[str] = None
    compute: Optional[Callable] = None
    default: bool = False
    available: Callable = lambda case: True
    fluid_only: bool = False

    @property
    def components(self):
        """Components in the file: 3 for a vector (ParaView's XYZ), 1 for a scalar."""
        return 3 if self.shape == "vector" else 1

    def values(self, particles, sim=None, case=None):
        """(n_owned, ...) values of the owned rows (collective for a derived field, which
        needs the Simulation and its case)."""
        if self.array is not None:
            return getattr(particles, self.array)[:particles.n_owned]
        return self.compute(sim, case)


def _speed(sim, case):
    p = sim.particles
    v = p.velocity[:p.n_owned]
    return np.sqrt((v * v).sum(axis=1))


def _vorticity(sim, case):
    """The corrected SPH vorticity of the fluid (parsph.core.vorticity) at the owned fluid
    rows, from the owned and ghost fluid rows (ghost velocities refreshed: one halo update)."""
    from parsph.core.kernels import get_kernel
    from parsph.core.kinds import KIND_FLUID
    from parsph.core.vorticity import vorticity
    p, n = sim.particles, sim.particles.n_owned
    v = p.velocity.copy()
    if sim.halo is not None:
        sim.halo.update(v)
    fluid = p.kind == KIND_FLUID
    rows = np.concatenate([np.flatnonzero(fluid[:n]), n + np.flatnonzero(fluid[n:])])
    n_fluid = int(fluid[:n].sum())
    om = np.full(n, np.nan)
    om[fluid[:n]] = vorticity(p.position[rows], v[rows], (p.mass / p.density)[rows], n_fluid,
                              case.support_radius, get_kernel(case.kernel.name))
    return om


def _model_field(name):
    def compute(sim, case):
        out = sim.model.output_field(name)
        if out is None:
            raise RuntimeError(f"the model did not keep the output field {name!r}")
        return out[:sim.particles.n_owned]
    return compute


FIELDS = {f.name: f for f in (
    Field("id", "scalar", "i8", "", "persistent global id", array="id", default=True),
    Field("kind", "scalar", "i4", "", "0 fluid, 1 wall, 2 moving wall", array="kind", default=True),
    Field("mass", "scalar", "f8", "kg", "particle mass", array="mass", default=True),
    Field("position", "vector", "f8", "m", "position (inside the periodic box)", array="position", default=True),
    Field("velocity", "vector", "f8", "m/s", "velocity", array="velocity", default=True),
    Field("acceleration", "vector", "f8", "m/s^2", "acceleration of the last evaluation", array="acceleration",
          default=True),
    Field("pressure", "scalar", "f8", "Pa", "the closure's pressure", array="pressure", default=True),
    Field("density", "scalar", "f8", "kg/m^d", "kernel density", array="density", default=True),
    Field("volume", "scalar", "f8", "m^d", "the closure's volume V", array="volume", default=True),
    Field("surface", "scalar", "f8", "", "weight of the row p = 0 (1 on the free surface and on rows the active set holds: "
          "dry walls, fluid that would pull with fluid_tension = false; 0 in the bulk)", array="surface",
          default=True, available=lambda case: case.free_surface.detect),
    Field("target", "scalar", "f8", "m^d", "the closure's target volume where it is a particle's (walls), NaN "
          "elsewhere", array="target"),
    Field("speed", "scalar", "f8", "m/s", "|v|", compute=_speed),
    Field("vorticity", "scalar", "f8", "1/s", "corrected SPH vorticity of the fluid (2D: dv_y/dx - dv_x/dy, "
          "3D: |curl v|), NaN on walls", compute=_vorticity, fluid_only=True),
    Field("pbar", "scalar", "f8", "Pa", "the C0 model's smoothed pressure p-bar of the forces (at p + tau dp/dt "
          "with closure damping)", compute=_model_field("pbar"), available=lambda case: case.model.closure == "C0"),
)}

# what a case may ask for in [output] fields (the others are always written)
OPTIONAL = tuple(k for k, f in FIELDS.items() if not f.default)


def written(case):
    """The names of the fields a run of `case` writes, in the registry's order: the default
    ones its case can have, then those it asks for."""
    asked = set(case.output.fields)
    return tuple(k for k, f in FIELDS.items() if f.available(case) and (f.default or k in asked))
