"""Wall pressures extrapolated from the fluid (Adami, Hu & Adams 2012; no communication).

A wall row w takes the Shepard average of its source neighbours b within the support, each
carried to the wall's position along the hydrostatic gradient of the body force g:

    p_w = sum_b E_wb p_b + b_w,   E_wb = W_wb / sum_b' W_wb',   b_w = rho0 g . sum_b E_wb (r_w - r_b),

exact for a hydrostatic field. Rows and sources are chosen by the caller (the boundary model
parsph.models.extrapolated_walls: fluid sources for walls the fluid reaches, the walls so
filled as sources for the layer behind them); E's rows then sum to one, or are empty.
"""
import numpy as np

from parsph.core import closure_sums
from parsph.core.c0 import group_sum


def extrapolation_weights(pairs, pk, rows, source, rho0, gravity, inside=None):
    """(weights (P,), offset (n_owned,) Pa, reached (n_owned,) bool) of the extrapolation of
    the owned rows `rows` ((n_owned,) bool) from the neighbours flagged in `source`
    ((n_total,) bool with ghost rows); inside: (P,) bool, the pairs that count (all if None).
    gravity: (d,) or per row (n_owned, d) m/s^2, or None. A row with no source neighbour gets
    no weights (reached False)."""
    n = pairs.n_owned
    take = rows[pairs.a] & source[pairs.b] & (pairs.a != pairs.b)
    if inside is not None:
        take &= inside
    w = np.where(take, pk.W, 0.0)
    total = group_sum(pairs, w)
    reached = rows & (total > 0)
    norm = np.where(reached, total, 1.0)
    weights = w / norm[pairs.a]
    offset = np.zeros(n)
    if gravity is not None and np.any(gravity):
        lever = group_sum(pairs, weights[:, None] * pairs.rab)        # sum_b E_wb (r_w - r_b), (n, d)
        g = np.asarray(gravity, float)        # (d,), or (n_owned, d) per row
        offset = rho0 * (lever @ g if g.ndim == 1 else (lever * g).sum(axis=1))
        offset[~reached] = 0.0
    return weights, offset, reached


def extrapolate(pairs, weights, offset, p_full, clip):
    """(n_owned,) sum_b E_ab p_b + b_a (Pa), clipped at 0 if `clip`; p_full (n_total,) with
    ghost rows. Rows without weights get their offset (0)."""
    out = closure_sums.pair_pass(pairs, weights, p_full) + offset
    return np.maximum(out, 0.0) if clip else out
