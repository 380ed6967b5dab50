"""Boundaries of a scene, in one place: walls (held in place or moving, their no-slip velocity
and repulsion), dry walls (the active set that lets walls resist compression only), and the
free surface (its detection and the closure rows held at p = 0); the wall repulsion is a term
it adds (parsph.terms.repulsion). C0Model asks this object and nothing else about boundaries;
a periodic scene's Boundaries computes nothing.

This is the "volume" boundary model ([walls] model; parsph.case.schema.WALL_MODELS): wall
particles are rows of the closure holding their volumes. Its public attributes and methods are
the protocol another boundary model implements: terms, has_walls, dry_walls, dry_fluid, holds_rows,
detect_surface, begin_closure, prepare_fixed_targets, fixed_targets, solve, work_events,
laminar_velocity, viscous_mass, normal_damping, hold_walls, fluid_only.
"""
import numpy as np

from parsph.core import boundary, c0
from parsph.core.kernels import get_kernel
from parsph.core.kinds import KIND_FLUID, KIND_MOVING_WALL
from parsph.core.surface_band import band_weight
from parsph.core.viscosity import no_slip_wall_velocity
from parsph.terms.repulsion import WallRepulsion
from parsph.terms.surface_band import SurfaceBand
from parsph.wall_motion import WallMotion


# a row pulls (or is compressed) beyond round-off: p < -_TOL rho0 c^2, V < (1 - _TOL) V0
_TOL = 1e-8


def surface_weight(divr, threshold, width):
    """s = clip((threshold + width/2 - div r) / width, 0, 1): 1 well below the threshold
    (on the surface), 0 in the bulk, linear across a band of `width` around it (the blended
    band's weight; parsph.core.surface_band.band_weight has the smooth one too)."""
    return band_weight(divr, threshold, width, False)[0]


