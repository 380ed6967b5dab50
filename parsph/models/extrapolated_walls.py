"""The "extrapolated" boundary model ([walls] model; parsph.case.schema.WALL_MODELS): wall
particles are nodes of the shape functions like the fluid's, but their pressures are not
closure unknowns holding their volumes: each is the Shepard average of the fluid around it
carried along the hydrostatic gradient (Adami, Hu & Adams 2012; parsph.core.extrapolation),
clipped at 0 (a wall does not pull). Walls the fluid reaches within one support take it from
the fluid, the layer behind them from those walls: the fluid's volumes read every wall within
two supports (docs/theory.md, "The extrapolated wall model"). In the closure each wall row is
p_w - g_w(p) = 0 (parsph.solvers.matrix_free.RowCoupling), so the fluid's rows see the
walls' pressures follow their own in the Jacobian.

Everything else (no-slip velocity, repulsion, held walls) is the volume model's
(parsph.models.boundaries.Boundaries), whose protocol this implements.
"""
import numpy as np

from parsph.core.extrapolation import extrapolate, extrapolation_weights
from parsph.core.kinds import KIND_FLUID
from parsph.models.boundaries import Boundaries
from parsph.solvers.matrix_free import RowCoupling


class ExtrapolatedWalls(Boundaries):
    """Walls whose pressures are extrapolated from the fluid. h: support radius (m)."""

    def __init__(self, case, comm, h):
        super().__init__(case, comm, h)
        self.dry_walls = False       # no active set: the clip at 0 is the no-pull condition
        self.gravity = None if case.physics.gravity is None else np.asarray(case.physics.gravity, float)
        self.clip = case.free_surface.detect
        self.coupling = None         # this step's RowCoupling (begin_closure)
        self._pairs = None           # the pairs it is on, while the step's closure runs
        self._before = None          # walls' (p, V0 - V) of the last evaluation (the particles carry them)
        self._work = 0.0             # J, all ranks: the walls' power over the last interval

    @property
    def holds_rows(self):
        return True

    def detect_surface(self, pairs, pk, p, fluid):
        """Fluid rows get their surface weights; wall rows are coupled rows, weight 1."""
        super().detect_surface(pairs, pk, p, fluid)
        p.surface[:p.n_owned][~fluid] = 1.0

    def begin_closure(self, pairs, pk, p, halo):
        """The step's extrapolation weights (collective: one halo exchange)."""
        super().begin_closure(pairs, pk, p, halo)
        n = p.n_owned
        fluid_all = p.kind == KIND_FLUID
        wall = ~fluid_all[:n]
        inside = self.inside(pairs)
        g = self.gravity
        if self.motion is not None:       # along g - a_w in a wall that accelerates (Adami et al. 2012)
            g = (0.0 if g is None else g) - self.motion.acceleration(p, self.time)
        w1, b1, first = extrapolation_weights(pairs, pk, wall, fluid_all, self.rho0, g, inside)
        w2, b2, _ = extrapolation_weights(pairs, pk, wall & ~first, halo.extend(first), self.rho0, g, inside)
        self.coupling = RowCoupling(w1 + w2, (b1 + b2) / (self.rho0 * self.c ** 2), self.clip)
        self._pairs = pairs
        # the last evaluation's wall pressures and volume defects, before the warm start
        # overwrites the pressures (the particles carry them, so a restart has them too)
        self._before = (p.pressure[:n][wall].copy(), (p.target[:n] - p.volume[:n])[wall])

    def wall_pressures(self, p, halo, wall):
        """The walls' pressures from the fluid's in p.pressure (ghost rows valid), written in
        place, ghosts updated: two passes, the first layer's then the one behind it."""
        cp, n = self.coupling, p.n_owned
        for _ in range(2):
            ex = extrapolate(self._pairs, cp.weights, cp.offset * self.rho0 * self.c ** 2, p.pressure, cp.clip)
            p.pressure[:n][wall] = ex[wall]
            halo.update(p.pressure)

    def prepare_fixed_targets(self, p, halo, fluid):
        """The initial scene's wall pressures are the extrapolation of its fluid's: the fluid's
        targets taken then make it a solution of the closure."""
        self.wall_pressures(p, halo, ~fluid)

    def fixed_targets(self, V, fluid, lattice_volume):
        return V

    def solve(self, closure, pairs, pk, p, halo, V0, step, surface, wall):
        """One closure solve with the wall rows coupled to the fluid's."""
        surface[wall] = 1.0
        # the fluid's rows: the active set when they may not pull (dry_fluid), else one solve
        sol, passes, effort = self._active_set(closure, pairs, pk, p, halo, V0, step, surface, wall,
                                               coupling=self.coupling)
        self._pairs = None
        # the walls' power sum (V0_w - V_w) dp_w/dt over the interval since the last
        # evaluation, by the trapezoid rule (docs/theory.md: the model's only departure from the
        # Lagrangian's energy); none at the first evaluation
        p_before, defect_before = self._before
        defect = (V0 - sol.volume)[wall]
        local = 0.5 * float(((defect_before + defect) * (sol.pressure[wall] - p_before)).sum()) if step > 0 else 0.0
        self._work = self.comm.allreduce(local)
        self._held_work = self.held_rows_work(sol, V0, step, wall, walls=False)
        return sol, passes, effort

    def work_events(self):
        """{"walls": J}: the walls' power over the last interval, and the free surface's
        (Boundaries.held_rows_work; parsph.budget)."""
        return {"walls": self._work} | dict(self._held_work)
