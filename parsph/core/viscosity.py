"""Laminar viscosity of Morris, Fox and Zhu (1997), as a pair sum (no communication).

    a_i += sum_j m_j nu (rho_i + rho_j) / (rho_i rho_j) (r_ij . grad_i W_ij) / (r_ij^2 + eta^2) v_ij

with v_ij = v_i - v_j and eta = 0.1 h, which keeps the quotient finite as r_ij -> 0. The
pair terms are antisymmetric, so linear momentum is conserved; the term dissipates kinetic
energy. It is computed only when a case sets [physics] viscosity > 0.
"""

from parsph.core.c0 import group_sum


def morris_acceleration(pairs, pk, mass, rho, velocity, nu, h):
    """(n_owned, d) viscous acceleration (m/s^2); velocity must hold valid ghost rows."""
    a, b = pairs.a, pairs.b
    rdotg = (pairs.rab * pk.gradW).sum(axis=1)
    coef = mass[b] * nu * (rho[a] + rho[b]) / (rho[a] * rho[b]) * rdotg / (pairs.r ** 2 + (0.1 * h) ** 2)
    return group_sum(pairs, coef[:, None] * (velocity[a] - velocity[b]))
