"""The closure's matrix-free pieces: Q applied from the pair list (PairMatrix), the rows held
at a linear function of other unknowns (RowCoupling, the extrapolated walls'), and the Python
context of the matrix-free Jacobian that combines them (parsph.solvers.volume_problem builds
them per solve). Collective where they exchange halos; no PETSc matrix of Q."""
from dataclasses import dataclass

import numpy as np

from parsph.core import closure_sums


class PairMatrix:
    """Q applied from the pair list, without a PETSc matrix: Q_ab = values[k] for pair k =
    (a, b), rows the owned points a, columns the nodes b, owned or ghost (a ghost column is
    its owner's, reached through the halo both ways). values: (P,) in pair order, 8 bytes
    per pair, where an AIJ copy took ~12 and its column-sorted CSR order 8 more."""

    def __init__(self, pairs, values, halo):
        self.pairs, self.values, self.halo = pairs, values, halo

    def mult(self, x):
        """Q x: x (n_owned,) -> (n_owned,) (collective: one halo update)."""
        pairs = self.pairs
        xf = np.empty(pairs.n_total)
        xf[:pairs.n_owned] = x
        self.halo.update(xf)
        return closure_sums.pair_pass(pairs, self.values, xf)

    def rmult(self, w):
        """Q^T w: w (n_owned,) -> (n_owned,), ghost columns summed into their owners
        (collective: one reverse halo exchange)."""
        pairs = self.pairs
        yf = closure_sums.pair_pass_transpose(pairs, self.values, w)
        return self.halo.reverse_add(yf)[:pairs.n_owned]


@dataclass(frozen=True)
class RowCoupling:
    """Rows held at a linear function of other unknowns instead of p = 0: on a row with
    surface weight s_i the blended residual's s_i phat_i becomes s_i (phat_i - g_i), with

        g_i = sum_b E_ib phat_b + offset_i,   clipped at 0 if `clip`,

    E given per pair of the solve's pair list (rows: owned points a, columns: nodes b, zero
    where a row has no coupling) and dimensionless (phat = p / (rho0 c^2)). The extrapolated
    wall model's rows (parsph.models.extrapolated_walls)."""
    weights: np.ndarray         # (P,) E_ab in pair order
    offset: np.ndarray          # (n_owned,) dimensionless
    clip: bool


class _MatrixFreeJacobian:
    """Python context of the matrix-free Jacobian: y = D x - Q^T (Q x) [- R^T (R x)], Q a
    PairMatrix, the last term for shape functions with multipliers (C1; R, a PETSc matrix,
    set by the Jacobian callback); surface rows blended towards x, and coupled rows
    (RowCoupling) towards x - E x where their extrapolation is active."""

    def __init__(self, Q, surface=None):
        self.Q = Q
        self.R, self.wR, self.yR = None, None, None
        self.s = surface          # None, or the (n_owned,) surface weights s_i
        self.D = None             # (n_owned,) Q^T Q 1, set with Q (set_q)
        self.E, self.sE = None, None   # coupled rows: PairMatrix of E, and s * active (n_owned,)

    def set_q(self, Q):
        """Take the pair values of the current Newton iterate, and D = Q^T Q 1."""
        self.Q = Q
        self.D = Q.rmult(Q.mult(np.ones(Q.pairs.n_owned)))

    def forget(self):
        """Drop the solve's pair data (the context is kept for the next set-up's matrices)."""
        self.Q, self.D = None, None

    def free(self):
        """Destroy the R work vectors (not named destroy: petsc4py calls a context's
        destroy(mat) when the Mat goes)."""
        for v in (self.wR, self.yR):
            if v is not None:
                v.destroy()
        self.wR = self.yR = None

    def mult(self, mat, x, y):
        xa = x.getArray(readonly=True)
        out = self.D * xa - self.Q.rmult(self.Q.mult(xa))
        if self.R is not None:
            if self.wR is None:
                self.wR, self.yR = self.R.createVecLeft(), self.R.createVecRight()
            self.R.mult(x, self.wR)
            self.R.multTranspose(self.wR, self.yR)
            out -= self.yR.getArray(readonly=True)
        if self.s is not None:
            out = out * (1.0 - self.s) + xa * self.s
        if self.E is not None:
            out -= self.sE * self.E.mult(xa)
        y.setArray(out)