class Boundaries:
    """What a case's walls and free surface add to the model. h: support radius (m)."""

    def __init__(self, case, comm, h):
        self.comm, self.h = comm, h
        self.rho0, self.c = case.physics.rho0, case.physics.c
        self.free_surface, self.surface_threshold = case.free_surface.detect, case.free_surface.threshold
        self.surface_width = case.free_surface.width
        # the band's energy in the Lagrangian (docs/theory.md, "The band's energy"): a smooth
        # weight, and the force its change with the positions makes (a term)
        self.band = self.free_surface and case.free_surface.band == "conservative"
        # walls that may not pull: only where p = 0 at a free surface fixes the pressure level
        # (in a closed box the level is a gauge and a negative wall pressure means nothing)
        self.has_walls = len(case.walls.blocks) > 0
        self.dry_walls = case.free_surface.detect and self.has_walls and not case.free_surface.wall_tension
        # fluid rows that may not pull either: only at a free surface, for the same reason
        self.dry_fluid = case.free_surface.detect and not case.free_surface.fluid_tension
        self.max_active_set_passes = 8
        self._released = None      # dry fluid: (n_owned,) rows held at p = 0 by the last solve
        self.wall_lag = case.free_surface.wall_lag
        # the terms this boundary model adds to the model's (parsph.terms): the fluid-wall
        # repulsion, D = coefficient c^2 within r0; nothing computed without walls
        self.terms = []
        if self.has_walls and case.wall_repulsion.strength > 0:
            self.terms.append(WallRepulsion(case.wall_repulsion.strength * case.physics.c ** 2, case.wall_repulsion.radius * case.particles.spacing))
        self.band_term = SurfaceBand(get_kernel(case.kernel.name), h, case.dimension) if self.band else None
        if self.band_term is not None:
            self.terms.append(self.band_term)
        self.near_fluid = None      # dry walls: (n_owned,) some fluid within two supports, this step
        self.free_slip = self.has_walls and case.walls.slip in ("free", "free_damped")
        # free slip whose artificial viscosity keeps the fluid-wall pairs' wall-normal approach
        self.normal_damping = self.has_walls and case.walls.slip == "free_damped"
        # walls that move: the power of the conservative forces on them is a budget column; a
        # prescribed motion's acceleration is what the extrapolated model needs
        self.moving = any(b.motion in ("translate", "prescribed") for b in case.walls.blocks)
        self.motion = WallMotion.of_case(case)
        self.time, self.wall_power = 0.0, None     # s: of the evaluation under way; W
        # filtered targets move with the particles: their power is a budget column too
        self.filtered_targets = case.closure.filter > 0
        self._held_before, self._held_work = None, {}    # last evaluation's (p, V); J of this one
        self._surface_before = None                       # last evaluation's weights (band, filtered targets)

    @property
    def holds_rows(self):
        """True if some closure rows may be held at p = 0 (free surface or dry walls)."""
        return self.free_surface or self.dry_walls

    # -- before the closure --------------------------------------------------------------
    def detect_surface(self, pairs, pk, p, fluid):
        """The surface weights p.surface of the owned rows (free-surface scenes only)."""
        n = p.n_owned
        if self.free_surface:
            divr = c0.divergence_of_position(pairs, pk, p.mass, p.density)
            if self.band and self.filtered_targets:
                # the last evaluation's weights: its band rows' targets (held_rows_work)
                self._surface_before = p.surface[:n].copy()
            s, slope = band_weight(divr, self.surface_threshold, self.surface_width, self.band)
            if self.band_term is not None:
                self.band_term.slope = np.where(fluid, slope, 0.0)
            # walls keep their dry flag (1: p = 0 row) from the previous step: the warm start
            # of the active set
            p.surface[:n] = np.where(fluid, s, p.surface[:n] if self.dry_walls else 0.0)

    def begin_closure(self, pairs, pk, p, halo):
        """Per step, before the targets: which dry walls the fluid can reach (collective); the
        last evaluation's pressures and volumes (the particles carry them), before the warm
        start overwrites the pressures, for the held rows' power (held_rows_work)."""
        n = p.n_owned
        if self.free_surface or self.filtered_targets:
            self._held_before = (p.pressure[:n].copy(), p.volume[:n].copy())
        if self.dry_walls:
            self.near_fluid = self._within_two_supports_of_fluid(pairs, p, halo)
        if self.dry_fluid:
            # the warm start of the fluid's active set: rows the last solve held at p = 0 off
            # the detected surface (the pressures are carried with the particles, so a
            # migration or a restart keeps them)
            fluid = p.kind[:n] == KIND_FLUID
            self._released = fluid & (p.surface[:n] < 1.0) & (p.pressure[:n] < _TOL * self.rho0 * self.c ** 2)

    def prepare_fixed_targets(self, p, halo, fluid):
        """Dry walls out of the fluid's reach start as p = 0 rows before their targets are taken."""
        if self.dry_walls:
            n = p.n_owned
            p.pressure[:n][~fluid & ~self.near_fluid] = 0.0
            halo.update(p.pressure)

    def fixed_targets(self, V, fluid, lattice_volume):
        """The targets of rows first seen now: a wall first seen dry gets the volume it has
        under water, the lattice's, not its exposed one: with the exposed volume as its target
        a wetted wall pushes to win it back (the floor ahead of a dam break rose to 9 rho0 g H
        under the surge, lifting it; docs/theory.md, "Dry walls"). It then resists compression
        only, p = 0 otherwise."""
        if self.dry_walls:
            return np.where(~fluid & ~self.near_fluid, lattice_volume, V)
        return V

    def reach(self):
        """m: a pair counts as reaching when closer than this, inside the support by more than
        round-off (a pair at r = h to round-off has W = 0 to 1e-60 and must reach nothing;
        docs/theory.md, "Reach counted on pairs inside the support")."""
        return (1.0 - 1e-6) * self.h

    def inside(self, pairs):
        """(P,) bool: the pairs closer than reach()."""
        return pairs.r < self.reach()

    def _within_two_supports_of_fluid(self, pairs, p, halo):
        """(n_owned,) bool: some fluid particle lies within two supports (one halo exchange),
        each step inside the support by more than round-off. A pair at r = h to round-off
        (a lattice's third neighbour at support 3 dx) has W = 0 to 1e-60: counting it made
        the reach depend on the last bit of a coordinate, left and right walls of one tank
        differed, and a wall coupled to the fluid only through such pairs became a free
        row of the closure (the refined hydrostatic tank's bulk error reached 50-120 %)."""
        fluid_all = p.kind == KIND_FLUID
        reach = self.reach()
        near = boundary.neighbour_flagged(pairs, fluid_all, reach)
        return boundary.neighbour_flagged(pairs, fluid_all | halo.extend(near), reach)

    # -- the closure -----------------------------------------------------------------------
    def solve(self, closure, pairs, pk, p, halo, V0, step, surface, wall):
        """The closure (_active_set), then the held rows' power over the interval."""
        sol, passes, effort = self._active_set(closure, pairs, pk, p, halo, V0, step, surface, wall)
        self._held_work = self.held_rows_work(sol, V0, step, wall, walls=True)
        return sol, passes, effort

    def held_rows_work(self, sol, V0, step, wall, walls):
        """{"free_surface": J, "dry_walls": J (with dry walls and `walls`)}, all ranks: the
        power sum (V0 - V) dp/dt of the rows that do not hold their volume (the free surface's
        rows by their weight, dry walls), by the trapezoid rule over the interval since the
        last evaluation: with dU/dp = V0 - V, what the free-surface treatment and the active
        set put into the energy beyond the Lagrangian's (docs/theory.md, "Energy budget");
        with filtered targets also {"filtered_targets": J}, sum p dV0/dt of the fluid rows, V0
        following the particles (dV0 taken as the change of V, the rows holding V = V0);
        {} without either, zeros at the first evaluation. With the band's energy in the
        Lagrangian no "free_surface" (the band rows' power is an exchange inside E) and the band
        term gets this closure's K."""
        if self.band:
            # the band rows' stiffness scale, rho0 c^2 / Vbar (Vbar the closure's mean target)
            total, rows = self.comm.allreduce(np.array([V0.sum(), float(len(V0))]))
            self.band_term.K = self.rho0 * self.c ** 2 * rows / total
        if not (self.free_surface or self.filtered_targets):
            return {}
        local = np.zeros(3)
        if step > 0 and self._held_before is not None:
            p0, V_before = self._held_before
            w = 0.5 * ((V0 - V_before) + (V0 - sol.volume)) * (sol.pressure - p0)
            local[:2] = w[~wall].sum(), w[wall].sum()
            if self.filtered_targets:
                local[2] = self._targets_power(p0, V_before, sol, V0, wall)
        out = np.empty(3)
        self.comm.Allreduce(local, out)
        # with the band's energy in the Lagrangian the band rows' power is an exchange between
        # the closure's energy and the band's (the surface_band term's energy): not a work
        return (({"free_surface": float(out[0])} if self.free_surface and not self.band else {})
                | ({"dry_walls": float(out[1])} if walls and self.dry_walls else {})
                | ({"filtered_targets": float(out[2])} if self.filtered_targets else {}))

    def _targets_power(self, p0, V_before, sol, V0, wall):
        """J, this rank: the filtered targets' sum p dV0 over the fluid rows since the last
        evaluation. A row holding V = V0 moves its target as its volume, so dV0 is taken as dV at
        the interval's first pressure (the held rows' trapezoid pairs with it). With the band's
        energy in the Lagrangian (no held rows' trapezoid) the band rows' targets are recovered,
        V0 = V + p s / (K (1 - s)) at the last evaluation (K = rho0 c^2 / Vbar), and the sum is a
        trapezoid in p: docs/theory.md, "The band's energy"."""
        fluid = ~wall
        if not (self.band and self._surface_before is not None):
            return float((p0 * (sol.volume - V_before))[fluid].sum())
        K = self.band_term.K
        sb = self._surface_before
        band = fluid & (sb > 0.0) & (sb < 1.0)
        before = V_before.copy()
        before[band] += p0[band] * sb[band] / (K * (1.0 - sb[band]))
        # a row held at p = 0 (s = 1) had no target of its own: nothing to count
        held = fluid & (sb >= 1.0)
        before[held] = V0[held]
        return float((0.5 * (p0 + sol.pressure) * (V0 - before))[fluid].sum())

    def _active_set(self, closure, pairs, pk, p, halo, V0, step, surface, wall, coupling=None):
        """The closure; with dry walls or dry fluid, an active set on those rows (they resist
        compression, never pull): a row whose solved pressure is negative gets the row p = 0,
        a held row that would be compressed at p = 0 gets V = V0 back (a fluid row: its
        detected surface weight), until no row changes (collective decision). The map is
        continuous: at the switch p = 0 and V = V0 hold together. Returns (the last pass's
        ClosureSolution, solves, [Newton, KSP] iterations summed over them)."""
        n = p.n_owned
        effort = [0, 0]
        far = np.zeros(n, bool)
        if self.dry_walls:
            # a wall with no fluid within two supports touches the fluid only through the
            # volume rows of other walls: held at V = V0 it would only carry a pressure level
            # along the wall (a near-null mode), so it is dry, p = 0 (docs/theory.md, "Dry walls")
            far = wall & ~self.near_fluid
            surface[far] = 1.0
            p.pressure[:n][far] = 0.0
        unilateral = (wall if self.dry_walls else np.zeros(n, bool)) | (~wall if self.dry_fluid else False)
        detected = surface.copy() if self.dry_fluid else None
        if self.dry_fluid:
            surface[self._released] = 1.0
            p.pressure[:n][self._released] = 0.0
        for k in range(1, self.max_active_set_passes + 1):
            sol = closure.solve(pairs, pk, p.mass, p.density, halo, V0, p.pressure, step, surface=surface,
                                coupling=coupling)
            pw, V = sol.pressure, sol.volume
            effort[0] += sol.stats["newton_its"]
            effort[1] += sol.stats["ksp_its"]
            if not (self.dry_walls or self.dry_fluid):
                return sol, k, effort
            pull = unilateral & (surface < 1.0) & (pw < -_TOL * self.rho0 * self.c ** 2)
            held = (wall & ~far) if self.dry_walls else np.zeros(n, bool)
            if self.dry_fluid:
                held |= ~wall & (detected < 1.0)
            wet = held & (surface >= 1.0) & (V < V0 * (1.0 - _TOL))
            eps = self.wall_lag * (self._speed(p) / self.c) ** 2 if self.wall_lag > 0 else 0.0
            big = (pull & (pw < -eps * self.rho0 * self.c ** 2)) | (wet & (V < V0 * (1.0 - eps)))
            if k == self.max_active_set_passes:
                return sol, k, effort
            # a row that gets V = V0 back: a wall's weight 0, a fluid row's its detected one
            back = np.where(wall, 0.0, detected) if self.dry_fluid else np.zeros(n)
            surface[pull] = 1.0
            surface[wet] = back[wet]
            if not self.comm.allreduce(int(big.any())):
                # what is left (nothing with wall_lag = 0) switches at the next step's closure
                return sol, k, effort
            # the next pass starts from this one's pressures
            p.pressure[:n] = np.where(surface >= 1.0, 0.0, pw)
        return sol, k, effort

    def _speed(self, p):
        """max |v| over the fluid, all ranks (m/s)."""
        from parsph.parallel import allmax
        v = p.velocity[:p.n_owned][p.kind[:p.n_owned] == KIND_FLUID]
        return max(allmax(self.comm, np.sqrt((v ** 2).sum(axis=1))), 0.0)

    # -- after the closure -----------------------------------------------------------------
    def work_events(self):
        """{name: J (all ranks)} of work the boundary model did on the energy at this
        evaluation, outside the forces' kicks (parsph.budget): the held rows' power; {}: none."""
        return dict(self._held_work)

    def budget_dots(self):
        """{"moving_walls": dots}: the moving walls' power, which the budget's kicks integrate
        as they do a term's A (the trapezoid rule over a leapfrog step); {} if no wall moves."""
        return {} if self.wall_power is None else {"moving_walls": {"A": self.wall_power, "B": 0.0, "U": None}}

    def laminar_velocity(self, pairs, pk, p, halo):
        """The velocities the laminar term sees (n_total, d): with walls, wall rows carry the
        velocity that puts v_w at their face (no slip), not v_w itself."""
        if not self.has_walls:
            return p.velocity
        n = p.n_owned
        v = p.velocity.copy()
        v[:n] = no_slip_wall_velocity(pairs, pk, p.kind, p.velocity)
        halo.update(v)
        return v

    def viscous_mass(self, p):
        """(n_total,) the masses the viscous terms weight their pairs by: the walls' zero
        with free slip ([walls] slip = "free" or "free_damped": the fluid-wall pairs dropped),
        else p.mass."""
        if self.free_slip:
            return np.where(p.kind == KIND_FLUID, p.mass, 0.0)
        return p.mass

    def hold_walls(self, p, fluid, parts=None, terms=(), ev=None):
        """After every term: the walls follow their prescription (no acceleration). Moving walls
        first give their power -sum_w m a_w . v_w, a_w the conservative forces' acceleration on
        them (pressure and the terms with an energy; parts: {name: (n_owned, d) or uniform}),
        with the reactions the terms leave out of the wall rows (Term.reaction_power): the
        rate at which they work on the rest of the scene (docs/theory.md)."""
        if self.moving and parts is not None:
            a = parts["pressure"] + sum((parts[t.name] for t in terms if t.conservative and t.name in parts
                                         and np.ndim(parts[t.name]) == 2), 0.0)
            n = p.n_owned
            mw = p.kind[:n] == KIND_MOVING_WALL
            local = -float((p.mass[:n, None] * a * p.velocity[:n])[mw].sum())
            local += sum(t.reaction_power(ev) for t in terms if t.conservative and ev is not None)
            self.wall_power = self.comm.allreduce(local)
        if self.has_walls:
            p.acceleration[:p.n_owned][~fluid] = 0.0

    def fluid_only(self, w, kind):
        """Weights w (per pair with kind = the neighbours' kinds, or per particle) with the
        walls' dropped (walls keep out of the fluid's smoothing)."""
        return w * (kind == KIND_FLUID) if self.has_walls else w
