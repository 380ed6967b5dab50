"""The short-range repulsion of fluid particles by wall particles (Monaghan 1994): a force
between fluid and wall particles closer than r0 with strength D = coefficient c^2; it has a
potential energy (conservative). A boundary model adds it when the case asks for it."""
from parsph.core import boundary
from parsph.terms.base import Term


class WallRepulsion(Term):
    name = "wall_repulsion"
    conservative = True

    def __init__(self, D, r0):
        self.D, self.r0 = D, r0           # m^2/s^2, m

    def acceleration(self, ev):
        return boundary.repulsion(ev.pairs, ev.p.kind, self.D, self.r0)

    def energy(self, ev):
        return boundary.repulsion_energy(ev.pairs, ev.p.kind, ev.p.mass, self.D, self.r0)

    def reaction_power(self, ev):
        return boundary.repulsion_power(ev.pairs, ev.p.kind, ev.p.mass, ev.p.velocity, self.D, self.r0)
