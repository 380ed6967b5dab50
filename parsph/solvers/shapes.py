"""The shape functions a closure solves with, as strategies (parsph.solvers.volume_problem
calls these and nothing else about them): C0Shapes, the information-theoretic C0 ones, and
ShapeFunctions, the base another model's derive from (the C1 ones: parsph.models.c1.C1Shapes).

Every method takes what it reads as arguments (the pairs, the kernel on them, p and log Z with
ghost rows in Pa and 1, the densities, c); a strategy keeps only its own state.
"""
from parsph.core import c0, closure_sums


class ShapeFunctions:
    """Shape functions given by shape_at (phi_a(r_b) per pair, the row a's) and shape_of
    (phi_b(r_a), the column's) and log_partition. exact_jacobian: the closure's Jacobian is
    D - Q^T Q - R^T R with R = r_values (else the SNES applies finite differences of the
    residual); forms_p_first: the pairs preconditioner can be formed from the fields alone,
    before Q (the C0 shortcut that lets P go before Q's values exist)."""
    exact_jacobian = True
    forms_p_first = False

    def log_partition(self, pairs, pk, p_full, rho, c, halo):
        raise NotImplementedError

    def shape_at(self, pairs, pk, p_full, rho, logZ_full, c):
        raise NotImplementedError

    def shape_of(self, pairs, pk, p_full, rho, logZ_full, c):
        raise NotImplementedError

    def volumes(self, pairs, pk, p_full, rho, logZ_full, mass, c):
        """(n_owned,) V at the fields."""
        return c0.volumes(pairs, self.shape_of(pairs, pk, p_full, rho, logZ_full, c), mass, rho)

    def q_values(self, pairs, pk, p_full, rho, logZ_full, c, sqrt_s):
        """(phi_a(r_b) (P,) or None, Q's values (P,), phi_a(r_a) (n_owned,))."""
        phi_at = self.shape_at(pairs, pk, p_full, rho, logZ_full, c)
        return phi_at, sqrt_s[pairs.a] * phi_at, phi_at[pairs.self_index]

    def self_shape(self, pairs, pk, p_full, rho, logZ_full, c):
        """(n_owned,) phi_a(r_a) without the whole phi_a(r_b), or None."""
        return None

    def laplacian(self, pairs, pk, p_full, rho, logZ_full, c, s_full, selfphi, pc_shift, phi_at, order=None):
        """The pairs preconditioner's values (closure_sums.laplacian_values)."""
        phi_of = self.shape_of(pairs, pk, p_full, rho, logZ_full, c)
        return closure_sums.laplacian_values(pairs, phi_at, phi_of, s_full, selfphi, pc_shift, order)

    def r_values(self, pairs, phi_at, sqrt_s, order):
        """Values of R, (P, d) in the CSR order `order` (exact_jacobian only)."""
        raise NotImplementedError

    @property
    def has_r(self):
        """True if the Jacobian has the R^T R term of multipliers that follow p."""
        return False


class C0Shapes(ShapeFunctions):
    """The C0 shape functions phi_i(r_j) = m_i W_ij exp(p_i/(rho_i c^2)) / Z_j (parsph.core.c0),
    with the compiled loops where the backend has them (parsph.core.closure_sums)."""
    forms_p_first = True

    def log_partition(self, pairs, pk, p_full, rho, c, halo):
        return c0.log_partition(pairs, pk, p_full, rho, c)

    def shape_at(self, pairs, pk, p_full, rho, logZ_full, c):
        return c0.shape_at(pairs, pk, p_full, rho, logZ_full, c)

    def shape_of(self, pairs, pk, p_full, rho, logZ_full, c):
        return c0.shape_of(pairs, pk, p_full, rho, logZ_full, c)

    def volumes(self, pairs, pk, p_full, rho, logZ_full, mass, c):
        return c0.volumes_at(pairs, pk, p_full, rho, logZ_full, mass, c)

    def q_values(self, pairs, pk, p_full, rho, logZ_full, c, sqrt_s):
        return closure_sums.c0_q_values(pairs, pk, p_full, rho, logZ_full, c, sqrt_s)

    def self_shape(self, pairs, pk, p_full, rho, logZ_full, c):
        return closure_sums.c0_self_shape(pairs, pk, p_full, rho, logZ_full, c)

    def laplacian(self, pairs, pk, p_full, rho, logZ_full, c, s_full, selfphi, pc_shift, phi_at, order=None):
        return closure_sums.c0_laplacian(pairs, pk, p_full, rho, logZ_full, c, s_full, selfphi, pc_shift,
                                         phi_at, order)
