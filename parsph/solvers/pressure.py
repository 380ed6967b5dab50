"""The volume closure V_i(p) = V0_i as a PETSc SNES (options prefix `pressure_`).

Unknowns and residual are made dimensionless with scalars (so the Jacobian stays
symmetric): phat = p / (rho0 c^2), F_i = (V_i(p) - V0_i) / Vbar, Vbar the mean target
volume. The Jacobian is the weighted graph Laplacian of docs/theory.md,

    dF/dphat = (rho0 / Vbar) [diag(C 1) - C],   C = Q^T Q,
    Q_ji = sqrt(m_j / rho_j^2) phi_i(r_j)  (rows: evaluation points j, columns: nodes i),

whose reach is twice the support. Q has one row per owned point, so it is assembled from
the pair list without off-process entries, and PETSc's MatTransposeMatMult forms C
across ranks (the symbolic product is reused between Newton iterations).

Jacobian modes (option -pressure_jacobian):
  assembled   : J = the matrix above (MPIAIJ); also the preconditioning matrix.
  matrix_free : J v = D v - Q^T (Q v), D = Q^T Q 1, as a python-type Mat, Q applied from
                the pair list (volume_problem.PairMatrix: two pair passes and two halo
                exchanges per product, no PETSc copy of Q); the preconditioning matrix is chosen by
                -pressure_pc_matrix full (the assembled J) or pairs (default: the j = i
                and j = k terms only, i.e. the reach of one support, 4x fewer entries).
-pressure_snes_mf_operator replaces J by PETSc's finite-difference operator.
The constant vector (p -> p + C leaves V unchanged) is attached as the null space; the
gauge is then fixed after each solve: sum_i w_i p_i = p_background, w_i = V0_i / sum V0.

Free-surface rows: with a surface weight s_i in [0, 1] per particle (1 on the surface, 0 in
the bulk, continuous in between so that nothing jumps when a particle crosses the
detection threshold) the residual is the blend

    F_i = (1 - s_i) (V_i - V0_i) / Vbar + s_i phat_i,

s_i = 1 being the Dirichlet condition p_i = 0. The Jacobian rows are blended alike,
(1 - s) J + diag(s), in the assembled, matrix-free and preconditioning matrices; the
blend is not symmetric, so the default KSP becomes GMRES. With any s_i > 0 there is no
null space and no gauge.
"""
import atexit
from dataclasses import dataclass

import numpy as np
from petsc4py import PETSc

from parsph.errors import BlowUp
from parsph.parallel import allsum
from parsph.profiling import phase
from parsph.solvers import petsc_c
from parsph.solvers.amg_schedule import AMGSchedule
from parsph.solvers.stopping import RelativeStop
from parsph.solvers.closure_options import (COARSENING, DEFAULTS, OWN, PREFIX, VOLUME_MAX, VOLUME_RTOL,  # noqa: F401 (re-exported)
                                            closure_choices, closure_options)
from parsph.solvers.shapes import C0Shapes
from parsph.solvers.volume_problem import (ProblemSettings, VolumeProblem, _MatrixFreeJacobian,  # noqa: F401
                                           _max)

_REASONS = {v: k for k, v in vars(PETSc.SNES.ConvergedReason).items() if isinstance(v, int)}


# Every closure ever made, in creation order, held strongly: their PETSc objects are then
# destroyed only by close(), at the same point of the program on every rank, never by the
# garbage collector at rank-dependent times (hypre frees communicators when destroyed,
# which is collective: a destroy at different moments on different ranks deadlocks).
_LIVE = []


@atexit.register
def _close_all():
    """Destroy the closures' PETSc objects before PETSc and MPI finalize (registered after
    petsc4py's and mpi4py's own exit handlers, so it runs before them), in creation order
    on every rank: a parallel SNES left to the garbage collector after MPI_Finalize
    crashed the process on exit."""
    for closure in _LIVE:
        closure.close()


