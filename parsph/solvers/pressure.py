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
  matrix_free : J v = D v - Q^T (Q v), D = Q^T Q 1, as a python-type Mat (two sparse
                passes per product); the preconditioning matrix is chosen by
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

import numpy as np
from petsc4py import PETSc

from parsph.core import backend, c0
from parsph.core.neighbours import row_order
from parsph.errors import BlowUp, InputError
from parsph.profiling import phase
from parsph.parallel import allsum
from parsph.solvers.options import SolverOptions

PREFIX = "pressure_"

DEFAULTS = {
    "snes_type": "newtonls",
    "snes_linesearch_type": "basic",
    "snes_rtol": 1e-12,
    "snes_stol": 1e-14,
    "snes_max_it": 50,
    # ksp_type: cg, or gmres when free-surface rows make the Jacobian non-symmetric; set
    # in solve() before setFromOptions so that -pressure_ksp_type still wins
    "ksp_rtol": 1e-8,
    "ksp_max_it": 500,
    "pc_type": "hypre",
    "pc_hypre_type": "boomeramg",
    # the Jacobian is singular (constant null space): Gaussian elimination on the coarsest
    # level, hypre's default, then returns garbage and CG stops with an indefinite PC
    "pc_hypre_boomeramg_relax_type_coarse": "symmetric-SOR/Jacobi",
    # HMIS coarsening, ext+i interpolation and one level of aggressive coarsening: the
    # cheapest set-up and V-cycle measured, in 2D and 3D (docs/performance.md, "Knobs")
    "pc_hypre_boomeramg_coarsen_type": "HMIS",
    "pc_hypre_boomeramg_interp_type": "ext+i",
    "pc_hypre_boomeramg_agg_nl": 1,
}

# parsph's own settings under the prefix (read by the closure, never given to PETSc)
OWN = ("jacobian", "pc_matrix", "pc_setup_every", "volume_tol", "pc_shift", "c1_jacobian")


def closure_options(given=None):
    """The closure's SolverOptions: DEFAULTS, then `given` (the case's [closure] petsc), then
    the command line."""
    return SolverOptions(PREFIX, DEFAULTS, given, own=OWN)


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


def closure_choices(jacobian="matrix_free", pc_matrix="auto", options=None):
    """(jacobian, pc_matrix, pc_setup_every) after the closure's options (-pressure_jacobian,
    -pressure_pc_matrix, -pressure_pc_setup_every: the case's [closure] petsc, the command
    line winning) override the case's keys; InputError for a value not allowed."""
    options = options if options is not None else closure_options()
    jac = options.get("jacobian", jacobian)
    if jac not in ("assembled", "matrix_free"):
        raise InputError(f"-pressure_jacobian {jac}: allowed: assembled, matrix_free")
    pcm = options.get("pc_matrix", pc_matrix)
    if pcm == "auto":
        pcm = "full" if jac == "assembled" else "pairs"
    if pcm not in ("full", "pairs"):
        raise InputError(f"-pressure_pc_matrix {pcm}: allowed: full, pairs")
    every = options.get("pc_setup_every", "10")
    if not str(every).isdigit() or int(every) < 1:
        raise InputError(f"-pressure_pc_setup_every {every}: allowed: an integer >= 1 (solves between AMG set-ups)")
    return jac, pcm, int(every)


class ClosureError(BlowUp):
    """The pressure Newton solve failed (the SNES reason is the same on every rank)."""


class _MatrixFreeJacobian:
    """Python context of the matrix-free Jacobian: y = D x - Q^T (Q x) [- R^T (R x)], the
    last term for shape functions with multipliers (C1; R set by the Jacobian callback)."""

    def __init__(self, Q, surface=None):
        self.Q = Q
        self.R, self.wR = None, None
        self.s = surface          # None, or the (n_owned,) surface weights s_i
        self.D = Q.createVecRight()     # set by the Jacobian callback: D = Q^T Q 1
        self.w = Q.createVecLeft()
        self.tmp = Q.createVecRight()

    def mult(self, mat, x, y):
        self.Q.mult(x, self.w)
        self.Q.multTranspose(self.w, y)
        if self.R is not None:
            if self.wR is None:
                self.wR = self.R.createVecLeft()
            self.R.mult(x, self.wR)
            self.R.multTransposeAdd(self.wR, y, y)
        y.scale(-1.0)
        self.tmp.pointwiseMult(self.D, x)
        y.axpy(1.0, self.tmp)
        if self.s is not None:
            y.array[:] = y.array * (1.0 - self.s) + x.array * self.s


