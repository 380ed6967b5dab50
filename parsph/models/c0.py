"""The C0 information-theoretic model: density, max-entropy shape functions, the volume
closure for the pressures, and the forces f1 + f2 + f3 (docs/theory.md)."""
import numpy as np

from parsph.core import backend, c0, closure_sums
from parsph.core.kernels import get_kernel
from parsph.core.neighbours import find_candidates, find_pairs, within
from parsph.parallel import allmax, allmin, allsum
from parsph.models.base import Model
from parsph.models.boundaries import Boundaries, surface_weight  # noqa: F401 (surface_weight re-exported)
from parsph.models.warm_start import PressureWarmStart
from parsph.particles import KIND_FLUID
from parsph.profiling import phase
from parsph.solvers.pressure import ClosureError, PressureClosure
from parsph import terms as term_modules
from parsph.terms.base import Evaluation
from parsph.terms.damping import held_rows
from parsph.budget import term_dots


def target_volumes(comm, mass, rho, rho0):
    """V0_i = (m_i / rho0) * sum_j (m_j / rho_j) / sum_j (m_j / rho0), owned (n,).

    sum_i V_i = sum_j m_j / rho_j whatever the pressures, so V(p) = V0 is solvable only
    when the targets have that total: the targets are the reference volumes m/rho0,
    rescaled to it (docs/theory.md, "Null space and targets").
    """
    return closure_targets(comm, mass, rho, np.full(len(mass), np.nan), mass / rho0, rescale=True)


def closure_targets(comm, mass, rho, fixed, reference, rescale):
    """Targets V0 (owned, (n,)): `fixed` (NaN where the particle has none) or else the
    `reference` volume; with `rescale`, the reference ones are scaled so that the total is
    sum m/rho (needed when the closure has its null space)."""
    free = np.isnan(fixed)
    V0 = np.where(free, reference, fixed)
    if rescale:
        total = allsum(comm, mass / rho)
        if allsum(comm, free.astype(float)) == 0:
            # every target fixed (targets = "initial" in a periodic scene): the total must
            # still be sum m/rho, so the fixed ones are scaled together
            return fixed * (total / allsum(comm, fixed))
        budget = total - allsum(comm, np.where(free, 0.0, fixed))
        V0 = np.where(free, reference * budget / allsum(comm, np.where(free, reference, 0.0)), fixed)
    return V0


def lattice_density(kernel, h, dx, dim, mass):
    """rho of a particle in an infinite square lattice of spacing dx: m sum_j W(|r_j|)."""
    k = int(np.ceil(h / dx))
    g = np.arange(-k, k + 1) * dx
    grids = np.meshgrid(*([g] * dim), indexing="ij")
    r = np.sqrt(sum(x.ravel() ** 2 for x in grids))
    return mass * float(kernel.value(r[r < h], h, dim).sum())


divergence_of_position = c0.divergence_of_position     # the free-surface criterion (kept here for callers)


def c0_fields(comm, pairs, pk, mass, rho, p, halo, c, logZ=None, V=None, keep_phi=True):
    """Every C0 quantity at given pressures (no solve). p, rho: (n_total,) with ghost rows
    filled; returns a dict of owned arrays (logZ, V, pbar, force) plus the per-pair
    phi_at (keep_phi; else not formed: the compiled smoothing forms each phi_b(r_a) in its
    loop) and the potential U (J, summed over ranks).

    Halo updates of log Z and pbar happen here, between the passes that need them; a
    caller that already holds log Z at these pressures (ghost rows filled), or the owned
    volumes V, passes them.
    """
    n = pairs.n_owned
    if logZ is None:
        logZ = np.zeros(pairs.n_total)
        logZ[:n] = c0.log_partition(pairs, pk, p, rho, c)
        halo.update(logZ)
    jit = None if keep_phi else backend.compiled()
    phi_at = None if jit is not None else c0.shape_at(pairs, pk, p, rho, logZ, c)
    if V is None:
        V = c0.volumes_at(pairs, pk, p, rho, logZ, mass, c)
    pbar = np.zeros(pairs.n_total)
    pbar[:n] = (jit.smooth_at(pairs.start, pairs.b, pk.logW, p, rho, logZ, c * c) if jit is not None
                else c0.smooth(pairs, phi_at, p))
    halo.update(pbar)
    f = c0.forces(pairs, pk, mass, rho, p, logZ, pbar, c)
    U = allsum(comm, c0.potential_terms(pairs, pk, mass, rho, logZ, c))
    return {"logZ": logZ, "phi_at": phi_at, "V": V, "pbar": pbar, "force": f, "U": U}