@dataclass(frozen=True)
class ClosureSolution:
    """What a closure solve returns: the solved fields and the solve's effort."""

    pressure: np.ndarray        # (n_owned,) Pa, gauge fixed
    volume: np.ndarray          # (n_owned,) m^d (m^2 per unit depth in 2D), V_i at the solution
    pressure_full: np.ndarray   # (n_total,) Pa, owned rows then ghost rows
    logZ_full: np.ndarray       # (n_total,) log of the partition functions, owned then ghost rows
    stats: dict                 # newton_its, ksp_its, reason, fnorm, history, max/rms_volume_error, step_volume_change


class ClosureError(BlowUp):
    """The pressure Newton solve failed (the SNES reason is the same on every rank)."""


class PressureClosure:
    """Solves V(p) = V0 for the pressures of the owned particles: the solver, which holds the
    SNES and its options, the AMG schedule, the preconditioning matrix kept between solves,
    and one VolumeProblem per solve (parsph.solvers.volume_problem).

    comm; c: sound speed (m/s); rho0: reference density; background_pressure: the gauge
    p_b (Pa); options: {name: value} defaults for the options database under `pressure_`
    (the case's [closure.petsc] table); the command line overrides them; shapes: the shape
    functions (parsph.solvers.shapes; C0Shapes by default, the C1 model's C1Shapes).
    dim: 2 or 3 (BoomerAMG's default coarsening, COARSENING).
    """

    def __init__(self, comm, c, rho0, background_pressure=0.0, jacobian="matrix_free", pc_matrix="auto",
                 options=None, shapes=None, dim=2):
        self.comm, self.c, self.rho0, self.pb = comm, float(c), float(rho0), float(background_pressure)
        self.shapes = shapes if shapes is not None else C0Shapes()
        self.options = closure_options(options, dim)
        self.jacobian, self.pc_matrix, self.pc_setup_every = closure_choices(jacobian, pc_matrix, self.options)
        self.schedule = AMGSchedule(self.pc_setup_every)
        self._stop = RelativeStop(self.options.get("volume_rtol", VOLUME_RTOL, float),
                                  self.options.get("volume_max", VOLUME_MAX, float),
                                  ksp_atol="ksp_atol" not in self.options)
        self._step = None                            # the step of the last solve
        self.last = {}
        self._step_change = float("nan")             # RMS of the residual at the step's first start
        self.snes = None
        self.problem = None                          # the VolumeProblem of the solve under way
        self.P = None                                # the preconditioning matrix, kept while its set-up is reused
        self._held = None                            # the last problem's PETSc objects, destroyed at the next set-up
        self._reuse_pc = False                       # this solve keeps the previous AMG set-up
        self._gidx = None                            # (rebuild epoch, global numbers of its rows)
        self._newton_rebuild = False                 # the last solve rebuilt P at every Newton iteration
        self.pc_retries = 0                          # solves redone with a fresh AMG set-up
        self.pc_setups = 0                           # solves that set AMG up afresh
        self._force_rebuild = False                  # a retry rebuilds P at every Newton iteration
        self._pc_ready = False                       # the PC holds a set-up a solve may reuse
        self._p_dropped = False                      # P replaced by its diagonal after the set-up
        _LIVE.append(self)

    def next_solve_fresh(self, step):
        """True if the first solve of `step` sets its AMG preconditioner up afresh whatever
        the rows: the closure then carries nothing into it that a checkpoint lacks (its warm
        start is the particles' pressure), so a restart from the step before repeats the run
        bitwise."""
        return self.schedule.next_solve_fresh(step, self._pc_ready)

    def _release(self):
        """Destroy the previous solve's PETSc objects explicitly (P too unless its set-up is
        reused): dropping the Python references alone leaked about 1 MB per solve at
        N = 1,024 (measured)."""
        if self._held is not None:
            objects, ctx = self._held
            for obj in objects:
                if obj is not None:
                    obj.destroy()
            if ctx is not None:
                ctx.forget()
                ctx.free()
        self._held = None
        if not self._reuse_pc and self.P is not None:
            self.P.destroy()
            self.P = None

    def _retire(self):
        """The solve's problem goes (its arrays with it); its P is kept for a later reuse and its
        other PETSc objects until the next set-up (the SNES may hold them until then)."""
        if self.problem is not None:
            self.P, self._held = self.problem.P, self.problem.petsc_objects()
            self.problem.forget_pairs()
            self.problem = None

    def problem_for(self, pairs, pk, mass, rho, halo, V0, surface=None, coupling=None):
        """The VolumeProblem of a solve on these inputs (the previous one's PETSc objects
        destroyed first); the solve's matrices are then built on it."""
        self._retire()                    # a solve that failed: its objects go like a finished one's
        self._release()
        comm, n = self.comm, pairs.n_owned
        if self._gidx is None or self._gidx[0] != halo.epoch:
            # global row numbers, owned and ghost: fixed while the halo is (every rank
            # rebuilds its halo at the same step, so the branch is the same everywhere)
            rstart = comm.exscan(n) or 0
            gidx = np.zeros(pairs.n_total, dtype=np.int64)
            gidx[:n] = rstart + np.arange(n)
            self._gidx = (halo.epoch, halo.update(gidx).astype(PETSc.IntType))
        settings = ProblemSettings(self.c, self.rho0, self.jacobian, self.pc_matrix,
                                   self.options.get("pc_shift", 1e-8, float), self.options.get("pc_drop", 0.0, float),
                                   bool(self.options.get("pc_newton_rebuild", 0, int)) or self._force_rebuild)
        self._newton_rebuild = settings.newton_rebuild      # of the last solve (its retry reads it)
        self.problem = VolumeProblem(comm, settings, self.shapes, pairs, pk, mass, rho, halo, V0, surface,
                                     self._gidx[1], self.P, self._reuse_pc, coupling)
        return self.problem

    def close(self):
        """Free the PETSc objects (SNES, matrices); the closure can still solve again."""
        self._reuse_pc = self._pc_ready = self._p_dropped = False
        self._retire()
        self._release()
        if self.snes is not None:
            self.snes.destroy()
            self.snes = None

    def solve(self, pairs, pk, mass, rho, halo, V0, p_guess, step=0, surface=None, coupling=None):
        """Solve for the owned pressures (Pa), (n_owned,), from the warm start p_guess;
        surface: optional (n_owned,) weights s_i in [0, 1] of the p = 0 condition; coupling:
        optional RowCoupling (parsph.solvers.matrix_free) that holds those rows at a
        function of other pressures instead. Returns a ClosureSolution.

        While `halo` is the one of the previous solve, the rows are the same particles in
        the same order (no migration in between: a Verlet skin), so the SNES is kept and
        its AMG set-up is reused: it is redone on the first solve after the rows change
        and on the first solve of steps 1, 1 + k, 1 + 2k, ... (k = -pressure_pc_setup_every,
        default 10; 1: every step). The schedule depends only on the step numbers and the
        neighbour rebuilds, so a restart repeats it. A solve
        that fails with a reused set-up is redone once with a fresh one (pc_retries)."""
        try:
            return self._solve(pairs, pk, mass, rho, halo, V0, p_guess, step, surface, coupling=coupling)
        except ClosureError:
            if not self._reuse_pc and self._newton_rebuild:
                raise
            # the kept AMG set-up may have gone stale (e.g. dry walls switching rows; or, in a
            # fresh solve, the warm start's P far from the solution's): the same solve once
            # more with a fresh set-up rebuilt at every Newton iteration before giving up
            # (collective: the SNES reason is the same on every rank)
            self.pc_retries += 1
            self._force_rebuild = True
            # a new SNES: the failed one's KSP still holds the failed solve's operator, whose
            # pair data the retry's set-up frees (GAMG then applied it: a crash, not a diagnosis)
            self.snes.destroy()
            self.snes = None
            self._pc_ready = self._p_dropped = False
            try:
                return self._solve(pairs, pk, mass, rho, halo, V0, p_guess, step, surface, fresh_pc=True,
                                   coupling=coupling)
            finally:
                self._force_rebuild = False

    def _solve(self, pairs, pk, mass, rho, halo, V0, p_guess, step, surface, fresh_pc=False, coupling=None):
        self._reuse_pc, same_rows = self.schedule.decide(halo.rows_epoch, surface is not None, step, self._pc_ready,
                                                         fresh_pc)
        self.pc_setups += not self._reuse_pc
        prob = self.problem_for(pairs, pk, mass, rho, halo, V0, surface, coupling)
        snes = self._snes(same_rows)
        x = PETSc.Vec().createMPI(prob.sizes[0], comm=self.comm)
        f = x.duplicate()
        snes.setFunction(self._residual, f)
        # matrices exist before SNES set-up: build them at the warm start
        guess = np.asarray(p_guess[:prob.n], dtype=float) / prob.scale_p
        if prob.s is not None:
            # held rows start at p = 0, coupled ones (RowCoupling) at their warm start
            held = prob.s >= 1.0
            if prob.coupling is not None:
                held &= ~prob.coupled_rows
            guess = np.where(held, 0.0, guess)
        x.setArray(guess)
        prob.fields(x.getArray(readonly=True))
        ksp = snes.getKSP()
        ksp.setType("gmres" if prob.s is not None else "cg")   # blended rows: not symmetric
        # the tolerances on the true residual, the volume error the Newton iteration reads (the
        # stop's KSP atol is in its units): the preconditioned norm carries the AMG's scaling,
        # so an absolute tolerance in volume units would mean something else there. GMRES is
        # preconditioned on the right, where it minimises the true residual itself at no extra
        # cost (-pressure_ksp_pc_side and -pressure_ksp_norm_type win over both)
        if prob.s is not None:
            ksp.setPCSide(PETSc.PC.Side.RIGHT)
        ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
        self._pc_ready = False
        if self._drops_p(first=True):
            # a fresh AMG set-up on the pairs matrix: P is built, set up from and dropped
            # before Q's values exist (the two are never alive together)
            with self.options.inserted():
                snes.setFromOptions()
            self._preconditioner_first(snes)
        prob.matrices()
        prob._built_at = x.getArray(readonly=True).copy()
        Jmat = self._operator()
        snes.setJacobian(self._jacobian, Jmat, prob.P)
        # the solver's options are in the database while it reads them (set-up, and the
        # -*_view / monitor options a solve reads), and taken out again after
        with self.options.inserted() as opt:
            snes.setFromOptions()
            if Jmat is not None and self._drops_p():
                self._set_up_pc_and_drop_p(snes)
                snes.setJacobian(self._jacobian, Jmat, prob.P)
            # absolute tolerance: -pressure_volume_tol, the RMS of (V - V0)/Vbar Newton stops at
            # (parsph's option, 1e-10; an explicit -pressure_snes_atol wins); the linear solves
            # need not go below a hundredth of it (asking for more, near a warm start, drives CG
            # into round-off, where it reports an indefinite operator)
            atol = opt.get("snes_atol", opt.get("volume_tol", 1e-10, float) * np.sqrt(prob.N), float)
            snes.setTolerances(atol=atol)
            # and the step's own error: all but volume_rtol of the step's first start removed
            # (solvers/stopping.py; volume_rtol 0: the absolute test alone)
            first, self._step = step != self._step, step
            self._stop.begin(step)
            snes.setConvergenceTest(self._stop if self._stop.volume_rtol > 0 else None)
            if "ksp_atol" not in opt:
                snes.getKSP().setTolerances(atol=1e-2 * atol)
            snes.setConvergenceHistory(reset=True)
            snes.solve(None, x)
        if first:      # the step's own volume change, RMS (the residual at the step's first start)
            self._step_change = float(snes.getConvergenceHistory()[0][0]) / np.sqrt(prob.N)
        reason = snes.getConvergedReason()
        if reason <= 0:       # the reason is the same on every rank
            raise ClosureError(f"pressure closure failed at step {step}: SNES {_REASONS.get(reason, reason)} "
                               f"after {snes.getIterationNumber()} Newton iterations, |V - V0|/Vbar = "
                               f"{snes.getFunctionNorm():.3e} (2-norm over {prob.N} particles); try "
                               "-pressure_snes_monitor -pressure_ksp_converged_reason")
        self._pc_ready = True
        p, V = self._gauge_and_record(snes, x.getArray(readonly=True).copy(), V0)
        for obj in (x, f):
            obj.destroy()
        if Jmat is not None and self.jacobian == "matrix_free":
            Jmat.destroy()
        sol = ClosureSolution(p, V, prob.p_full, prob.logZ_full, dict(self.last))
        self._retire()
        return sol

    # the SNES calls these, which pass the call on to the solve's problem: a callback bound to
    # the problem would keep it (and its pairs) alive in the SNES until the next solve, beside
    # the next evaluation's pairs
    def _residual(self, snes, X, F):
        self.problem.residual(snes, X, F)

    def _jacobian(self, snes, X, J, P):
        self.problem.jacobian_callback(snes, X, J, P)

    def _drops_p(self, first=False):
        """True when this solve's P can go once the AMG hierarchy is built from it: a fresh
        BoomerAMG set-up that serves the whole solve (-pressure_pc_newton_rebuild 0) and the
        solves that reuse it. BoomerAMG holds its own copy of P's values (its finest level),
        so P is a second copy of the largest matrix of the closure (3D: ~100 entries per
        row); PCs that apply P itself (SOR, ...) keep it, as does a run that sets
        -pressure_snes_lag_preconditioner itself. first: before the matrices are built,
        for the C0 pairs matrix (built then from the fields alone); else after them, for a
        P that is there (the C1 closure's)."""
        opt = self.options
        common = (not self._reuse_pc and not self._newton_rebuild and not self._p_dropped
                  and opt.get("pc_type", "hypre") == "hypre" and opt.get("pc_hypre_type", "boomeramg") == "boomeramg"
                  and "snes_lag_preconditioner" not in opt)
        if first:
            return common and self.shapes.forms_p_first and self.pc_matrix == "pairs"
        return common and self.problem.P is not None

    def _preconditioner_first(self, snes):
        """The pairs matrix P at the current fields (the C0 closure), its AMG set-up, and P
        dropped (_set_up_pc_and_drop_p); the Newton iterations then reuse the set-up
        (frozen), as -pressure_pc_newton_rebuild 0 has them do."""
        prob = self.problem
        with phase("jacobian"):
            phi_at = prob.self_shape()       # None, or phi_b(r_a) where the pairs matrix reads it (numpy)
            prob.preconditioning_matrix(None, phi_at)
        del phi_at
        prob._pc_frozen = True
        # the set-up reads P only: log W (8 bytes per pair) goes for it and comes back after,
        # from the distances (themselves formed for it, then freed again if they were)
        pairs, pk = prob.pairs, prob.pk
        had_r = pairs._r is not None
        pk.release_log()
        self._set_up_pc_and_drop_p(snes)
        pk.form_log()
        if not had_r:
            pairs.forget_geometry()

    def _set_up_pc_and_drop_p(self, snes):
        """Build the AMG hierarchy from P now, before the Newton iterations, give the SNES the
        preconditioner lag -1 (it otherwise tells the KSP to set its PC up again at every
        Jacobian; with -1 PETSc keeps the set-up whatever matrices the KSP is handed) and
        replace P by its diagonal: the solve and the next ones that reuse the set-up apply
        the hierarchy only. Without the lag call (petsc_c) P is kept. The diagonal (one
        entry per row) is what the SNES and KSP hold as the preconditioning matrix; were it
        ever set up from, the result would be a weaker preconditioner (more iterations), not
        a dense conversion (PCHYPRE converts a shell matrix column by column)."""
        prob = self.problem
        ksp = snes.getKSP()
        ksp.setOperators(prob.P, prob.P)
        ksp.getPC().setUp()
        if not petsc_c.snes_set_lag_preconditioner(snes, -1):
            return
        diagonal = prob.P.getDiagonal()
        stand_in = PETSc.Mat().createAIJ(prob.sizes, nnz=(1, 0), comm=self.comm)
        stand_in.setDiagonal(diagonal)
        stand_in.assemble()
        diagonal.destroy()
        ksp.setOperators(stand_in, stand_in)       # the KSP's references to P go with it
        prob.P.destroy()
        prob.P = stand_in
        self._p_dropped = True

    def _snes(self, same_rows):
        """The run's one SNES (reset when the rows change: a new SNES per step leaked about
        0.25 MB per solve inside hypre's set-up/destroy, measured; none with jacobi), and the
        null space when no row is held."""
        if not self.problem.n_dirichlet:
            self.problem.nullspace = PETSc.NullSpace().create(constant=True, comm=self.comm)
        if self.snes is None:
            self.snes = PETSc.SNES().create(comm=self.comm)
            self.snes.setOptionsPrefix(PREFIX)
        elif not (same_rows and self._reuse_pc):
            # new rows, or a fresh AMG set-up: the SNES lets go of the old P and its PC of the
            # hierarchy before the new P is built (a PC reset alone left P held by the SNES:
            # two P's at the 3D peak, 120 MB at 1e5, measured)
            self.snes.reset()
            if self._p_dropped:
                petsc_c.snes_set_lag_preconditioner(self.snes, 1)     # PETSc's default again
            self._p_dropped = False
        return self.snes

    def _operator(self):
        """The Jacobian operator the SNES gets (None: PETSc's finite-difference action)."""
        prob = self.problem
        if not self.shapes.exact_jacobian:
            # other shape functions: the operator is PETSc's finite-difference action of the
            # residual (-pressure_snes_mf_operator, set by the model); a matrix of our own
            # passed here would replace it from the second solve of a kept SNES on
            return None
        if self.jacobian == "matrix_free":
            Jmat = PETSc.Mat().createPython(prob.sizes, prob.mf_ctx, comm=self.comm)
            Jmat.setUp()
            if not prob.n_dirichlet:
                Jmat.setNullSpace(prob.nullspace)
            return Jmat
        return prob.C

    def _gauge_and_record(self, snes, phat, V0):
        """(p (Pa), V) at the solution with the gauge fixed, and self.last (the solve's effort
        and volume errors)."""
        comm, prob = self.comm, self.problem
        V = prob.volumes(phat).copy()   # p_full, logZ_full at the solution (usually cached)
        if not prob.n_dirichlet:
            # gauge: sum_i w_i p_i = p_background. p -> p + C leaves every phi and V as
            # they are and adds C / (rho c^2) to log Z, ghost rows included
            w = V0 / allsum(comm, V0)
            shift = self.pb / prob.scale_p - allsum(comm, w * phat)
            phat += shift
            prob.p_full[:prob.n] = phat * prob.scale_p     # bitwise the returned pressures,
            prob.halo.update(prob.p_full)                  # and the ghosts their owners' (every rank)
            prob.logZ_full += shift * prob.scale_p / (prob.rho * self.c ** 2)
            prob._fields_at, prob._V = phat.copy(), V
        err = np.abs(V - V0) / V0
        if prob.s is not None:
            err = np.where(prob.s > 0, 0.0, err)    # blended rows trade V - V0 for p by design
        reason = snes.getConvergedReason()
        self.last = {"newton_its": snes.getIterationNumber(), "ksp_its": snes.getLinearSolveIterations(),
                     "reason": _REASONS.get(reason, reason), "fnorm": snes.getFunctionNorm(),
                     "history": [float(v) for v in snes.getConvergenceHistory()[0]],
                     # a NaN anywhere is the largest error (MPI's MAX would drop it, and a
                     # NaN compares false with the limit)
                     "max_volume_error": float(comm.allreduce(
                         np.inf if np.isnan(err).any() else (err.max() if len(err) else 0.0), op=_max())),
                     "rms_volume_error": float(np.sqrt(allsum(comm, err ** 2) / prob.N)),
                     "step_volume_change": self._step_change}
        return phat * prob.scale_p, V