class PressureClosure:
    """Solves V(p) = V0 for the pressures of the owned particles.

    comm; c: sound speed (m/s); rho0: reference density; background_pressure: the gauge
    p_b (Pa); options: {name: value} defaults for the options database under `pressure_`
    (the case's [closure.petsc] table); the command line overrides them.
    """

    def __init__(self, comm, c, rho0, background_pressure=0.0, jacobian="matrix_free", pc_matrix="auto",
                 options=None, shapes=None):
        self.comm, self.c, self.rho0, self.pb = comm, float(c), float(rho0), float(background_pressure)
        # shapes: None for the C0 shape functions, or an object giving other ones (the C1
        # closure, parsph.models.c1): fields(closure), shape_at(closure), shape_of(closure)
        self.shapes = shapes
        self.options = closure_options(options)
        self.jacobian, self.pc_matrix, self.pc_setup_every = closure_choices(jacobian, pc_matrix, self.options)
        self.last = {}
        self.snes = None
        self._built_at = None     # the unknowns the matrices were built at (warm start)
        self._fields_at = self._V = None    # the unknowns p_full, logZ_full (and V) are at
        self._rows = None                            # (halo, no surface rows) of the last solve
        self._solves_on_rows = 0                     # solves since the last fresh AMG set-up
        self._last_step = None                       # the step of the last solve
        self._reuse_pc = False                       # this solve keeps the previous AMG set-up
        self._gidx = None                            # (halo, global numbers of its rows)
        self.pc_retries = 0                          # solves redone with a fresh AMG set-up
        _LIVE.append(self)

    def next_solve_fresh(self, step):
        """True if the first solve of `step` sets its AMG preconditioner up afresh whatever
        the rows: the closure then carries nothing into it that a checkpoint lacks (its warm
        start is the particles' pressure), so a restart from the step before repeats the run
        bitwise."""
        return getattr(self, "P", None) is None or (step != self._last_step and (step - 1) % self.pc_setup_every == 0)

    def close(self):
        """Free the PETSc objects (SNES, matrices); the closure can still solve again."""
        self._reuse_pc = False
        self._release()
        if self.snes is not None:
            self.snes.destroy()
            self.snes = None

    # -- per-step set-up ---------------------------------------------------------------
    def _release(self):
        """Destroy the previous step's PETSc objects explicitly: dropping the Python
        references alone leaked about 1 MB per solve at N = 1,024 (measured)."""
        for name in ("Q", "R", "RR", "C", "nullspace") + (() if self._reuse_pc else ("P",)):
            obj = getattr(self, name, None)
            if obj is not None:
                obj.destroy()
            setattr(self, name, None)
        ctx = getattr(self, "mf_ctx", None)
        if ctx is not None:
            for v in (ctx.D, ctx.w, ctx.tmp, ctx.wR):
                if v is not None:
                    v.destroy()
        self.mf_ctx = None

    def _setup(self, pairs, pk, mass, rho, halo, V0, surface=None):
        self._release()
        comm = self.comm
        n, N = pairs.n_owned, int(comm.allreduce(pairs.n_owned))
        self.pairs, self.pk, self.mass, self.rho, self.halo, self.V0 = pairs, pk, mass, rho, halo, V0
        self.R = None
        self._fields_at = self._V = self._built_at = None
        self.n, self.N = n, N
        self.Vbar = allsum(comm, V0) / N
        self.scale_p = self.rho0 * self.c ** 2
        if self._gidx is None or self._gidx[0] is not halo:
            # global row numbers, owned and ghost: fixed while the halo is (every rank
            # rebuilds its halo at the same step, so the branch is the same everywhere)
            rstart = comm.exscan(n) or 0
            gidx = np.zeros(pairs.n_total, dtype=np.int64)
            gidx[:n] = rstart + np.arange(n)
            self._gidx = (halo, halo.update(gidx))
        # CSR of Q (row a: owned point, columns: nodes b) with sorted global columns
        cols = self._gidx[1][pairs.b]
        order = row_order(pairs, cols)
        self.order = order
        self.indptr = pairs.start.astype(PETSc.IntType)
        self.cols = cols[order].astype(PETSc.IntType)
        self.sqrt_s = np.sqrt(self.rho0 / self.Vbar * mass[:n] / rho[:n] ** 2)
        self.p_full = np.zeros(pairs.n_total)
        self.logZ_full = np.zeros(pairs.n_total)
        self.sizes = ((n, N), (n, N))
        self.pc_shift = self.options.get("pc_shift", 1e-8, float)
        # m/rho^2 weights with ghost rows, for the pairs preconditioner (fixed within a step)
        self.s_full = np.zeros(pairs.n_total)
        self.s_full[:n] = self.sqrt_s ** 2
        halo.update(self.s_full)
        self.n_dirichlet, self.s = 0, None      # no collective when no surface is passed
        if surface is not None:
            sw = np.asarray(surface[:n], float)
            self.n_dirichlet = int(comm.allreduce(int((sw > 0).sum())))
            self.s = sw if self.n_dirichlet else None

    def _same(self, x, at):
        """True on every rank if x equals `at` on every rank (collective): the caches below
        are used or not together, as what they skip holds halo updates."""
        same = at is not None and len(at) == len(x) and np.array_equal(x, at)
        return bool(self.comm.allreduce(int(same), op=_min()))

    def _fields(self, phat):
        """log Z (owned + ghost) and p (owned + ghost) for the dimensionless unknowns; the
        previous ones are kept when phat has not changed (the SNES evaluates the residual
        at the warm start, where the matrices were just built)."""
        if self._same(phat, self._fields_at):
            return
        pairs, n = self.pairs, self.n
        self.p_full[:n] = phat * self.scale_p
        self.halo.update(self.p_full)
        if self.shapes is not None:
            self.shapes.fields(self)           # log Z (and its own state) with ghost rows
        else:
            self.logZ_full[:n] = c0.log_partition(pairs, self.pk, self.p_full, self.rho, self.c)
            self.halo.update(self.logZ_full)
        self._fields_at, self._V = np.array(phat, copy=True), None

    def volumes(self, phat):
        """V (owned, (n,)) at the dimensionless pressures phat (cached per phat)."""
        self._fields(phat)
        if self._V is None and self.shapes is not None:
            self._V = c0.volumes(self.pairs, self.shapes.shape_of(self), self.mass, self.rho)
        elif self._V is None:
            self._V = c0.volumes_at(self.pairs, self.pk, self.p_full, self.rho, self.logZ_full, self.mass, self.c)
        return self._V

    # -- SNES callbacks ----------------------------------------------------------------
    def _residual(self, snes, X, F):
        x = X.getArray(readonly=True)
        V = self.volumes(x)
        r = (V - self.V0) / self.Vbar
        if self.s is not None:
            r = (1.0 - self.s) * r + self.s * x
        F.setArray(r)

    def _q_values(self):
        pairs = self.pairs
        if self.shapes is not None:
            phi_at = self.shapes.shape_at(self)
        else:
            phi_at = c0.shape_at(pairs, self.pk, self.p_full, self.rho, self.logZ_full, self.c)
        return phi_at, (self.sqrt_s[pairs.a] * phi_at)[self.order]

    def _assemble_Q(self, vals):
        if self.Q is None:
            self.Q = PETSc.Mat().createAIJ(self.sizes, csr=(self.indptr, self.cols, vals), comm=self.comm)
        else:
            self.Q.setValuesCSR(self.indptr, self.cols, vals)
        self.Q.assemble()

    def _assemble_R(self, vals):
        """R (d rows per owned point, CSR: each point's row pattern of Q repeated d times)."""
        d = self.pairs.rab.shape[1]
        if getattr(self, "R", None) is None:
            n, start = self.n, self.pairs.start
            counts = np.diff(start)
            self.R_indptr = np.concatenate([[0], np.cumsum(np.repeat(counts, d))]).astype(PETSc.IntType)
            row = np.repeat(np.arange(n), counts)
            q = np.arange(len(self.cols))
            self.R_pos = np.stack([d * start[row] + k * counts[row] + (q - start[row]) for k in range(d)], axis=1)
            self.R_cols = np.empty(d * len(self.cols), dtype=PETSc.IntType)
            self.R_cols[self.R_pos.ravel()] = np.repeat(self.cols, d)
        flat = np.empty(d * len(self.cols))
        flat[self.R_pos.ravel()] = vals.ravel()
        if getattr(self, "R", None) is None:
            sizes = ((d * self.n, d * self.N), self.sizes[1])
            self.R = PETSc.Mat().createAIJ(sizes, csr=(self.R_indptr, self.R_cols, flat), comm=self.comm)
        else:
            self.R.setValuesCSR(self.R_indptr, self.R_cols, flat)
        self.R.assemble()

    def _full_matrix(self):
        """J = diag(C 1) - C with C = Q^T Q (the symbolic product is reused), plus R^T R
        when the C1 shapes give R (its rows sum to zero: D is unchanged)."""
        if self.C is None:
            self.C = self.Q.transposeMatMult(self.Q)
        else:
            self.Q.transposeMatMult(self.Q, result=self.C)
        if self._with_R():
            # R's row pattern per point is Q's repeated d times: R^T R's pattern lies in Q^T Q's
            if getattr(self, "RR", None) is None:
                self.RR = self.R.transposeMatMult(self.R)
            else:
                self.R.transposeMatMult(self.R, result=self.RR)
            self.C.axpy(1.0, self.RR, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)
        ones = self.C.createVecRight()
        ones.set(1.0)
        rowsum = self.C.createVecLeft()
        self.C.mult(ones, rowsum)
        self.C.scale(-1.0)
        self.C.setDiagonal(rowsum, addv=PETSc.InsertMode.ADD_VALUES)
        ones.destroy()
        rowsum.destroy()
        if self.s is not None:
            self._blend(self.C)
        else:
            self.C.setNullSpace(self.nullspace)
        return self.C

    def _blend(self, M):
        """M <- (1 - s) M + diag(s), rows blended towards p = 0 on the surface."""
        left = M.createVecLeft()
        left.array[:] = 1.0 - self.s
        M.diagonalScale(L=left)
        left.array[:] = self.s
        M.setDiagonal(left, addv=PETSc.InsertMode.ADD_VALUES)
        left.destroy()

    def _pairs_values(self, phi_at):
        """Graph Laplacian on the pair stencil (reach of one support): the j = i and j = k
        terms of C_ik, w_ab = s_b phi_a(r_b) phi_b(r_b) + s_a phi_a(r_a) phi_b(r_a)."""
        pairs, n, s_full = self.pairs, self.n, self.s_full
        selfphi = np.zeros(pairs.n_total)
        selfphi[:n] = phi_at[pairs.self_index]
        self.halo.update(selfphi)
        jit = backend.compiled() if self.shapes is None else None
        if jit is not None:
            return jit.laplacian_pairs(pairs.start, pairs.b, pairs.self_index, self.pk.logW, self.p_full, self.rho,
                                       self.logZ_full, s_full, selfphi, self.c ** 2, self.pc_shift)[self.order]
        phi_of = (self.shapes.shape_of(self) if self.shapes is not None else
                  c0.shape_of(pairs, self.pk, self.p_full, self.rho, self.logZ_full, self.c))
        a, b = pairs.a, pairs.b
        w = s_full[b] * phi_of * selfphi[b] + s_full[a] * selfphi[a] * phi_at
        w[pairs.self_index] = 0.0
        vals = -w
        vals[pairs.self_index] = c0.group_sum(pairs, w) * (1.0 + self.pc_shift)
        return vals[self.order]

    def _preconditioning_matrix(self, J, phi_at):
        """P: the assembled Jacobian J with its diagonal shifted, or (J None) the
        pair-stencil Laplacian; blended on surface rows."""
        if J is not None:
            if self.P is None:
                self.P = J.duplicate(copy=True)
            else:
                J.copy(self.P, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
            d = J.getDiagonal()
            d.scale(self.pc_shift)
            self.P.setDiagonal(d, addv=PETSc.InsertMode.ADD_VALUES)
        else:
            vals = self._pairs_values(phi_at)
            if self.P is None:
                self.P = PETSc.Mat().createAIJ(self.sizes, csr=(self.indptr, self.cols, vals), comm=self.comm)
            else:
                self.P.setValuesCSR(self.indptr, self.cols, vals)
            self.P.assemble()
            if self.s is not None:
                self._blend(self.P)

    def _matrices(self):
        """Rebuild Q, the assembled Jacobian (if used) and the preconditioning matrix at the
        current fields (PETSc event parsph:jacobian). The preconditioning matrix has its
        diagonal raised by the relative shift -pressure_pc_shift, so that AMG sees a
        definite matrix: on the singular Laplacian, coarse solves amplify the constant mode
        and CG then breaks down."""
        with phase("jacobian"):
            self._matrices_now()

    def _with_R(self):
        return self.shapes is not None and self.shapes.exact_jacobian

    def _matrices_now(self):
        phi_at, qvals = self._q_values()
        self._assemble_Q(qvals)
        if self._with_R():
            self._assemble_R(self.shapes.r_values(self, phi_at))
        if self.jacobian == "assembled" or self.pc_matrix == "full":
            J = self._full_matrix()
        if not self._reuse_pc:
            self._preconditioning_matrix(J if self.pc_matrix == "full" else None, phi_at)
        if self.jacobian == "matrix_free":
            if self.mf_ctx is None:
                self.mf_ctx = _MatrixFreeJacobian(self.Q, self.s)
            if self._with_R():
                self.mf_ctx.R = self.R
            ones = self.Q.createVecRight()
            ones.set(1.0)
            w = self.Q.createVecLeft()
            self.Q.mult(ones, w)
            self.Q.multTranspose(w, self.mf_ctx.D)
            ones.destroy()
            w.destroy()

    def _jacobian(self, snes, X, J, P):
        x = X.getArray(readonly=True)
        # Newton's first Jacobian is at the warm start, where solve() built the matrices
        if not self._same(x, self._built_at):
            self._fields(x)
            self._matrices()
        self._built_at = None
        if J.getType() == PETSc.Mat.Type.MFFD:
            J.assemble()
            if not self.n_dirichlet:
                J.setNullSpace(self.nullspace)

    # -- the solve -----------------------------------------------------------------------
    def solve(self, pairs, pk, mass, rho, halo, V0, p_guess, step=0, surface=None):
        """Solve for the owned pressures (Pa), (n_owned,), from the warm start p_guess;
        surface: optional (n_owned,) weights s_i in [0, 1] of the p = 0 condition.

        While `halo` is the one of the previous solve, the rows are the same particles in
        the same order (no migration in between: a Verlet skin), so the SNES is kept and
        its AMG set-up is reused: it is redone on the first solve after the rows change
        and on the first solve of steps 1, 1 + k, 1 + 2k, ... (k = -pressure_pc_setup_every,
        default 10; 1: every step). The schedule depends only on the step numbers and the
        neighbour rebuilds, so a restart repeats it. A solve
        that fails with a reused set-up is redone once with a fresh one (pc_retries)."""
        try:
            return self._solve(pairs, pk, mass, rho, halo, V0, p_guess, step, surface)
        except ClosureError:
            if not self._reuse_pc:
                raise
            # the kept AMG set-up may have gone stale (e.g. dry walls switching rows): the
            # same solve once more with a fresh set-up before giving up (collective: the
            # SNES reason is the same on every rank)
            self.pc_retries += 1
            return self._solve(pairs, pk, mass, rho, halo, V0, p_guess, step, surface, fresh_pc=True)

    def _solve(self, pairs, pk, mass, rho, halo, V0, p_guess, step, surface, fresh_pc=False):
        rows = (halo, surface is None)      # the row layout, and whether rows are blended
        same_rows = self._rows is not None and rows[0] is self._rows[0] and rows[1] == self._rows[1]
        # a fresh set-up when the rows change and on the first solve of steps 1, 1 + k, 1 + 2k,
        # ... (k = pc_setup_every): a schedule fixed by the step numbers and the rebuilds, so
        # a checkpoint written at a multiple of k carries everything (next_solve_fresh)
        fresh = (fresh_pc or not same_rows or self.P is None
                 or (step != self._last_step and (step - 1) % self.pc_setup_every == 0))
        solves = 0 if fresh else self._solves_on_rows + 1
        self._last_step = step
        # an unchanged preconditioning matrix (same object, same state) makes PCSetUp keep
        # the AMG hierarchy: the matrix is then neither rebuilt nor touched in this solve
        self._reuse_pc = not fresh
        self._setup(pairs, pk, mass, rho, halo, V0, surface)
        comm = self.comm
        if not self.n_dirichlet:
            self.nullspace = PETSc.NullSpace().create(constant=True, comm=comm)
        # one SNES for the run, reset when the rows change: a new SNES per step leaked about
        # 0.25 MB per solve inside hypre's set-up/destroy (measured; none with jacobi)
        if self.snes is None:
            self.snes = PETSc.SNES().create(comm=comm)
            self.snes.setOptionsPrefix(PREFIX)
        elif not same_rows:
            self.snes.reset()
        self._solves_on_rows = solves
        self._rows = rows
        snes = self.snes
        x = PETSc.Vec().createMPI(self.sizes[0], comm=comm)
        f = x.duplicate()
        snes.setFunction(self._residual, f)
        # matrices exist before SNES set-up: build them at the warm start
        guess = np.asarray(p_guess[:self.n], dtype=float) / self.scale_p
        if self.s is not None:
            guess = np.where(self.s >= 1.0, 0.0, guess)
        x.setArray(guess)
        self._fields(x.getArray(readonly=True))
        self._matrices()
        self._built_at = x.getArray(readonly=True).copy()
        if self.shapes is not None and not self.shapes.exact_jacobian:
            # other shape functions: the operator is PETSc's finite-difference action of the
            # residual (-pressure_snes_mf_operator, set by the model); a matrix of our own
            # passed here would replace it from the second solve of a kept SNES on
            Jmat = None
        elif self.jacobian == "matrix_free":
            Jmat = PETSc.Mat().createPython(self.sizes, self.mf_ctx, comm=comm)
            Jmat.setUp()
            if not self.n_dirichlet:
                Jmat.setNullSpace(self.nullspace)
        else:
            Jmat = self.C
        Pmat = self.P
        snes.setJacobian(self._jacobian, Jmat, Pmat)
        # absolute tolerance: RMS relative volume error 1e-10 unless the user set one; the
        # linear solves need not go below a hundredth of it (asking for more, near a warm
        # start, drives CG into round-off, where it reports an indefinite operator)
        snes.getKSP().setType("gmres" if self.s is not None else "cg")   # blended rows: not symmetric
        # the solver's options are in the database while it reads them (set-up, and the
        # -*_view / monitor options a solve reads), and taken out again after
        with self.options.inserted() as opt:
            snes.setFromOptions()
            # -pressure_volume_tol: the RMS of (V - V0)/Vbar Newton stops at (parsph's option;
            # an explicit -pressure_snes_atol wins)
            atol = opt.get("snes_atol", opt.get("volume_tol", 1e-10, float) * np.sqrt(self.N), float)
            snes.setTolerances(atol=atol)
            if "ksp_atol" not in opt:
                snes.getKSP().setTolerances(atol=1e-2 * atol)
            snes.setConvergenceHistory(reset=True)
            snes.solve(None, x)
        history = [float(v) for v in snes.getConvergenceHistory()[0]]
        reason = snes.getConvergedReason()
        fnorm = snes.getFunctionNorm()
        its, lits = snes.getIterationNumber(), snes.getLinearSolveIterations()
        if reason <= 0:
            raise ClosureError(f"pressure closure failed at step {step}: SNES {_REASONS.get(reason, reason)} "
                               f"after {its} Newton iterations, |V - V0|/Vbar = {fnorm:.3e} (2-norm over "
                               f"{self.N} particles); try -pressure_snes_monitor -pressure_ksp_converged_reason")
        phat = x.getArray(readonly=True).copy()
        V = self.volumes(phat).copy()   # p_full, logZ_full at the solution (usually cached)
        if not self.n_dirichlet:
            # gauge: sum_i w_i p_i = p_background. p -> p + C leaves every phi and V as
            # they are and adds C / (rho c^2) to log Z, ghost rows included
            w = V0 / allsum(comm, V0)
            shift = self.pb / self.scale_p - allsum(comm, w * phat)
            phat += shift
            self.p_full += shift * self.scale_p
            self.logZ_full += shift * self.scale_p / (self.rho * self.c ** 2)
            self._fields_at, self._V = phat.copy(), V
        p = phat * self.scale_p
        self.V = V
        err = np.abs(V - V0) / V0
        if self.s is not None:
            err = np.where(self.s > 0, 0.0, err)    # blended rows trade V - V0 for p by design
        self.last = {"newton_its": its, "ksp_its": lits, "reason": _REASONS.get(reason, reason),
                     "fnorm": fnorm, "history": history, "max_volume_error": float(comm.allreduce(err.max() if len(err) else 0.0, op=_max())),
                     "rms_volume_error": float(np.sqrt(allsum(comm, err ** 2) / self.N))}
        for obj in (x, f):
            obj.destroy()
        if Jmat is not None and self.jacobian == "matrix_free":
            Jmat.destroy()
        return p, V


def _max():
    from mpi4py import MPI
    return MPI.MAX


def _min():
    from mpi4py import MPI
    return MPI.MIN
