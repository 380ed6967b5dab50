"""Particle shifting as pair sums (no communication): the field's remedy for the particle
disorder that a Lagrangian scheme builds up in a straining flow (docs/theory.md).

    dr_i = -A H U dt sum_j (m_j / rho_j) [1 + R (W_ij / W(dx))^n] grad_i W_ij

(the delta+-SPH form of Sun et al. 2017 with their CFL Ma (2h)^2 written as A H U dt,
H the support radius, U the largest speed), and the velocity is carried to the new
position to first order, v_i += (grad v)_i dr_i, with
(grad v)_i = sum_j (m_j / rho_j) (v_j - v_i) (x) grad_i W_ij.
Quantities of b (rho, velocity) must hold valid ghost rows.
"""
import numpy as np

from parsph.core import backend
from parsph.core.c0 import group_sum


def concentration_gradient(pairs, pk, mass, rho, W_dx, tensile=0.0, exponent=4):
    """sum_j (m_j/rho_j) [1 + R (W_ij/W_dx)^n] grad_i W_ij for owned i: (n_owned, d), 1/m."""
    jit = backend.compiled()
    if jit is not None:
        return jit.concentration_gradient(pairs.start, pairs.b, pk.W, pk.gradW, mass, rho, float(W_dx),
                                          float(tensile), int(exponent))
    vol = mass[pairs.b] / rho[pairs.b]
    if tensile > 0:
        vol = vol * (1.0 + tensile * (pk.W / W_dx) ** exponent)
    return group_sum(pairs, vol[:, None] * pk.gradW)      # gradW is 0 on self pairs


def velocity_gradient(pairs, pk, mass, rho, velocity):
    """(grad v)_i[k, l] = d v_k / d x_l at owned i: (n_owned, d, d), 1/s."""
    jit = backend.compiled()
    if jit is not None:
        return jit.velocity_gradient(pairs.start, pairs.b, pk.gradW, mass, rho, np.ascontiguousarray(velocity))
    vol = mass[pairs.b] / rho[pairs.b]
    dv = velocity[pairs.b] - velocity[pairs.a]
    d = dv.shape[1]
    return np.stack([group_sum(pairs, (vol * dv[:, k])[:, None] * pk.gradW) for k in range(d)], axis=1)


def displacement(grad_c, coefficient, H, speed, dt, cap):
    """dr = -A H U dt grad C, each row's length capped at `cap` (m): (n, d)."""
    dr = -coefficient * H * speed * dt * grad_c
    length = np.sqrt((dr * dr).sum(axis=1))
    scale = np.where(length > cap, cap / np.maximum(length, 1e-300), 1.0)
    return dr * scale[:, None]
