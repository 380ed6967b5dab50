"""The transport-velocity formulation (Adami, Hu & Adams 2013) as pair sums (no communication).

Particles are advected with a transport velocity v~ = v + dv instead of v, where dv comes
from a background pressure p_b acting on the particle arrangement only:

    a_b,i = -(p_b / m_i) sum_j (V_i^2 + V_j^2) grad_i W_ij,   V = m / rho,
    dv_i  = (dt / 2) a_b,i          (the drift of a kick-drift-kick step moves by dt v~)

In this model a_b is exactly what the closure's gauge would add to the forces: f3 at a
constant pressure p_b (docs/theory.md, "Transport velocity"), so the background pressure
that regularises the particles is kept out of the momentum. The momentum equation gains
the divergence of the stress A = rho v (x) dv that the velocity difference carries:

    a_i += (1 / m_i) sum_j (V_i^2 + V_j^2) (A_i + A_j) / 2 . grad_i W_ij

Quantities of b (rho, velocity, dv) must hold valid ghost rows. Units: Pa, m/s, m/s^2.
"""
import numpy as np

from parsph.core.c0 import group_sum


def background_acceleration(pairs, pk, mass, rho, pb):
    """a_b (n_owned, d) in m/s^2 of a uniform background pressure pb (Pa); 0 on a lattice."""
    a, b = pairs.a, pairs.b
    va, vb = mass[a] / rho[a], mass[b] / rho[b]
    coef = -pb * (va * va + vb * vb) / mass[a]
    return group_sum(pairs, coef[:, None] * pk.gradW)      # gradW is 0 on self pairs


def stress_acceleration(pairs, pk, mass, rho, velocity, dv):
    """(n_owned, d) m/s^2: the divergence of A = rho v (x) dv, per unit mass, as a pair sum.

    velocity, dv: (n_total, d) with ghost rows."""
    a, b = pairs.a, pairs.b
    va, vb = mass[a] / rho[a], mass[b] / rho[b]
    # (A_a + A_b) . gradW, A_kl = rho v_k dv_l
    ga = (dv[a] * pk.gradW).sum(axis=1)
    gb = (dv[b] * pk.gradW).sum(axis=1)
    s = 0.5 * (rho[a] * ga)[:, None] * velocity[a] + 0.5 * (rho[b] * gb)[:, None] * velocity[b]
    coef = (va * va + vb * vb) / mass[a]
    return group_sum(pairs, coef[:, None] * s)
