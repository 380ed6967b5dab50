"""Hyperviscosity (docs/theory.md, "Hyperviscosity"): a = -nu4 L(L v), L the laminar term's
pair Laplacian (Morris et al. with unit viscosity), nu4 = B H^3 |v|max (m^4/s). It removes the
particle-scale velocity noise that an inviscid flow has no other sink for, and acts on the
flow's own scale k at the rate nu4 k^4 (third order in H). Non-conservative: it only takes
energy out (m L is symmetric negative semi-definite, so dK/dt = -nu4 |M^-1/2 G v|^2) and keeps
the momentum (its pair sums are antisymmetric). Its pairs are the fluid's only: with walls it
is free-slip, and both properties hold on that subset (docs/theory.md, "Hyperviscosity")."""
import numpy as np

from parsph.core.kinds import KIND_FLUID
from parsph.core.viscosity import morris_acceleration, stiffness
from parsph.parallel import allmax
from parsph.terms.base import Term


class Hyperviscosity(Term):
    name = "hyperviscosity"

    def __init__(self, physics, scales, kernel):
        """physics: the case's [physics]; scales: parsph.case.case.Scales."""
        self.B, self.H, self.eta = physics.hyperviscosity, scales.H, physics.viscosity_eta
        # sigma_max (1/m^2): the largest rate of L on the lattice, computed once
        self.sigma_max = stiffness(kernel, scales.support, scales.dimension, self.eta) / scales.dx ** 2

    @staticmethod
    def check_case(file, sect):
        """CaseError for free flight (no pairs)."""
        from parsph.errors import CaseError
        if sect["physics"]["hyperviscosity"] > 0 and sect["model"]["closure"] == "none":
            raise CaseError(file, "physics.hyperviscosity", "needs model.closure = \"C0\" or \"C1\" (free flight "
                            "has no kernel sums)")

    def nu4(self, speed):
        """m^4/s at the largest speed `speed` (m/s, all ranks)."""
        return self.B * self.H ** 3 * speed

    def acceleration(self, ev):
        p = ev.p
        n = p.n_owned
        fluid = p.kind == KIND_FLUID
        walls = not fluid.all()
        v = p.velocity[:n][fluid[:n]] if walls else p.velocity[:n]
        speed = allmax(ev.comm, np.sqrt((v ** 2).sum(axis=1)))
        if not speed > 0:
            return None
        # the walls' masses zero: only fluid pairs weigh, so m L stays symmetric on the fluid
        mass = np.where(fluid, p.mass, 0.0) if walls else p.mass
        # L v on the owned rows (morris_acceleration with unit viscosity), its ghost rows
        # filled: the second pass needs them
        lap = morris_acceleration(ev.pairs, ev.pk, mass, p.density, p.velocity, 1.0, self.H, None, self.eta)
        lap = ev.halo.extend(np.ascontiguousarray(lap))
        return -morris_acceleration(ev.pairs, ev.pk, mass, p.density, lap, self.nu4(speed), self.H, None, self.eta)

    def step_bound(self):
        """(B H^3 (m^3), sigma_max (1/m^2)): the explicit rate nu4 sigma_max^2 at |v|max bounds the
        step (parsph.timestep.hyper_limit)."""
        return self.B * self.H ** 3, self.sigma_max

    def step_bounds(self):
        return {"hyper": self.step_bound()}
