"""Particle shifting as pair sums (no communication): the field's remedy for the particle
disorder that a Lagrangian scheme builds up in a straining flow (docs/theory.md).

    dr_i = -A H U dt sum_j (m_j / rho_j) [1 + R (W_ij / W(dx))^n] grad_i W_ij

(the delta+-SPH form of Sun et al. 2017 with their CFL Ma (2h)^2 written as A H U dt,
H the support radius, U the largest speed), and the velocity is carried to the new
position to first order, v_i += (grad v)_i dr_i, with
(grad v)_i = sum_j (m_j / rho_j) (v_j - v_i) (x) grad_i W_ij.
Quantities of b (rho, velocity) must hold valid ghost rows.
"""
import itertools

import numpy as np

from parsph.core import backend
from parsph.core.c0 import group_sum


def gradients(pairs, pk, mass, rho, velocity, W_dx, tensile=0.0, exponent=4):
    """(concentration_gradient, velocity_gradient): one compiled pass forming W and g per pair
    where neither is stored (a Wendland kernel), else the two functions."""
    jit = backend.compiled()
    if jit is not None and pairs.x is not None and pk._g is None and pk._W is None and pk.wendland is not None:
        return jit.shift_gradients_wendland(pairs.start, pairs.b, pairs.x, *pk.wendland[:3], mass, rho,
                                            np.ascontiguousarray(velocity), float(W_dx), float(tensile),
                                            int(exponent))
    return (concentration_gradient(pairs, pk, mass, rho, W_dx, tensile, exponent),
            velocity_gradient(pairs, pk, mass, rho, velocity))


def concentration_gradient(pairs, pk, mass, rho, W_dx, tensile=0.0, exponent=4):
    """sum_j (m_j/rho_j) [1 + R (W_ij/W_dx)^n] grad_i W_ij for owned i: (n_owned, d), 1/m."""
    jit = backend.compiled()
    if jit is not None and pairs.x is not None:
        # per pair, without the (P, d) offsets and gradients
        return jit.concentration_gradient(pairs.start, pairs.b, pk.W, pk.g, pairs.x, mass, rho, float(W_dx),
                                          float(tensile), int(exponent))
    vol = mass[pairs.b] / rho[pairs.b]
    if tensile > 0:
        vol = vol * (1.0 + tensile * (pk.W / W_dx) ** exponent)
    return group_sum(pairs, vol[:, None] * pk.gradW)      # gradW is 0 on self pairs


def velocity_gradient(pairs, pk, mass, rho, velocity):
    """(grad v)_i[k, l] = d v_k / d x_l at owned i: (n_owned, d, d), 1/s."""
    jit = backend.compiled()
    if jit is not None and pairs.x is not None:
        return jit.velocity_gradient(pairs.start, pairs.b, pk.g, pairs.x, mass, rho, np.ascontiguousarray(velocity))
    vol = mass[pairs.b] / rho[pairs.b]
    dv = velocity[pairs.b] - velocity[pairs.a]
    d = dv.shape[1]
    return np.stack([group_sum(pairs, (vol * dv[:, k])[:, None] * pk.gradW) for k in range(d)], axis=1)


def displacement(grad_c, diffusivity, dt, cap):
    """dr = -D dt grad C with the shift diffusivity D = A l U (m^2/s), each row's length
    capped at `cap` (m): (n, d)."""
    dr = -diffusivity * dt * grad_c
    length = np.sqrt((dr * dr).sum(axis=1))
    scale = np.where(length > cap, cap / np.maximum(length, 1e-300), 1.0)
    return dr * scale[:, None]


def stiffness(kernel, support, dim, nk=16):
    """lambda H^2: the largest eigenvalue of d(grad C)/d(displacement) on the uniform lattice,
    in units of 1/H^2 (dimensionless). kernel: a parsph.core.kernels.Kernel; support: H / dx.

    The shift dr = -D dt grad C is an explicit diffusion of the displacements; on the lattice
    its symbol is L(k) = sum_j V H_j (1 - cos k.r_j) - G G^T, H_j the Hessian of W at r_j,
    G = sum_j V grad W_j sin(k.r_j) (the second part: the summation density's own response),
    V = 1 / sum_j W_j. A mode of wave vector k changes by 1 - D dt lambda(k) per step, so the
    step is stable while D dt lambda_max < 2 (docs/theory.md, "The shift's length, and its step bound"). Measured by
    finite displacements on the lattice (tests/test_shifting.py): 7.9, 7.4, 7.2 for Wendland
    C2 at 3, 3.5, 4 dx in 2D, 9.5 for C4 at 4 dx, 7.7 for C2 at 3 dx in 3D.
    """
    H = float(support)
    R = int(np.ceil(H))
    pts = np.array([q for q in itertools.product(range(-R, R + 1), repeat=dim) if any(q)], float)
    r = np.linalg.norm(pts, axis=1)
    pts, r = pts[r < H], r[r < H]
    e = pts / r[:, None]
    W1 = kernel.derivative(r, H, dim)
    eps = 1e-6 * H
    W2 = (kernel.derivative(r + eps, H, dim) - kernel.derivative(r - eps, H, dim)) / (2 * eps)
    hess = (W2 - W1 / r)[:, None, None] * e[:, :, None] * e[:, None, :] + (W1 / r)[:, None, None] * np.eye(dim)
    V = 1.0 / (kernel.value(np.zeros(1), H, dim)[0] + kernel.value(r, H, dim).sum())
    ks = np.array(list(itertools.product(np.linspace(0.0, np.pi, nk + 1), repeat=dim)))
    phase = ks @ pts.T
    L = V * np.einsum("kj,jab->kab", 1.0 - np.cos(phase), hess)
    G = V * np.einsum("kj,ja->ka", np.sin(phase), W1[:, None] * e)
    L -= G[:, :, None] * G[:, None, :]
    return float(np.linalg.eigvalsh(L).max()) * H * H
