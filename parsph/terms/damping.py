"""Closure damping (docs/theory.md, "Closure damping"): the forces are taken at
p + (tau/dt)(p - p_last), tau = beta h / c, instead of at the solved p, which damps the
closure's fast band. It changes the pressure term rather than adding an acceleration: its
dissipation appears in the budget as the pressure term's residue (its work is no longer
minus the change of its energy). Leapfrog only: dp/dt is the change over one step.

The step bound assumes the fast band's top at FAST_BAND c / h; the damper also watches the
band on the run's own arrangement (docs/theory.md, "The band the run measures"): the ratio
r = sum dp_n dp_{n-1} / sum dp_{n-1}^2 of successive pressure increments falls below -1 only
when a mode alternates and grows, the unstable root of the damped leapfrog; the scalar model
then gives that mode's omega, and the bound is lowered to keep it stable from there on."""
import sys

import numpy as np

from parsph.parallel import allmax, allsum
from parsph.terms.base import Term
from parsph.timestep import FAST_BAND, damping_limit


def band_of_ratio(r, gamma):
    """omega dt of the mode whose real root per step of the damped kick-drift-kick is r
    (< -1: growing and alternating); gamma = tau / dt. The root of
    lambda^2 - (2 - a (1 + gamma)) lambda + 1 - a gamma = 0 is r at a = (omega dt)^2 =
    -(r - 1)^2 / ((1 + gamma) r - gamma)."""
    return float(np.sqrt(-(r - 1.0) ** 2 / ((1.0 + gamma) * r - gamma)))


class ClosureDamping(Term):
    name = "closure_damping"
    # consecutive steps with r < -1 before the band is raised: one may be a transient (a
    # forcing that grows the increments), a growing alternating root repeats
    SIGNATURE_STEPS = 2

    def __init__(self, closure, scales, fixed_dt=False):
        """closure: the case's [closure]; scales: parsph.case.case.Scales; fixed_dt: the case
        fixes the step (the bound is then reported, not applied)."""
        self.beta, self.h, self.c = closure.damping, scales.H, scales.c
        self.tau = self.beta * self.h / self.c          # s
        self.p_last = None
        self.band = FAST_BAND          # omega h / c the bound keeps stable (raised by what is seen)
        self._dp = None                 # (ids (n_owned,), dp (n_owned,) Pa) of the last damped step
        self._seen = []                 # r of the consecutive steps with r < -1
        self._sync = False              # a restored band to agree on across ranks
        self.fixed_dt = fixed_dt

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

    def damped(self, p, dt, held, comm):
        """The pressures (n_total,) the forces use (owned rows damped, ghost rows still to be
        filled), or None on the first evaluation; held: (n_owned,) in [0, 1], rows whose p is
        prescribed (free surface, dry walls), which are not damped. Watches the fast band
        (collective)."""
        if self.p_last is None:
            return None
        n = p.n_owned
        dp = (1.0 - held) * (p.pressure[:n] - self.p_last[:n])
        used = p.pressure.copy()
        used[:n] += (self.tau / dt) * dp
        self._watch(comm, p.id[:n], dp, dt)
        return used

    def _watch(self, comm, ids, dp, dt):
        """Ratio of this step's increments to the last's (rows matched by global id, so that a
        migration between them changes nothing but the rows that left this rank); two steps
        in a row below -1 raise the band to the omega the scalar model gives for the larger."""
        if self._sync:
            self.band, self._sync = allmax(comm, np.array([self.band])), False
        prev, self._dp = self._dp, (np.array(ids, copy=True), dp)
        if prev is None:
            return
        from parsph.models.warm_start import previous_values     # parsph.models imports the terms
        before = previous_values(prev[0], prev[1], ids, np.full(len(ids), np.nan))
        ok = np.isfinite(before)
        num, den = allsum(comm, np.array([[np.dot(dp[ok], before[ok]), np.dot(before[ok], before[ok])]]))
        r = num / den if den > 0 else 0.0
        self._seen = self._seen + [r] if r < -1.0 else []
        if len(self._seen) < self.SIGNATURE_STEPS:
            return
        r = max(self._seen)
        w = band_of_ratio(r, self.tau / dt) * self.h / (self.c * dt)
        self._seen = []
        if w > self.band:
            old, was, self.band = self.limit(), self.band, w
            if comm.rank == 0:
                print(f"notice: the closure's fast band reaches {w:.3g} c/h on this arrangement (successive pressure "
                      f"increments in ratio {r:.3g}: a growing alternating mode), above the {was:.3g} c/h the "
                      f"damping's step bound assumed; " + (f"the fixed dt = {dt:.4g} s is above its bound for it, "
                      f"{self.limit():.4g} s" if self.fixed_dt else f"the bound is lowered from {old:.4g} s to "
                      f"{self.limit():.4g} s") + " (docs/theory.md, \"The band the run measures\")", file=sys.stderr, flush=True)

    def limit(self):
        """The damping's step bound (s) for the band seen so far."""
        return damping_limit(self.h, self.c, self.beta, band=self.band)

    def step_bounds(self):
        return {"live_max_dt": self.limit}

    def carried_state(self):
        """The last increments and their ids, and the band (per row, as the warm start's dt),
        so that a restart watches as the uninterrupted run does."""
        if self._dp is None:
            return {}
        ids, dp = self._dp
        seen = max(self._seen) if self._seen else np.nan
        return {"damping_dp": dp.copy(), "damping_dp_id": ids.copy(), "damping_band": np.full(len(ids), self.band),
                "damping_seen": np.full(len(ids), seen)}

    def restore_carried_state(self, data, dt):
        if "damping_dp" in data:
            self._dp = (np.array(data["damping_dp_id"], np.int64), np.array(data["damping_dp"], float))
            # every rank carries the keys; a rank without rows takes the band from the others
            band, seen = data["damping_band"], data["damping_seen"]
            self.band, self._sync = (float(band[0]) if len(band) else FAST_BAND), True
            self._seen = [float(seen[0])] if len(seen) and np.isfinite(seen[0]) else []


def held_rows(p, holds):
    """(n_owned,) or 0.0: the surface weights of rows a free surface or dry walls may hold."""
    return np.clip(p.surface[:p.n_owned], 0.0, 1.0) if holds else 0.0
