"""The closure's pair sums with their backend chosen here (parsph.core.backend: the numba
loops of core/compiled.py when available, the numpy reference otherwise), so that the
solvers never ask which implementation runs. Pure: no communication."""
import numpy as np

from parsph.core import backend, c0


def pair_pass(pairs, values, xf):
    """(n_owned,) sum over each owned row a of values[k] xf[b_k] (Q x from the pair list)."""
    jit = backend.compiled()
    if jit is not None:
        return jit.pair_pass(pairs.start, pairs.b, values, xf)
    return c0.group_sum(pairs, values * xf[pairs.b])


def pair_pass_transpose(pairs, values, w):
    """(n_total,) sum over the pairs k with column b of values[k] w[a_k] (Q^T w, ghost
    columns not yet summed into their owners)."""
    jit = backend.compiled()
    if jit is not None:
        return jit.pair_pass_transpose(pairs.start, pairs.b, values, w, pairs.n_total)
    return np.bincount(pairs.b, weights=values * w[pairs.a], minlength=pairs.n_total)


def strong_pairs(pairs, vals, D, drop):
    """(P,) bool: w_ab >= drop sqrt(D_a D_b), self pairs kept (D with ghost rows)."""
    jit = backend.compiled()
    if jit is not None:
        return jit.strong_pairs(pairs.start, pairs.b, vals, D, drop)
    keep = -vals >= drop * np.sqrt(D[pairs.a] * D[pairs.b])
    keep[pairs.self_index] = True
    return keep


def c0_q_values(pairs, pk, p_full, rho, logZ_full, c, sqrt_s):
    """The C0 shape functions' Q values: (phi_a(r_b) (P,) or None, Q's values (P,),
    phi_a(r_a) (n_owned,)). With the compiled loops phi is scaled into Q's values in place
    (nothing else reads it: one (P,) array less) and None is returned for it."""
    phi_at = c0.shape_at(pairs, pk, p_full, rho, logZ_full, c)
    selfphi = phi_at[pairs.self_index]
    jit = backend.compiled()
    if jit is not None:
        jit.row_scale(pairs.start, phi_at, sqrt_s)
        return None, phi_at, selfphi
    return phi_at, sqrt_s[pairs.a] * phi_at, selfphi


def c0_self_shape(pairs, pk, p_full, rho, logZ_full, c):
    """(n_owned,) phi_a(r_a) of the C0 shape functions, or None where only the whole
    phi_a(r_b) gives it (numpy: then c0_q_values)."""
    jit = backend.compiled()
    if jit is None:
        return None
    return jit.self_shape(pairs.self_index, pk.logW, p_full, rho, logZ_full, c ** 2)


def laplacian_values(pairs, phi_at, phi_of, s_full, selfphi, pc_shift, order=None):
    """The pair-stencil graph Laplacian from the shape functions on the pairs (numpy):
    w_ab = s_b phi_a(r_b) phi_b(r_b) + s_a phi_a(r_a) phi_b(r_a), the diagonal the row sum
    raised by pc_shift; in pair order or permuted by `order`. selfphi with ghost rows."""
    a, b = pairs.a, pairs.b
    w = s_full[b] * phi_of * selfphi[b] + s_full[a] * selfphi[a] * phi_at
    w[pairs.self_index] = 0.0
    vals = -w
    vals[pairs.self_index] = c0.group_sum(pairs, w) * (1.0 + pc_shift)
    return vals if order is None else vals[order]


def c0_laplacian(pairs, pk, p_full, rho, logZ_full, c, s_full, selfphi, pc_shift, phi_at, order=None):
    """laplacian_values for the C0 shape functions (compiled: formed per pair from log W,
    written in `order` directly)."""
    jit = backend.compiled()
    if jit is not None:
        args = (pairs.start, pairs.b, pairs.self_index, pk.logW, p_full, rho, logZ_full, s_full, selfphi,
                c ** 2, pc_shift)
        return jit.laplacian_pairs(*args) if order is None else jit.laplacian_rows(*args, order)
    phi_of = c0.shape_of(pairs, pk, p_full, rho, logZ_full, c)
    return laplacian_values(pairs, phi_at, phi_of, s_full, selfphi, pc_shift, order)
