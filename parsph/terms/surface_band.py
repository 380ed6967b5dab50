"""The free surface's band in the Lagrangian ([free_surface] band = "conservative"): a band row
(0 < s < 1) holds p = k(s) (V0 - V), and its stored energy -p (V0 - V)/2 is this term's
energy; the weight s follows div r, so moving the particles changes k, and the force that
change makes is this term's acceleration (parsph.core.surface_band; docs/theory.md, "The
band's energy"). The boundary model adds it and gives it, per evaluation, the weights' slopes
and the closure's stiffness scale K.
"""
import numpy as np

from parsph.core.surface_band import back_sum, band_coefficients, band_energy, band_force
from parsph.terms.base import Term


class SurfaceBand(Term):
    name = "surface_band"
    conservative = True

    def __init__(self, kernel, h, dim):
        self.kernel, self.h, self.dim = kernel, h, dim
        self.slope = None          # (n_owned,) ds/d(div r) of the last detection (the boundary model's)
        self.K = None              # rho0 c^2 / Vbar of this evaluation's closure (Pa/m^d; the boundary model's)

    def _rows(self, ev):
        """(s, p, V0 - V) of the owned fluid rows, 0 weight on walls (n_owned,) each."""
        n = ev.p.n_owned
        V0, V = ev.closure
        s = np.where(ev.fluid, ev.p.surface[:n], 0.0)
        return s, ev.p.pressure[:n], V0 - V

    def acceleration(self, ev):
        if self.slope is None or self.K is None or ev.closure is None:
            return None
        p, n = ev.p, ev.p.n_owned
        s, pw, defect = self._rows(ev)
        c = ev.halo.extend(band_coefficients(s, self.slope, pw, defect, self.K))
        D = ev.halo.extend(back_sum(ev.pairs, self.kernel, self.h, self.dim, c))
        return band_force(ev.pairs, self.kernel, self.h, self.dim, p.mass, p.density, c, D) / p.mass[:n, None]

    def energy(self, ev):
        if ev.closure is None:
            return 0.0
        s, pw, defect = self._rows(ev)
        return band_energy(s, pw, defect)
