"""The free surface's band as part of the Lagrangian (pure pair sums, no communication;
docs/theory.md, "The band's energy").

A band row (surface weight 0 < s < 1) satisfies p = k (V0 - V) with the stiffness
k(s) = K (1 - s) / s, K = rho0 c^2 / Vbar. Its stored energy is e = p^2 / (2 k) = p (V0 - V) / 2,
and Phi_s = -sum e at fixed p makes U + Phi_s stationary in p on every row. s depends on
the positions through div r, so the force -dPhi_s/dr at fixed p is

    F_a = sum_b e_ab [Q'_ab (c_a V_b + c_b V_a) - W'_ab (D_a V_a^2 + D_b V_b^2)],

c_i = dPhi_s/d(div r_i), D_j = sum_i c_i Q_ij, Q(r) = r W'(r), V = m / rho = 1 / sum W,
e_ab = r_ab / |r_ab|: pair-antisymmetric and central (momentum and angular momentum kept).
Arrays indexed by particle have owned rows first, ghosts after (c, D, rho valid on both).
"""
import numpy as np

from parsph.core.c0 import group_sum


def band_weight(divr, threshold, width, smooth):
    """(s, ds/d(div r)), both (n,): s = t = clip((threshold + width/2 - div r) / width, 0, 1),
    or with `smooth` s = t^2 (3 - 2 t), whose slope vanishes at both edges of the band."""
    t = np.clip((threshold + 0.5 * width - divr) / width, 0.0, 1.0)
    inside = (t > 0.0) & (t < 1.0)
    if smooth:
        return t * t * (3.0 - 2.0 * t), np.where(inside, -6.0 * t * (1.0 - t) / width, 0.0)
    return t, np.where(inside, -1.0 / width, 0.0)


def band_coefficients(s, slope, p, defect, K):
    """c_i = dPhi_s/d(div r_i) (J per unit div r, (n,)) of the rows with 0 < s < 1 (0 elsewhere):
    p^2 / (2 K (1 - s)^2) (-slope), written as K defect^2 / (2 s^2) (-slope) where s >= 1/2 (the
    same at the closure's solution, defect = V0 - V, without dividing by 1 - s -> 0)."""
    band = (s > 0.0) & (s < 1.0) & (slope != 0.0)
    c = np.zeros_like(s)
    low = band & (s < 0.5)
    high = band & ~low
    c[low] = p[low] ** 2 / (2.0 * K * (1.0 - s[low]) ** 2) * -slope[low]
    c[high] = K * defect[high] ** 2 / (2.0 * s[high] ** 2) * -slope[high]
    return c


def band_energy(s, p, defect):
    """-sum e = -sum p (V0 - V) / 2 over the rows with 0 < s < 1 (J, these rows)."""
    band = (s > 0.0) & (s < 1.0)
    return -0.5 * float((p[band] * defect[band]).sum())


def _q_and_slope(r, kernel, h, dim):
    """Q = r W'(r) and Q'(r) = W' + r W'' at the distances r, each like r."""
    q = np.minimum(r / h, 1.0)
    sigma = kernel.norm[dim] / h ** dim
    return sigma * q * kernel.dshape(q), sigma / h * kernel.qdshape(q)


def _rows_sum(pairs, k, values):
    """group_sum of per-pair values given on the pairs k only (0 on the others)."""
    full = np.zeros((len(pairs),) + values.shape[1:])
    full[k] = values
    return group_sum(pairs, full)


def back_sum(pairs, kernel, h, dim, c_full):
    """D_j = sum_i c_i Q_ij of the owned rows j, (n_owned,) (only the pairs that reach a band row)."""
    k = np.flatnonzero(c_full[pairs.b] != 0.0)
    Q, _ = _q_and_slope(pairs.r[k], kernel, h, dim)
    return _rows_sum(pairs, k, Q * c_full[pairs.b[k]])


def band_force(pairs, kernel, h, dim, mass, rho, c_full, D_full):
    """F_a (N, (n_owned, d)) = -dPhi_s/dr_a at fixed pressures (module docstring); only the pairs
    with some c or D at either end are formed."""
    a, b = pairs.a, pairs.b
    k = np.flatnonzero(((c_full[a] != 0.0) | (c_full[b] != 0.0) | (D_full[a] != 0.0) | (D_full[b] != 0.0))
                       & (pairs.r > 0.0))
    a, b, r = a[k], b[k], pairs.r[k]
    _, dQ = _q_and_slope(r, kernel, h, dim)
    dW = kernel.derivative(r, h, dim)
    V = mass / rho
    coef = (dQ * (c_full[a] * V[b] + c_full[b] * V[a]) - dW * (D_full[a] * V[a] ** 2 + D_full[b] * V[b] ** 2)) / r
    return _rows_sum(pairs, k, coef[:, None] * pairs.offsets(k))
