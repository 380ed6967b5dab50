"""Closure damping (docs/theory.md, "Closure damping"): the forces are taken at
p + (tau/dt)(p - p_last), tau = beta h / c, instead of at the solved p, which damps the
closure's fast band. It changes the pressure term rather than adding an acceleration: its
dissipation appears in the budget as the pressure term's residue (its work is no longer
minus the change of its energy). Leapfrog only: dp/dt is the change over one step."""
import numpy as np

from parsph.terms.base import Term
from parsph.timestep import damping_limit


class ClosureDamping(Term):
    name = "closure_damping"

    def __init__(self, closure, scales):
        """closure: the case's [closure]; scales: parsph.case.case.Scales."""
        self.beta, self.h, self.c = closure.damping, scales.H, scales.c
        self.tau = self.beta * self.h / self.c          # s
        self.p_last = None

    @staticmethod
    def check_case(file, sect):
        """CaseError for the settings the damping cannot run with (leapfrog, C0)."""
        from parsph.errors import CaseError
        damp, tim, model = sect["closure"]["damping"], sect["time"], sect["model"]
        if damp > 0:
            for bad, why in ((tim["integrator"] != "leapfrog", f"needs time.integrator = \"leapfrog\" (dp/dt is the change "
                                                               f"over one step); the case has \"{tim['integrator']}\""),
                             (model["closure"] != "C0", f"needs model.closure = \"C0\"; the case has "
                                                        f"\"{model['closure']}\"")):
                if bad:
                    raise CaseError(file, "closure.damping", f"= {damp:g} {why}")

    def before_solve(self, p, dt):
        """Keep the last step's solved pressures (owned and ghost rows) before this solve
        replaces them; nothing on the first evaluation (no dp/dt yet)."""
        self.p_last = p.pressure.copy() if dt else None

    def damped(self, p, dt, held):
        """The pressures (n_total,) the forces use (owned rows damped, ghost rows still to be
        filled), or None on the first evaluation; held: (n_owned,) in [0, 1], rows whose p is
        prescribed (free surface, dry walls), which are not damped."""
        if self.p_last is None:
            return None
        n = p.n_owned
        used = p.pressure.copy()
        used[:n] += (self.tau / dt) * (1.0 - held) * (p.pressure[:n] - self.p_last[:n])
        return used

    def step_bounds(self):
        return {"max_dt": damping_limit(self.h, self.c, self.beta)}


def held_rows(p, holds):
    """(n_owned,) or 0.0: the surface weights of rows a free surface or dry walls may hold."""
    return np.clip(p.surface[:p.n_owned], 0.0, 1.0) if holds else 0.0
