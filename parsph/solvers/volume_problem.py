"""The volume problem of one closure solve: residual, Jacobian pieces and preconditioning
matrix of V_i(p) = V0_i for the shape functions of a strategy (parsph.solvers.shapes), with
the free-surface blend; no solver logic (parsph.solvers.pressure builds one per solve from
immutable inputs and drives it with a PETSc SNES).

Unknowns and residual are made dimensionless with scalars (so the Jacobian stays
symmetric): phat = p / (rho0 c^2), F_i = (V_i(p) - V0_i) / Vbar, Vbar the mean target
volume. The Jacobian is the weighted graph Laplacian of docs/theory.md,

    dF/dphat = (rho0 / Vbar) [diag(C 1) - C],   C = Q^T Q,
    Q_ji = sqrt(m_j / rho_j^2) phi_i(r_j)  (rows: evaluation points j, columns: nodes i),

assembled from the pair list without off-process entries (one row per owned point);
PETSc's MatTransposeMatMult forms C across ranks.
"""
from dataclasses import dataclass

import numpy as np
from petsc4py import PETSc

from parsph.core import closure_sums
from parsph.core.c0 import group_sum
from parsph.core.extrapolation import extrapolate
from parsph.core.neighbours import row_order
from parsph.solvers.matrix_free import PairMatrix, RowCoupling, _MatrixFreeJacobian  # noqa: F401 (re-exported)
from parsph.parallel import allsum
from parsph.profiling import phase


@dataclass(frozen=True)
class ProblemSettings:
    """What a solve's problem reads of its closure: c (m/s), rho0, the Jacobian mode and
    preconditioning matrix, the relative diagonal shift and drop tolerance of P, and
    whether P (and its AMG set-up) is rebuilt at every Newton iteration."""
    c: float
    rho0: float
    jacobian: str
    pc_matrix: str
    pc_shift: float
    pc_drop: float
    newton_rebuild: bool


