"""Viscous terms (non-conservative: they only take energy out of the flow):

- Laminar: the laminar term of Morris, Fox and Zhu with kinematic viscosity nu (its no-slip
  wall velocities from the boundary model, optionally normalised by the trace scale); its
  explicit step bound dt <= dx^2 / (nu s) (parsph.core.viscosity.step_limit);
- Artificial: Monaghan's artificial viscosity alpha h c (pairs approaching only); with
  [walls] slip = "free_damped" its fluid-wall pairs act on the wall-normal approach only.
"""
from parsph.core.viscosity import monaghan_acceleration, morris_acceleration, trace_scale
from parsph.core.viscosity import step_limit, wall_normal_viscosity
from parsph.terms.base import Term


class Laminar(Term):
    name = "viscosity"

    def __init__(self, physics, scales, kernel):
        """physics: the case's [physics]; scales: parsph.case.case.Scales."""
        self.nu, self.h, self.dim = physics.viscosity, scales.H, scales.dimension
        self.form, self.eta = physics.viscosity_form, physics.viscosity_eta
        # the term's fastest lattice mode, computed once
        self._limit = step_limit(self.nu, scales.dx, kernel, scales.support, self.dim, self.eta)

    def acceleration(self, ev):
        p = ev.p
        v = ev.walls.laminar_velocity(ev.pairs, ev.pk, p, ev.halo)
        scale = None
        if self.form == "normalised":
            scale = ev.halo.extend(trace_scale(ev.pairs, ev.pk, p.mass, p.density, self.dim))
        return morris_acceleration(ev.pairs, ev.pk, ev.walls.viscous_mass(p), p.density, v, self.nu, self.h, scale,
                                   self.eta)

    def step_bounds(self):
        return {"max_dt": self._limit}


class Artificial(Term):
    name = "artificial_viscosity"

    def __init__(self, physics, scales):
        self.alpha, self.c, self.h = physics.artificial_viscosity, scales.c, scales.H

    def acceleration(self, ev):
        p = ev.p
        acc = monaghan_acceleration(ev.pairs, ev.pk, ev.walls.viscous_mass(p), p.density, p.velocity, self.alpha, self.c, self.h)
        if ev.walls.normal_damping:
            acc = acc + wall_normal_viscosity(ev.pairs, ev.pk, p.kind, p.mass, p.density, p.velocity, self.alpha,
                                              self.c, self.h)
        return acc
