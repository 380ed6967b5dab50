"""Compiled (numba) loops of the volume closure and its CSR matrices: the pair-stencil
Laplacian of the preconditioner and which of its pairs are strong, the row sort into
PETSc's column order, and the transpose pass of the matrix-free Q. Re-exported by
parsph.core.compiled (the module backend.compiled() returns); pure functions of their arrays.
"""
import numpy as np

from parsph.core.compiled import _jit


@_jit
def laplacian_pairs(start, b, self_index, logW, p, rho, logZ, s_full, selfphi, c2, shift):
    """Values (P,) of the graph Laplacian on the pair stencil (parsph.solvers.pressure,
    _pairs_values), in pair order: -w_ab off the diagonal, (1 + shift) sum_b w_ab on it,
    w_ab = s_b phi_a(r_b) phi_b(r_b) + s_a phi_a(r_a) phi_b(r_a)."""
    out = np.empty(len(b))
    for a in range(len(start) - 1):
        inv_a = 1.0 / (rho[a] * c2)
        tot = 0.0
        for q in range(start[a], start[a + 1]):
            j = b[q]
            if j == a:
                continue
            phi_of = np.exp(logW[q] + p[a] / (rho[j] * c2) - logZ[j])
            phi_at = np.exp(logW[q] + p[j] * inv_a - logZ[a])
            w = s_full[j] * phi_of * selfphi[j] + s_full[a] * selfphi[a] * phi_at
            out[q] = -w
            tot += w
        out[self_index[a]] = tot * (1.0 + shift)
    return out


@_jit
def laplacian_rows(start, b, self_index, logW, p, rho, logZ, s_full, selfphi, c2, shift, order):
    """laplacian_pairs(...)[order] (order: a permutation within the rows, PETSc's CSR order)
    without the pair-order array: each row's weights are formed in pair order (the diagonal
    sums them as laplacian_pairs does, bitwise) and written in CSR order."""
    n = len(start) - 1
    out = np.empty(len(b))
    longest = 0
    for a in range(n):
        longest = max(longest, start[a + 1] - start[a])
    row = np.empty(longest)
    for a in range(n):
        lo = start[a]
        inv_a = 1.0 / (rho[a] * c2)
        tot = 0.0
        for q in range(lo, start[a + 1]):
            j = b[q]
            if j == a:
                row[q - lo] = 0.0
                continue
            phi_of = np.exp(logW[q] + p[a] / (rho[j] * c2) - logZ[j])
            phi_at = np.exp(logW[q] + p[j] * inv_a - logZ[a])
            w = s_full[j] * phi_of * selfphi[j] + s_full[a] * selfphi[a] * phi_at
            row[q - lo] = -w
            tot += w
        for i in range(lo, start[a + 1]):
            q = order[i]
            out[i] = tot * (1.0 + shift) if q == self_index[a] else row[q - lo]
    return out


@_jit
def strong_pairs(start, b, vals, D, drop):
    """(P,) bool: the pairs the sparser preconditioner keeps (parsph.solvers.volume_problem,
    _strong): the self pair, and -vals_ab >= drop sqrt(D_a D_b)."""
    keep = np.empty(len(b), dtype=np.bool_)
    for a in range(len(start) - 1):
        for q in range(start[a], start[a + 1]):
            j = b[q]
            keep[q] = j == a or -vals[q] >= drop * np.sqrt(D[a] * D[j])
    return keep


@_jit
def row_sort(start, keys):
    """Permutation that sorts each row start[a]:start[a+1] by keys (insertion sort: rows
    are short and, for owned columns, already sorted); int32, as the pair indices."""
    perm = np.empty(len(keys), np.int32)
    for q in range(len(keys)):
        perm[q] = q
    for a in range(len(start) - 1):
        lo, hi = start[a], start[a + 1]
        for q in range(lo + 1, hi):
            v = perm[q]
            kv = keys[v]
            j = q
            while j > lo and keys[perm[j - 1]] > kv:
                perm[j] = perm[j - 1]
                j -= 1
            perm[j] = v
    return perm


@_jit
def pair_pass_transpose(start, b, w, f, n_total):
    """The transpose of pair_pass, out_b = sum_a w_ab f_a over the owned a: (n_total,), ghost
    rows included (the caller adds them into their owners)."""
    out = np.zeros(n_total)
    for a in range(len(start) - 1):
        fa = f[a]
        for q in range(start[a], start[a + 1]):
            out[b[q]] += w[q] * fa
    return out
