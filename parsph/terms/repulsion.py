"""The short-range repulsion of fluid particles by wall particles (Monaghan 1994): a force
between fluid and wall particles closer than r0 with strength D = coefficient c^2; it has a
potential energy (conservative). A boundary model adds it when the case asks for it."""
import numpy as np

from parsph.core import boundary
from parsph.parallel import allmax
from parsph.terms.base import Term


class WallRepulsion(Term):
    name = "wall_repulsion"
    conservative = True

    def __init__(self, D, r0):
        self.D, self.r0 = D, r0           # m^2/s^2, m
        self._near = None                 # (nearest, closing, count) per owned row: boundary.closing_walls

    def acceleration(self, ev):
        self._near = boundary.closing_walls(ev.pairs, ev.p.kind, ev.p.velocity, 2.0 * self.r0)
        return boundary.repulsion(ev.pairs, ev.p.kind, self.D, self.r0)

    def energy(self, ev):
        return boundary.repulsion_energy(ev.pairs, ev.p.kind, ev.p.mass, self.D, self.r0)

    def reaction_power(self, ev):
        return boundary.repulsion_power(ev.pairs, ev.p.kind, ev.p.mass, ev.p.velocity, self.D, self.r0)

    def step_bounds(self):
        return {"stiff": (self,)}

    def stiffness(self, dt, comm):
        """1/s^2, all ranks (collective): the largest repulsion stiffness a fluid particle
        reaches within a step dt (s), its nearest wall pair carried by its fastest closing speed
        to r - u dt (the last evaluation's; floored at r0 / 2)."""
        nearest, closing, count = self._near
        ahead = np.maximum(nearest - closing * dt, 0.5 * self.r0)
        return allmax(comm, boundary.repulsion_stiffness(ahead, count, self.D, self.r0))

    def carried_state(self):
        if self._near is None:
            return {}
        return dict(zip(("repulsion_nearest", "repulsion_closing", "repulsion_count"), (a.copy() for a in self._near)))

    def restore_carried_state(self, data, dt):
        if "repulsion_nearest" in data:
            self._near = tuple(np.array(data[k], float) for k in ("repulsion_nearest", "repulsion_closing",
                                                                  "repulsion_count"))

    def max_dt(self, dt, comm):
        """The largest step (s) up to dt at which the stiffest fluid particle's oscillation in
        the repulsion, where the step takes it, stays resolved by the leapfrog (timestep.stiff_limit;
        a fixed point of dt -> min(dt, limit(stiffness(dt))), a few passes); dt if none is
        within reach. Collective."""
        from parsph.timestep import stiff_limit
        if self._near is None:
            return dt
        for _ in range(4):
            k = self.stiffness(dt, comm)
            if k <= 0 or dt <= stiff_limit(k):
                return dt
            dt = stiff_limit(k)
        return dt