class C0Model(Model):
    """C0 model on owned + ghost particles; ghosts one support radius deep."""

    name = "C0"
    closure_reads_offsets = False     # C1's shape functions do (their moments)

    def __init__(self, case, comm):
        super().__init__()
        self.comm = comm
        self.kernel = get_kernel(case.kernel.name)
        self.h = case.support_radius
        self.spacing = case.particles.spacing
        self.dim, self.c, self.rho0 = case.dimension, case.physics.c, case.physics.rho0
        self.skin = case.skin_width
        self.ghost_width = self.h + self.skin
        self._candidates, self._candidates_epoch = None, None    # pairs within h + skin, and their rebuild epoch
        self.closure = self._make_closure(case, comm)
        self.warm_start = PressureWarmStart(self.closure.options.get("warm_start", "extrapolate"))
        self.filter_targets = case.closure.filter
        self._dt = None
        self.body_force = np.asarray(case.physics.gravity, float) if case.physics.gravity is not None else None
        self.free_surface = case.free_surface.detect
        from parsph.models import make_boundaries
        self.bounds = make_boundaries(case, comm, self.h)      # walls and free surface: [walls] model
        # the terms besides the pressure, in the order their accelerations are added
        # (parsph.terms); the boundary model's come last
        self.terms = term_modules.build(case, self.kernel) + self.bounds.terms
        self.damping = term_modules.build_damping(case)
        # drift terms change the potential energy by -sum m a.dr: they need the conservative
        # acceleration of the evaluation before their drift (the budget's estimate)
        self._keep_conservative = any(t.moves_particles for t in self.terms)
        self._a_conservative = None
        # derived output fields the case asks for ([output] fields), kept per evaluation
        self._kept = {k: None for k in case.output.fields if k in ("pbar",)}
        self.targets = case.closure.targets
        # sum_j W of the perfect lattice (1/m^d): the reference volume m/rho_lattice is its
        # inverse. It is the volume of a particle in that lattice, so that a
        # lattice at rest needs p = 0 also where nothing rescales the targets
        self.n_lattice = lattice_density(self.kernel, self.h, case.particles.spacing, self.dim, case.mass) / case.mass
        # a kernel sum this far above rho0 means the particles have clumped: the pair
        # sums (and the memory they take) would explode, so the run stops with a diagnosis
        self.max_density_ratio = 4.0

    def _make_closure(self, case, comm):
        return PressureClosure(comm, case.physics.c, case.physics.rho0, case.closure.background_pressure, jacobian=case.closure.jacobian,
                               pc_matrix=case.closure.pc_matrix, options=case.closure.petsc, dim=case.dimension)

    def step_bounds(self):
        """The terms' bounds on the step (parsph.timestep; max_dt: the smallest of theirs)."""
        out = {}
        for term in ([self.damping] if self.damping is not None else []) + self.terms:
            for key, value in term.step_bounds().items():
                out[key] = min(out[key], value) if key == "max_dt" and key in out else value
        return out

    def _density(self, pairs, pk, p, halo):
        """The model's density of the owned particles, (n_owned,) (kg/m^d): m sum W."""
        return c0.density(pairs, pk, p.mass)

    def _fields_at_solution(self, pairs, pk, p, halo, sol):
        """The model's fields at the closure's solution `sol` (a ClosureSolution; its
        pressures in p.pressure, ghost rows filled): dict with force, V, U (see c0_fields)."""
        return c0_fields(self.comm, pairs, pk, p.mass, p.density, p.pressure, halo, self.c,
                         logZ=sol.logZ_full, V=sol.volume, keep_phi=False)

    def _check_state(self, p, step):
        """Collective sanity check before the pair search: finite positions, and no
        clumping (the density of the previous evaluation, carried by the particles)."""
        from mpi4py import MPI
        from parsph.errors import BlowUp
        n = p.n_owned
        local = np.array([0.0 if np.all(np.isfinite(p.position[:n])) else 1.0,
                          (p.density[:n].max() / self.rho0) if n else 0.0])
        flags = np.empty(2)
        self.comm.Allreduce(local, flags, op=MPI.MAX)
        if flags[0]:
            raise BlowUp(f"non-finite particle positions at step {step}: the run has blown up")
        if flags[1] > self.max_density_ratio:
            raise BlowUp(f"particles clumped at step {step}: a kernel density {flags[1]:.1f} times rho0; "
                              "the flow has become unstable (see docs/validation.md)")

    def evaluate(self, particles, halo, step, dt=None, t=None):
        """Pairs, density, closure and accelerations at the particles' positions; dt (s): the
        step since the last evaluation (None for the first), which the closure damping needs;
        t (s): the time of these positions (walls that move in time)."""
        n, p = particles.n_owned, particles
        self._dt, self.bounds.time = dt, t
        self._check_state(p, step)
        with phase("pairs"):
            pairs = self._pairs(p, halo)
            pk = c0.kernel_on_pairs(pairs, self.kernel, self.h, self.dim)
        with phase("density"):
            p.density[:n] = self._density(pairs, pk, p, halo)
            halo.update(p.density)
        fluid = p.kind[:n] == KIND_FLUID
        with phase("surface"):
            self.bounds.detect_surface(pairs, pk, p, fluid)
        neighbours = self._check_pairs(pairs, p, fluid, step)
        try:
            self._closure_and_forces(pairs, pk, p, halo, step, fluid)
        except ClosureError as exc:
            raise ClosureError(f"{exc}\n{self._closure_hint(p, neighbours)}") from None

    def _closure_hint(self, p, neighbours):
        """The likeliest cause of a failed closure, from what the model can see (collective)."""
        lo, mean = neighbours
        ratio = allmax(self.comm, np.abs(p.pressure[:p.n_owned])) / (self.rho0 * self.c ** 2)
        text = (f"(fluid particles have {mean:.1f} neighbours on average, fewest {lo:g}, within the support "
                f"{self.h / self.spacing:g} dx; pressures of the last solve up to {max(ratio, 0.0):.3g} rho0 c^2)")
        if mean < 10:
            return text + ": with fewer than ~10 neighbours the closure is often singular; use a larger [kernel] support"
        if ratio > 10:
            return text + (": at |p| >> rho0 c^2 the volumes depend on p exponentially and Newton fails; c is too "
                           "small for this flow (measured: a hydrostatic column runs at max p = 10 rho0 c^2 and stops at 30; docs/stability.md)")
        return text + ": a smaller dt, [shifting], or -pressure_snes_monitor -pressure_ksp_converged_reason to see more"

    def _check_pairs(self, pairs, p, fluid, step):
        """Collective: BlowUp if two particles coincide (r < 1e-9 h: the discretisation
        has collapsed) or a fluid particle has no neighbour within the support and no
        free-surface row holds it at p = 0 (its volume does not depend on any pressure: the
        closure's row is singular). Returns (fewest, mean) neighbours of a fluid particle."""
        from parsph.errors import BlowUp
        n = p.n_owned
        count = np.diff(pairs.start) - 1          # the self pair excluded
        lone = fluid & (count == 0)
        if self.free_surface:
            lone &= p.surface[:n] < 1.0
        close = pairs.r < 1e-9 * self.h
        # every self pair is at r = 0: only more close pairs than rows means a coincidence
        n_same = int(np.count_nonzero(close)) - n
        same = (close & (pairs.a != pairs.b)) if n_same else np.zeros(0, bool)
        nf = int(fluid.sum())
        stats = self.comm.allreduce(np.array([int(lone.sum()), n_same, nf, float(count[fluid].sum())]))
        fewest = allmin(self.comm, count[fluid].astype(float))
        for what, total, ids in (("have no neighbour within the support", stats[0], p.id[:n][lone]),
                                 ("coincide with another particle", stats[1], p.id[:n][pairs.a[same]] if n_same else p.id[:0])):
            if total:
                found = self.comm.allgather([int(i) for i in ids[:5]])
                first = sorted({i for part in found for i in part})[:5]
                hint = ("nothing holds their volume: switch on [free_surface] detect (an isolated particle "
                        "then flies at p = 0) or keep the fluid together" if what.startswith("have") else
                        "the particle distribution has collapsed: check the scene or restart file, or reduce dt")
                raise BlowUp(f"at step {step}: {int(total)} particle(s) {what} (ids {', '.join(map(str, first))}); "
                             f"{hint}")
        return fewest, stats[3] / max(stats[2], 1)

    def _pairs(self, p, halo):
        """Pairs within h; with a skin, from the candidates found within h + skin when the
        Simulation last rebuilt the ghosts (a new halo object), distances refreshed."""
        if not self.skin:
            return find_pairs(p.position, p.n_owned, self.h)
        if halo.epoch != self._candidates_epoch:
            self._candidates = None        # the old list goes before the new one is built
            self._candidates = find_candidates(p.position, p.n_owned, self.h + self.skin)
            self._candidates_epoch = halo.epoch
        return within(self._candidates, p.position, self.h)

    def _closure_and_forces(self, pairs, pk, p, halo, step, fluid):
        n = p.n_owned
        if self.damping is not None:
            self.damping.before_solve(p, self._dt)
        surface = p.surface[:n]
        n_dirichlet = int(self.comm.allreduce(int((surface > 0).sum()))) if self.free_surface else 0
        self.bounds.begin_closure(pairs, pk, p, halo)
        self._set_fixed_targets(pairs, pk, p, halo, fluid)
        V0 = closure_targets(self.comm, p.mass[:n], p.density[:n], p.target[:n],
                             np.full(n, 1.0 / self.n_lattice), rescale=n_dirichlet == 0)   # m / rho_lattice
        if self.filter_targets:
            V0 = self._filtered_targets(pairs, pk, p, halo, V0, n_dirichlet == 0)
        # the closure reads only log W of the kernel values and (C0) not the pair geometry: free
        # the rest while it runs, its matrices and AMG hierarchy being the peak of the step's
        # memory (the forces form them again, one pass each)
        pk.keep_log_only()
        if not self.closure_reads_offsets:
            pairs.forget_geometry()
        # Newton's starting point (owned rows; after the targets, which read the last solution)
        self.warm_start.apply(p.pressure[:n], p.id[:n], self._dt)
        with phase("closure"):
            try:
                sol, passes, self._effort = self.bounds.solve(self.closure, pairs, pk, p, halo, V0, step,
                                                         surface if (n_dirichlet or self.bounds.dry_walls or self.bounds.dry_fluid) else None,
                                                         ~fluid)
            except ClosureError:
                self.warm_start.undo(p.pressure[:n])
                raise
        self.warm_start.solved()
        with phase("forces"):
            U, budget = self._forces(pairs, pk, p, halo, fluid, V0, n_dirichlet, sol)
        self.diagnostics = dict(sol.stats, potential=U, terms=budget | self.bounds.budget_dots(), work_events=self.bounds.work_events(),
                                pairs=len(pairs), closure_solves=passes,
                                newton_its=self._effort[0], ksp_its=self._effort[1],
                                surface_particles=int(self.comm.allreduce(int((p.surface[:n] >= 0.5).sum())))
                                if self.free_surface else 0)

    def _forces(self, pairs, pk, p, halo, fluid, V0, n_dirichlet, sol):
        """Accelerations of the owned particles at the closure's solution `sol` (with
        damping, at p + tau dp/dt): the pressure's, then each term's in order; the walls are
        then held. Returns (U (J), the budget's dots: parsph.budget.term_dots)."""
        n = p.n_owned
        p.pressure[:] = sol.pressure_full      # gauge-fixed, ghost rows filled
        used = (self.damping.damped(p, self._dt, held_rows(p, self.bounds.holds_rows), self.comm)
                if self.damping is not None else None)
        fl = self._fields_at_solution(pairs, pk, p, halo, sol) if used is None else \
            self._damped_fields(pairs, pk, p, halo, sol, used)
        if "pbar" in self._kept:
            self._kept["pbar"] = np.array(fl["pbar"][:n])
        acc = p.acceleration[:n]
        a_pressure = fl["force"] / p.mass[:n, None]
        acc[:] = a_pressure
        ev = Evaluation(self.comm, pairs, pk, p, halo, fluid, self.bounds, closure=(V0, fl["V"][:n]))
        parts = {"pressure": a_pressure}
        a_cons = a_pressure.copy() if self._keep_conservative else None
        for term in self.terms:
            a = term.acceleration(ev)
            if a is None:
                continue
            acc += a
            parts[term.name] = a
            if a_cons is not None and term.conservative:
                a_cons += a
        self.bounds.hold_walls(p, fluid, parts, self.terms, ev)
        for term in self.terms:
            term.after_forces(ev)
        self._a_conservative = a_cons
        p.volume[:n] = fl["V"]
        # this rank's parts: term_dots sums them over ranks (once)
        local = {"pressure": float((p.pressure[:n] * V0).sum()) if n_dirichlet else 0.0}
        local.update((t.name, t.energy(ev)) for t in self.terms if t.conservative)
        # no gauge cancels sum p V0 at a free surface (docs/theory.md, "Free surface"): it is
        # part of the pressure's energy
        energies, dots = term_dots(self.comm, p, fluid, parts, local, [t.name for t in self.terms])
        energies["pressure"] += fl["U"]
        U = sum(energies.values())
        return U, {k: dict(dots[k], U=energies.get(k)) for k in dots}

    def output_field(self, name):
        return self._kept.get(name)

    def _damped_fields(self, pairs, pk, p, halo, sol, used):
        """c0_fields with the forces at the damped pressures `used` (owned rows; ghost rows
        filled here), V and U at the solved p (docs/theory.md, "Closure damping")."""
        halo.update(used)
        fl = c0_fields(self.comm, pairs, pk, p.mass, p.density, used, halo, self.c, keep_phi=False)
        fl["V"] = sol.volume
        fl["U"] = allsum(self.comm, c0.potential_terms(pairs, pk, p.mass, p.density, sol.logZ_full, self.c))
        return fl

    def _filtered_targets(self, pairs, pk, p, halo, V0, rescale):
        """Targets that leave the particle-scale part of the volume error to the particles:
        T = V(0) - S^k[V(0) - V0], S the Shepard smoothing over the support, so that only the
        smooth part of V(0) - V0 drives the pressure (docs/theory.md, "Filtered targets")."""
        n = p.n_owned
        m, rho = p.mass, p.density
        vol = m / rho                                               # (n_total,): per particle, not per pair
        V_nat = closure_sums.pair_pass(pairs, pk.W, vol * vol)     # V(p = 0)
        err = halo.extend(V_nat - V0)
        # walls keep their own targets and do not enter the fluid's smoothing: their volume
        # errors are exposure, not particle-scale disorder
        u = self.bounds.fluid_only(vol, p.kind)
        norm = closure_sums.pair_pass(pairs, pk.W, u)   # the Shepard denominator, the same for every pass
        norm = np.where(norm > 0, norm, 1.0)   # walls with no fluid around (their T is V0)
        smooth = closure_sums.pair_pass(pairs, pk.W, u * err) / norm
        for _ in range(self.filter_targets - 1):
            err = halo.extend(smooth)
            smooth = closure_sums.pair_pass(pairs, pk.W, u * err) / norm
        T = V_nat - smooth
        if self.bounds.has_walls:
            T = np.where(p.kind[:n] == KIND_FLUID, T, V0)
        if rescale:
            T *= allsum(self.comm, m[:n] / rho[:n]) / allsum(self.comm, T)
        return T

    def regularise_drift(self, particles, dt, mobile):
        """The drift terms' moves of the owned rows (particle shifting's dr with v carried
        along, the transport velocity's dt dv), from the last evaluation; returns {term name:
        the energy it put in (J, this rank)} (parsph.terms.base.Term.drift)."""
        movers = [t for t in self.terms if t.moves_particles]
        if not movers:
            return {}
        p, n = particles, particles.n_owned
        speed = 0.0
        if any(t.name == "shifting" for t in movers):
            speed = max(allmax(self.comm, np.sqrt((p.velocity[:n] ** 2).sum(axis=1))), 0.0)   # collective
        out = {t.name: t.drift(p, dt, mobile, self._a_conservative, speed) for t in movers}
        for t in movers:
            if getattr(t, "neutral", False):        # the energy-neutral shift (collective)
                out[t.name] += t.take_back(self.comm, p, out[t.name])
        return out

    def close(self):
        """Free the closure's PETSc objects (collective)."""
        self.closure.close()

    def solver_options(self):
        """The closure's options (defaults, the case's, the command line's)."""
        return self.closure.options.full()

    solver_retries = property(lambda self: self.closure.pc_retries, doc="Closure solves redone with a fresh AMG set-up.")
    solver_setups = property(lambda self: self.closure.pc_setups, doc="Closure solves that set AMG up afresh.")

    # -- what a checkpoint carries (parsph.simulation, parsph.io.checkpoint) -----------------
    def resumable(self, step):
        """True if the evaluation at `step` (the next one) depends only on the particles and
        carried_state(): a checkpoint written before it continues bitwise. The same on every
        rank."""
        return self.closure.next_solve_fresh(step)

    def carried_state(self, n_owned):
        """{name: (n_owned, ...) array} of the model's state between steps beyond the particle
        arrays (owned rows in their order): the terms' (the shift's gradients, the transport
        velocity's a_b), the conservative acceleration the drift terms' energy reads, the warm
        start's."""
        out = {}
        for term in self.terms + ([self.damping] if self.damping is not None else []):
            out.update(term.carried_state())
        if self._a_conservative is not None:
            out["a_conservative"] = self._a_conservative.copy()
        out.update(self.warm_start.carried_state(n_owned))
        return out

    def restore_carried_state(self, data, dt, halo=None):
        """Take back what carried_state() gave (owned rows of this rank, after any migration);
        halo: the ghosts rebuilt exactly as the interrupted run had them (same layout), which
        state kept per halo (C1's multipliers) may then reuse; None otherwise. The warm start's
        previous solution is matched by global id and needs neither."""
        for term in self.terms + ([self.damping] if self.damping is not None else []):
            term.restore_carried_state(data, dt)
        if "a_conservative" in data:
            self._a_conservative = data["a_conservative"]
        self.warm_start.restore(data)

    def rebuilt(self, particles, halo):
        """The ghosts were just rebuilt (a new halo): find the candidate pairs within h + skin
        at these positions, as the first evaluation on this halo would."""
        if self.skin:
            self._candidates = find_candidates(particles.position, particles.n_owned, self.h + self.skin)
            self._candidates_epoch = halo.epoch

    def _set_fixed_targets(self, pairs, pk, p, halo, fluid):
        """Particles whose target is a property (walls; fluid with targets = "initial")
        get their volume in the first configuration they are seen in, at the pressures they
        carry then (the case's initial pressure field): that state is then an exact
        solution of the closure."""
        if not (self.bounds.has_walls or self.targets == "initial"):
            return                  # same on every rank: the case decides
        n = p.n_owned
        need = np.isnan(p.target[:n]) & (~fluid | (self.targets == "initial"))
        if not self.comm.allreduce(int(need.any())):
            return
        # ghost rows of p were copied from their owners by the redistribution; walls with no
        # fluid within two supports are dry rows (p = 0) from the first solve: the others'
        # targets are their volumes with those at 0
        self.bounds.prepare_fixed_targets(p, halo, fluid)
        V = self._volumes_at(pairs, pk, p.pressure, p.density, p.mass, halo)
        V = self.bounds.fixed_targets(V, fluid, 1.0 / self.n_lattice)
        p.target[:n] = np.where(need, V, p.target[:n])

    def _volumes_at(self, pairs, pk, pressure, rho, mass, halo):
        """The model's volumes V (n_owned,) at given pressures (ghost rows valid)."""
        logZ = halo.extend(c0.log_partition(pairs, pk, pressure, rho, self.c))
        return c0.volumes_at(pairs, pk, pressure, rho, logZ, mass, self.c)