class VolumeProblem:
    """The residual and Jacobian of the closure on one solve's pairs, built from the solve's
    inputs (which it does not change) and dropped when the solve ends; its PETSc matrices
    are handed to the solver (petsc_objects) to be destroyed at the next set-up, P to be kept
    while its AMG set-up is reused.

    settings: ProblemSettings; shapes: a parsph.solvers.shapes strategy; pairs, pk: the pair
    list and the kernel on it; mass, rho: (n_total,); halo; V0: (n_owned,) targets; surface:
    None or (n_owned,) weights of p = 0; gidx: (n_total,) global row numbers; P: the
    preconditioning matrix kept from the last solve (reuse) or None; reuse_pc: P and its
    set-up serve this solve unchanged; coupling: None or a RowCoupling of the surface rows."""

    def __init__(self, comm, settings, shapes, pairs, pk, mass, rho, halo, V0, surface, gidx, P, reuse_pc,
                 coupling=None):
        self.comm, self.settings, self.shapes = comm, settings, shapes
        self.c, self.rho0 = settings.c, settings.rho0
        self.jacobian, self.pc_matrix = settings.jacobian, settings.pc_matrix
        self.pc_shift, self.pc_drop = settings.pc_shift, settings.pc_drop
        self.pc_newton_rebuild = settings.newton_rebuild
        self.P, self._reuse_pc = P, reuse_pc
        self.Q = self.R = self.RR = self.C = self.nullspace = self.mf_ctx = None
        n, N = pairs.n_owned, int(comm.allreduce(pairs.n_owned))
        self.pairs, self.pk, self.mass, self.rho, self.halo, self.V0 = pairs, pk, mass, rho, halo, V0
        self._fields_at = self._V = self._built_at = None
        self.n, self.N = n, N
        self.Vbar = allsum(comm, V0) / N
        self.scale_p = self.rho0 * self.c ** 2
        self._gidx = gidx
        self.order = self.cols = None             # the CSR order, formed when a PETSc matrix is filled
        self.indptr = pairs.start.astype(PETSc.IntType)
        self.sqrt_s = np.sqrt(self.rho0 / self.Vbar * mass[:n] / rho[:n] ** 2)
        self.p_full = np.zeros(pairs.n_total)
        self.logZ_full = np.zeros(pairs.n_total)
        self.sizes = ((n, N), (n, N))
        self._pc_frozen = False
        self._pc_keep = None
        # m/rho^2 weights with ghost rows, for the pairs preconditioner (fixed within a step)
        self.s_full = np.zeros(pairs.n_total)
        self.s_full[:n] = self.sqrt_s ** 2
        halo.update(self.s_full)
        self.n_dirichlet, self.s = 0, None      # no collective when no surface is passed
        if surface is not None:
            sw = np.asarray(surface[:n], float)
            self.n_dirichlet = int(comm.allreduce(int((sw > 0).sum())))
            self.s = sw if self.n_dirichlet else None
        self.coupling = coupling if self.s is not None else None
        self._ex = self._active = None     # coupled rows: g (n_owned,) and where it is not clipped
        self.coupled_rows = (group_sum(pairs, coupling.weights) > 0
                             if self.coupling is not None else None)
        self._coupling_csr = None          # (pairs, indptr, cols) of E's nonzeros, formed once per solve

    def petsc_objects(self):
        """The PETSc objects of this solve but P (and the matrix-free context), which the
        solver destroys at the next set-up (the SNES may hold them until then)."""
        return [self.Q, self.R, self.RR, self.C, self.nullspace], self.mf_ctx

    def forget_pairs(self):
        """Let the matrix-free context go of the solve's pair data (at the solve's end)."""
        if self.mf_ctx is not None:
            self.mf_ctx.forget()

    def _csr(self):
        """(order, cols): the permutation of the pairs into PETSc's CSR rows (row a: owned
        point, columns: nodes b with sorted global numbers) and those columns, int32 per
        pair each. Kept for the solve only when a PETSc Q is assembled every Newton
        iteration; the pairs preconditioner forms them when it is filled and frees them."""
        if self.order is None:
            cols = self._gidx[self.pairs.b]
            order = row_order(self.pairs, cols)
            cols = cols[order]
            self.order, self.cols = order, cols
        return self.order, self.cols

    def _petsc_q(self):
        """True when Q is needed as a PETSc matrix (C = Q^T Q: assembled J or full PC)."""
        return self.jacobian == "assembled" or self.pc_matrix == "full"

    def _same(self, x, at):
        """True on every rank if x equals `at` on every rank (collective): the caches below
        are used or not together, as what they skip holds halo updates."""
        same = at is not None and len(at) == len(x) and np.array_equal(x, at)
        return bool(self.comm.allreduce(int(same), op=_min()))

    def fields(self, phat):
        """log Z (owned + ghost) and p (owned + ghost) for the dimensionless unknowns; the
        previous ones are kept when phat has not changed (the SNES evaluates the residual
        at the warm start, where the matrices were just built)."""
        if self._same(phat, self._fields_at):
            return
        pairs, n = self.pairs, self.n
        self.p_full[:n] = phat * self.scale_p
        self.halo.update(self.p_full)
        self.logZ_full[:n] = self.shapes.log_partition(pairs, self.pk, self.p_full, self.rho, self.c, self.halo)
        self.halo.update(self.logZ_full)
        self._fields_at, self._V = np.array(phat, copy=True), None
        if self.coupling is not None:
            cp = self.coupling
            ex = extrapolate(pairs, cp.weights, cp.offset * self.scale_p, self.p_full, clip=False) / self.scale_p
            self._active = (ex > 0.0) if cp.clip else np.ones(n, bool)
            self._ex = np.where(self._active, ex, 0.0)

    def volumes(self, phat):
        """V (owned, (n,)) at the dimensionless pressures phat (cached per phat)."""
        self.fields(phat)
        if self._V is None:
            self._V = self.shapes.volumes(self.pairs, self.pk, self.p_full, self.rho, self.logZ_full, self.mass,
                                          self.c)
        return self._V

    # -- SNES callbacks ----------------------------------------------------------------
    def residual(self, snes, X, F):
        x = X.getArray(readonly=True)
        V = self.volumes(x)
        r = (V - self.V0) / self.Vbar
        if self.s is not None:
            r = (1.0 - self.s) * r + self.s * (x if self._ex is None else x - self._ex)
        F.setArray(r)

    def q_values(self):
        """(phi_a(r_b) or None, Q's values), and phi_a(r_a) kept for the pairs matrix."""
        phi_at, qvals, self._selfphi = self.shapes.q_values(self.pairs, self.pk, self.p_full, self.rho,
                                                            self.logZ_full, self.c, self.sqrt_s)
        return phi_at, qvals

    def self_shape(self):
        """phi_a(r_a) for a pairs matrix formed before Q (the C0 shortcut); returns phi_a(r_b)
        where the strategy needs it for that (numpy), else None."""
        selfphi = self.shapes.self_shape(self.pairs, self.pk, self.p_full, self.rho, self.logZ_full, self.c)
        if selfphi is not None:
            self._selfphi = selfphi
            return None
        return self.q_values()[0]

    def assemble_Q(self, qvals):
        """The PETSc Q (qvals: (P,) in pair order)."""
        order, cols = self._csr()
        vals = qvals[order]
        if self.Q is None:
            self.Q = PETSc.Mat().createAIJ(self.sizes, csr=(self.indptr, cols, vals), comm=self.comm)
        else:
            self.Q.setValuesCSR(self.indptr, cols, vals)
        self.Q.assemble()

    def _assemble_R(self, vals):
        """R (d rows per owned point, CSR: each point's row pattern of Q repeated d times)."""
        d = self.pairs.rab.shape[1]
        cols = self._csr()[1]     # kept for the solve with R (as with a PETSc Q)
        if self.R is None:
            n, start = self.n, self.pairs.start
            counts = np.diff(start)
            self.R_indptr = np.concatenate([[0], np.cumsum(np.repeat(counts, d))]).astype(PETSc.IntType)
            row = np.repeat(np.arange(n), counts)
            q = np.arange(len(cols))
            self.R_pos = np.stack([d * start[row] + k * counts[row] + (q - start[row]) for k in range(d)], axis=1)
            self.R_cols = np.empty(d * len(cols), dtype=PETSc.IntType)
            self.R_cols[self.R_pos.ravel()] = np.repeat(cols, d)
        flat = np.empty(d * len(cols))
        flat[self.R_pos.ravel()] = vals.ravel()
        if self.R is None:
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
            if self.RR is None:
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

    def _blend(self, M, subset=True):
        """M <- (1 - s) M + diag(s), rows blended towards p = 0 on the surface; coupled rows
        then - diag(s active) E (subset: E's pattern lies in M's)."""
        left = M.createVecLeft()
        left.array[:] = 1.0 - self.s
        M.diagonalScale(L=left)
        left.array[:] = self.s
        M.setDiagonal(left, addv=PETSc.InsertMode.ADD_VALUES)
        left.destroy()
        if self.coupling is not None:
            E = self._coupling_matrix()
            M.axpy(-1.0, E, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN if subset
                   else PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
            E.destroy()

    def _coupling_matrix(self):
        """diag(s active) E as a PETSc matrix (rows: owned points; the pattern of E's nonzero
        pairs, formed once per solve: the clip only changes values)."""
        pairs = self.pairs
        if self._coupling_csr is None:
            k = np.flatnonzero(self.coupling.weights != 0.0)
            cols = self._gidx[pairs.b[k]]
            order = np.lexsort((cols, pairs.a[k]))
            k, cols = k[order], cols[order].astype(PETSc.IntType)
            indptr = np.concatenate([[0], np.cumsum(np.bincount(pairs.a[k], minlength=self.n))]).astype(PETSc.IntType)
            self._coupling_csr = (k, indptr, cols)
        k, indptr, cols = self._coupling_csr
        vals = (self.s * self._active)[pairs.a[k]] * self.coupling.weights[k]
        return PETSc.Mat().createAIJ(self.sizes, csr=(indptr, cols, vals), comm=self.comm)

    def coupled_operator(self):
        """(PairMatrix of E, s active) for the matrix-free product, or (None, None)."""
        if self.coupling is None:
            return None, None
        return PairMatrix(self.pairs, self.coupling.weights, self.halo), self.s * self._active

    def _pairs_values(self, phi_at, order=None):
        """Graph Laplacian on the pair stencil (reach of one support): the j = i and j = k
        terms of C_ik, w_ab = s_b phi_a(r_b) phi_b(r_b) + s_a phi_a(r_a) phi_b(r_a); in pair
        order, or permuted by `order` (the compiled loop then writes them so: one (P,) less)."""
        pairs, n, s_full = self.pairs, self.n, self.s_full
        selfphi = np.zeros(pairs.n_total)
        selfphi[:n] = self._selfphi
        self.halo.update(selfphi)
        return self.shapes.laplacian(pairs, self.pk, self.p_full, self.rho, self.logZ_full, self.c, s_full,
                                     selfphi, self.pc_shift, phi_at, order)

    def _strong(self, vals):
        """(P,) bool: the pairs the pairs preconditioner keeps, w_ab >= drop sqrt(D_a D_b)
        (D the rows' sums, so the test is symmetric and P stays symmetric); the diagonal
        keeps the dropped weights, so the rows still sum to the shift (the constant stays
        P's near-null mode). 1 / (pairs per row) is the mean w_ab / D_a."""
        pairs, n = self.pairs, self.n
        D = np.zeros(pairs.n_total)
        D[:n] = vals[pairs.self_index] / (1.0 + self.pc_shift)
        self.halo.update(D)
        return closure_sums.strong_pairs(pairs, vals, D, self.pc_drop)

    def preconditioning_matrix(self, J, phi_at):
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
            order, cols = self._csr()
            indptr = self.indptr
            if self.pc_drop > 0:
                vals = self._pairs_values(phi_at)
                if self._pc_keep is None:     # fixed for the solve: P keeps its pattern
                    self._pc_keep = self._strong(vals)
                keep = self._pc_keep[order]
                order, cols = order[keep], cols[keep]
                counts = np.bincount(self.pairs.a[order], minlength=self.n)
                indptr = np.concatenate([[0], np.cumsum(counts)]).astype(PETSc.IntType)
                vals = vals[order]
            else:
                vals = self._pairs_values(phi_at, order)
            del order
            self.order = None if not (self._petsc_q() or self._with_R()) else self.order
            if self.P is None:
                self.P = PETSc.Mat().createAIJ(self.sizes, csr=(indptr, cols, vals), comm=self.comm)
            else:
                self.P.setValuesCSR(indptr, cols, vals)
            self.P.assemble()
            del cols, vals
            if not (self._petsc_q() or self._with_R()):
                self.order = self.cols = None    # formed again for the next Newton iteration's P
            if self.s is not None:
                self._blend(self.P, subset=self.pc_drop <= 0)

    def matrices(self):
        """Rebuild Q, the assembled Jacobian (if used) and the preconditioning matrix at the
        current fields (PETSc event parsph:jacobian). The preconditioning matrix has its
        diagonal raised by the relative shift -pressure_pc_shift, so that AMG sees a
        definite matrix: on the singular Laplacian, coarse solves amplify the constant mode
        and CG then breaks down."""
        with phase("jacobian"):
            self._matrices_now()

    def _with_R(self):
        return self.shapes.has_r

    def _matrices_now(self):
        if self.mf_ctx is not None:
            self.mf_ctx.forget()      # the previous iterate's pair values go before the new ones come
        phi_at, qvals = self.q_values()
        J = None
        if self._with_R():
            self._assemble_R(self.shapes.r_values(self.pairs, phi_at, self.sqrt_s, self._csr()[0]))
        rebuild_pc = not (self._reuse_pc or self._pc_frozen)
        # the assembled J: the operator, or (matrix-free, full PC) only when P is rebuilt from it
        if self.jacobian == "assembled" or (self.pc_matrix == "full" and rebuild_pc):
            self.assemble_Q(qvals)
            J = self._full_matrix()
        if rebuild_pc:
            self.preconditioning_matrix(J if self.pc_matrix == "full" else None, phi_at)
            # -pressure_pc_newton_rebuild 0 (default): the AMG set-up of the warm start
            # serves the whole solve (one set-up per fresh solve, not one per Newton step)
            self._pc_frozen = not self.pc_newton_rebuild
        del phi_at
        if self.jacobian == "matrix_free":
            if self.mf_ctx is None:
                self.mf_ctx = _MatrixFreeJacobian(None, self.s)
            self.mf_ctx.R = self.R if self._with_R() else None
            self.mf_ctx.set_q(PairMatrix(self.pairs, qvals, self.halo))
            self.mf_ctx.E, self.mf_ctx.sE = self.coupled_operator()

    def jacobian_callback(self, snes, X, J, P):
        x = X.getArray(readonly=True)
        # Newton's first Jacobian is at the warm start, where solve() built the matrices
        if not self._same(x, self._built_at):
            self.fields(x)
            self.matrices()
        self._built_at = None
        if J.getType() == PETSc.Mat.Type.MFFD:
            J.assemble()
            if not self.n_dirichlet:
                J.setNullSpace(self.nullspace)



def _max():
    from mpi4py import MPI
    return MPI.MAX


def _min():
    from mpi4py import MPI
    return MPI.MIN
