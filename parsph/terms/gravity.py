"""A uniform body force b (gravity, or the driving force of a channel): acceleration b on
every fluid particle, potential energy -sum m b.x (conservative). Along a periodic axis x is
wrapped: the Simulation tallies the wraps and the diagnostics add b.W (parsph.diagnostics)."""
import numpy as np

from parsph.terms.base import Term


class BodyForce(Term):
    name = "gravity"
    conservative = True

    def __init__(self, b):
        self.b = np.asarray(b, float)       # (d,) m/s^2

    def acceleration(self, ev):
        return self.b

    def energy(self, ev):
        p, n = ev.p, ev.p.n_owned
        return -(p.mass[:n, None] * p.position[:n] * self.b)[ev.fluid].sum()
