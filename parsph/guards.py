"""Stability guards beyond the state checks of the Simulation: stop an unstable run that
stays finite (docs/stability.md).

An SPH instability need not produce NaN: the inviscid Taylor-Green vortex without shifting
at CFL 1 grows its energy to 9-15 times E_k(0) and keeps running (docs/accuracy-tradeoffs.md). The
energy guard turns that into a stop with a diagnosis.
"""
import numpy as np

from parsph.diagnostics import energies
from parsph.parallel import allmax, allsum
from parsph.particles import KIND_FLUID

MACH_FLOOR = 1.0 / 30.0      # the scale never drops below the energy of a flow at Mach 1/30


class EnergyGuard:
    """BlowUp when E - E0 > growth * scale (collective; call as guard(sim) after each step).

    E = fluid kinetic energy + the model's conserved potential (J, per unit depth in 2D);
    E0 its value at step 0 (from the Diagnostics' first row, so a restart keeps it); scale
    = max(E_k(0), M U_w^2 / 2, M |g| L, M (c / 30)^2 / 2) with M the fluid mass, U_w the
    largest prescribed wall speed, L the domain's extent along g: no source in parsph can
    supply more than a few of these (walls do work bounded by their speed, gravity by the
    drop). Dissipation only lowers E, so only growth is checked.
    """

    def __init__(self, diagnostics, growth, c, gravity=None, lower=None, upper=None, warn=0.0, damped=False):
        """damped: the model runs the closure damping (its residue in the pressure's budget is
        then the damper's work, which the warning reads)."""
        self.diagnostics, self.growth, self.c = diagnostics, float(growth), float(c)
        self.damped = bool(damped)
        self.warn, self.warned, self.moving_walls = float(warn), False, False
        self.gravity = None if gravity is None else np.asarray(gravity, float)
        self.lower, self.upper = lower, upper
        self.scale = None
        self.E0 = None
        self.why = ""
        self.residue_min = 0.0      # J: the lowest the pressure's budget residue has been (the damping's)

    def _warn(self, sim, dE):
        """Once, on rank 0, in a scene whose walls stand still: the energy grew, or the fluid's
        kinetic energy rose beyond what gravity supplied, by more than `warn` times the scale.
        Not a stop: the run may settle, but what it shows is then the release of a mismatch,
        not the physics asked for (a pool at rest with lattice targets turns the mismatch into
        kinetic energy within a few steps; the budget's last row, identical on every rank)."""
        import sys
        rows = self.diagnostics.rows
        if self.moving_walls or not rows:
            return                      # a moving wall is a source whose work is the physics
        r0, r1 = rows[0], rows[-1]
        rise = float(r1["kinetic"]) - float(r0["kinetic"]) - float(r1.get("work_gravity", 0.0))
        # the closure damping only removes energy while the step is within its bound: a rise of its
        # residue in the pressure's budget (work + change of energy) says the step is not, for
        # this arrangement
        put_in = 0.0
        if self.damped:
            residue = (float(r1.get("energy_pressure", 0.0)) - float(r0.get("energy_pressure", 0.0))
                       + float(r1.get("work_pressure", 0.0)))
            self.residue_min = min(self.residue_min, residue)
            put_in = residue - self.residue_min
        if max(dE, rise) <= self.warn * self.scale:
            return
        self.warned = True
        if sim.comm.rank != 0:
            return
        what = (f"the energy has risen by {dE:.4g} J" if dE >= rise else
                f"the kinetic energy has risen by {rise:.4g} J more than gravity supplied")
        why = ("the closure damping put in {:.4g} J of it: the step is above the damped fast band's bound for "
               "this arrangement (docs/theory.md, \"The bound's margin\"): a smaller [time] cfl or dt, or a "
               "start without a long-wave volume error ([[fluid]] disorder_kind = \"solenoidal\")".format(put_in)
               if put_in > 0.5 * max(dE, rise) else
               "the start is far from the closure's equilibrium (targets the initial state does not meet: [closure] "
               "targets = \"initial\", the default with a free surface) or the step is unstable (reduce cfl)")
        print(f"warning: at step {sim.step} (t = {sim.t:.6g}) {what}, {max(dE, rise) / self.scale:.3g} of the run's "
              f"energy scale {self.scale:.4g} J ({self.why}), with nothing in the scene that supplies it: {why}; "
              "[checks] energy_warning sets this threshold (docs/stability.md)", file=sys.stderr, flush=True)

    def start(self, sim):
        """Energy scale and E0 (collective; after the Diagnostics' start or resume)."""
        p, n = sim.particles, sim.particles.n_owned
        fluid = p.kind[:n] == KIND_FLUID
        M = allsum(sim.comm, p.mass[:n][fluid])
        uw = max(allmax(sim.comm, np.sqrt((p.velocity[:n][~fluid] ** 2).sum(axis=1))), 0.0)
        row0 = self.diagnostics.rows[0]
        terms = {"E_k(0)": float(row0["kinetic"]), "M U_wall^2/2": 0.5 * M * uw ** 2,
                 "M (c/30)^2/2": 0.5 * M * (MACH_FLOOR * self.c) ** 2}
        if self.gravity is not None:
            g = float(np.linalg.norm(self.gravity))
            if g > 0:
                ext = np.asarray(self.upper, float) - np.asarray(self.lower, float)
                terms["M |g| L"] = M * g * float(np.abs(ext @ (self.gravity / g)))
        # a moving wall works on the fluid through the pressures
        self.moving_walls = uw > 0 or getattr(sim, "motion", None) is not None
        self.why = max(terms, key=terms.get)
        self.scale = terms[self.why]
        self.E0 = float(row0["total"])

    def __call__(self, sim):
        from parsph.errors import BlowUp
        if self.growth <= 0 or self.scale is None:
            return
        K, U = energies(sim.comm, sim)
        # what moving walls put in is the physics (parsph.budget's column), not a growth
        dE = K + U - self.E0 - sim.budget.work.get("moving_walls", 0.0)
        if self.warn > 0 and not self.warned:
            self._warn(sim, dE)
        if dE > self.growth * self.scale:
            raise BlowUp(f"blow-up at step {sim.step}, t = {sim.t:.6g}: the energy grew by {dE:.4g} J, "
                         f"{dE / self.scale:.3g} times the run's energy scale {self.scale:.4g} J ({self.why}), "
                         f"above [checks] max_energy_growth = {self.growth:g}: nothing in the model supplies "
                         "that, the integration is unstable; reduce cfl or dt, or switch on [shifting] "
                         "(docs/stability.md)")
