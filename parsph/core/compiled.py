"""Compiled (numba) versions of the hot pair loops; the numpy code in parsph.core is the
reference they are tested against (tests/test_compiled.py).

Why compiled: a step makes about fifteen passes over the pair list (2.8 million pairs at
10^5 particles in 2D); in numpy each pass allocates several (P,) temporaries and gathers
through fancy indexing, and the cell-list search with a per-row sort replaces cKDTree +
a global lexsort. docs/performance.md has the measured gain per phase.
Every function here is a pure function of its arrays (no communication).
"""
import numpy as np
from numba import njit

# cache=True: compiled once per machine into __pycache__, then loaded (about 0.5 s)
_jit = njit(cache=True, nogil=True, fastmath=False, error_model="numpy")


@_jit
def _cells(x, h):
    """Cell list of side >= h over the bounding box of x (n, d): returns
    (cell coordinates (n, d), grid shape (d,), particles sorted by cell, cell offsets)."""
    n, d = x.shape
    lo = np.empty(d)
    hi = np.empty(d)
    for k in range(d):
        lo[k] = x[:, k].min() if n else 0.0
        hi[k] = x[:, k].max() if n else 0.0
    shape = np.empty(d, np.int64)
    for k in range(d):
        shape[k] = max(1, int((hi[k] - lo[k]) / h) + 1)
    coord = np.empty((n, d), np.int64)
    lin = np.empty(n, np.int64)
    for i in range(n):
        c = 0
        for k in range(d):
            ck = min(int((x[i, k] - lo[k]) / h), shape[k] - 1)
            coord[i, k] = ck
            c = c * shape[k] + ck
        lin[i] = c
    ncell = 1
    for k in range(d):
        ncell *= shape[k]
    offs = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        offs[lin[i] + 1] += 1
    for c in range(ncell):
        offs[c + 1] += offs[c]
    fill = offs[:-1].copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        order[fill[lin[i]]] = i
        fill[lin[i]] += 1
    return coord, shape, order, offs


@_jit
def _stencil(d):
    """The 3^d cell offsets (3^d, d) in {-1, 0, 1}^d."""
    m = 3 ** d
    out = np.empty((m, d), np.int64)
    for s in range(m):
        t = s
        for k in range(d - 1, -1, -1):
            out[s, k] = t % 3 - 1
            t //= 3
    return out


@_jit
def _scan(x, n_owned, h, coord, shape, order, offs, stencil, start, b_out, fill):
    """Count (fill=False) or write (fill=True) the neighbours b of each owned a with
    |x_a - x_b| < h, each row's b ascending."""
    d = x.shape[1]
    h2 = h * h
    for a in range(n_owned):
        cnt = 0
        base = start[a]
        for s in range(stencil.shape[0]):
            lin = 0
            ok = True
            for k in range(d):
                ck = coord[a, k] + stencil[s, k]
                if ck < 0 or ck >= shape[k]:
                    ok = False
                    break
                lin = lin * shape[k] + ck
            if not ok:
                continue
            for q in range(offs[lin], offs[lin + 1]):
                b = order[q]
                r2 = 0.0
                for k in range(d):
                    t = x[a, k] - x[b, k]
                    r2 += t * t
                if r2 < h2:
                    if fill:
                        # insertion into the sorted row
                        j = base + cnt
                        while j > base and b_out[j - 1] > b:
                            b_out[j] = b_out[j - 1]
                            j -= 1
                        b_out[j] = b
                    cnt += 1
        if not fill:
            start[a + 1] = cnt


@_jit
def find_rows(x, n_owned, h):
    """Directed pairs (a owned, b any) with |x_a - x_b| < h, sorted by a then b; self
    pairs included, as rows: (start (n_owned + 1,) int64, b (P,) int32)."""
    n, d = x.shape
    coord, shape, order, offs = _cells(x, h)
    stencil = _stencil(d)
    start = np.zeros(n_owned + 1, np.int64)
    _scan(x, n_owned, h, coord, shape, order, offs, stencil, start, start, False)
    for i in range(n_owned):
        start[i + 1] += start[i]
    P = start[n_owned]
    b = np.empty(P, np.int32)
    _scan(x, n_owned, h, coord, shape, order, offs, stencil, start, b, True)
    return start, b


def find_pairs(x, n_owned, h):
    """find_rows with the distances: (b (P,) int32, r (P,), start (n_owned + 1,))."""
    start, b = find_rows(x, n_owned, h)
    return b, distances(x, start, b), start


@_jit
def distances(x, start, b):
    """|r_a - r_b| (P,) of the rows start, columns b (the offsets r_a - r_b are formed
    where they are read: parsph.core.neighbours.PairList.rab)."""
    n, d = len(start) - 1, x.shape[1]
    r = np.empty(len(b))
    for i in range(n):
        for q in range(start[i], start[i + 1]):
            s = 0.0
            for k in range(d):
                t = x[i, k] - x[b[q], k]
                s += t * t
            r[q] = np.sqrt(s)
    return r


@_jit
def within(x, start, b, h):
    """The pairs of a candidate list (rows start, columns b, found with a radius above h)
    closer than h at positions x: (b, r, start), rows and their order kept."""
    n, d = len(start) - 1, x.shape[1]
    h2 = h * h
    keep = np.zeros(len(b), np.bool_)
    new_start = np.zeros(n + 1, np.int64)
    for i in range(n):
        cnt = 0
        for q in range(start[i], start[i + 1]):
            s = 0.0
            for k in range(d):
                t = x[i, k] - x[b[q], k]
                s += t * t
            if s < h2:
                keep[q] = True
                cnt += 1
        new_start[i + 1] = new_start[i] + cnt
    b_out = b[keep]
    return b_out, distances(x, new_start, b_out), new_start


@_jit
def wendland_shape(u, order):
    """(f, df/du) of the Wendland polynomial of the given order (2, 4, 6) at u = r / h < 1:
    W = sigma f / h^d, W'(r) / r = sigma df / (h^(d+1) r). The one home of the formulas in the
    compiled loops (parsph.core.kernels has the numpy ones)."""
    v = 1.0 - u
    if order == 2:
        return v ** 4 * (1 + 4 * u), -20 * u * v ** 3
    if order == 4:
        return v ** 6 * (1 + 6 * u + 35.0 / 3.0 * u * u), -56.0 / 3.0 * u * (1 + 5 * u) * v ** 5
    return v ** 8 * (1 + 8 * u + 25 * u * u + 32 * u ** 3), -22 * u * (1 + 7 * u + 16 * u * u) * v ** 7


@_jit
def wendland(r, h, sigma, order, d, want_W=True, want_log=True, want_g=True):
    """W, log W and g = W'(r) / r (0 at r = 0) of the Wendland kernel of the given order
    (2, 4, 6) in d dimensions on pairs: the same formulas as parsph.core.kernels, fused
    (grad_a W = g r_ab). W = 0 (log W = -inf) at r >= h. What is not wanted is left empty
    (0,): a refill forms only the array read."""
    P = len(r)
    W = np.empty(P if want_W else 0)
    logW = np.empty(P if want_log else 0)
    g = np.zeros(P if want_g else 0)
    s0 = sigma / h ** d
    s1 = sigma / h ** (d + 1)
    for q in range(P):
        u = r[q] / h
        if u >= 1.0:
            if want_W:
                W[q] = 0.0
            if want_log:
                logW[q] = -np.inf
            continue
        f, df = wendland_shape(u, order)
        if want_W:
            W[q] = s0 * f
        if want_log:
            logW[q] = np.log(sigma * f)
        if want_g and r[q] > 0:
            g[q] = s1 * df / r[q]
    return W, logW, g


@_jit
def log_partition(start, b, logW, p, rho, c2):
    """log Z_a = log sum_b W_ab exp(p_b / (rho_a c^2)), a stable logsumexp per row."""
    n = len(start) - 1
    out = np.empty(n)
    for a in range(n):
        inv = 1.0 / (rho[a] * c2)
        m = -np.inf
        for q in range(start[a], start[a + 1]):
            t = logW[q] + p[b[q]] * inv
            if t > m:
                m = t
        s = 0.0
        for q in range(start[a], start[a + 1]):
            s += np.exp(logW[q] + p[b[q]] * inv - m)
        out[a] = m + np.log(s)
    return out


@_jit
def shape_at(start, b, logW, p, rho, logZ, c2):
    """phi_b(r_a) per pair."""
    out = np.empty(len(b))
    for a in range(len(start) - 1):
        inv = 1.0 / (rho[a] * c2)
        for q in range(start[a], start[a + 1]):
            out[q] = np.exp(logW[q] + p[b[q]] * inv - logZ[a])
    return out


@_jit
def smooth_at(start, b, logW, p, rho, logZ, c2):
    """pbar_a = sum_b phi_b(r_a) p_b (owned a), each phi formed in the loop (c0.smooth on
    shape_at's values, without the (P,) array)."""
    n = len(start) - 1
    out = np.empty(n)
    for a in range(n):
        inv = 1.0 / (rho[a] * c2)
        s = 0.0
        for q in range(start[a], start[a + 1]):
            j = b[q]
            s += np.exp(logW[q] + p[j] * inv - logZ[a]) * p[j]
        out[a] = s
    return out


@_jit
def shape_of(start, b, logW, p, rho, logZ, c2):
    """phi_a(r_b) per pair."""
    out = np.empty(len(b))
    for a in range(len(start) - 1):
        for q in range(start[a], start[a + 1]):
            j = b[q]
            out[q] = np.exp(logW[q] + p[a] / (rho[j] * c2) - logZ[j])
    return out


@_jit
def volumes(start, b, logW, p, rho, logZ, mass, c2):
    """V_a = sum_b (m_b / rho_b) phi_a(r_b), without forming phi."""
    n = len(start) - 1
    out = np.empty(n)
    for a in range(n):
        s = 0.0
        for q in range(start[a], start[a + 1]):
            j = b[q]
            s += mass[j] / rho[j] * np.exp(logW[q] + p[a] / (rho[j] * c2) - logZ[j])
        out[a] = s
    return out


@_jit
def force_factors(mass, rho, logZ, pbar, c2, hd):
    """The C0 forces' per-particle factors (n_total,) each, formed once, not per pair:
    log(rho h^d/m) - log Z (log Z of the dimensionless kernel W h^d), 1/(rho c^2),
    c^2 m^2/rho, m^2 pbar/rho^2."""
    nt = len(rho)
    delta = np.empty(nt)
    inv = np.empty(nt)
    m2r = np.empty(nt)
    m2p = np.empty(nt)
    for j in range(nt):
        delta[j] = np.log(rho[j] * hd / mass[j]) - logZ[j]
        inv[j] = 1.0 / (rho[j] * c2)
        m2r[j] = c2 * mass[j] * mass[j] / rho[j]
        m2p[j] = mass[j] * mass[j] * pbar[j] / (rho[j] * rho[j])
    return delta, inv, m2r, m2p


@_jit
def forces(start, b, g, x, mass, rho, p, logZ, pbar, c2, hd):
    """f1 + f2 + f3 on the owned particles (n_owned, d), as parsph.core.c0.forces; the kernel
    gradient g_ab (x_a - x_b) is formed per pair (g: (P,) W'(r)/r, x: (n_total, d)), the
    same products as PairKernel.gradW, without its (P, d) array."""
    n = len(start) - 1
    d = x.shape[1]
    delta, inv, m2r, m2p = force_factors(mass, rho, logZ, pbar, c2, hd)
    out = np.zeros((n, d))
    for a in range(n):
        for q in range(start[a], start[a + 1]):
            j = b[q]
            if j == a:
                continue
            e_ab = np.expm1(p[a] * inv[j] + delta[j])
            e_ba = np.expm1(p[j] * inv[a] + delta[a])
            coef = m2r[j] * e_ab + m2r[a] * e_ba - (m2p[j] + m2p[a])
            for k in range(d):
                out[a, k] += coef * (g[q] * (x[a, k] - x[j, k]))
    return out


@_jit
def pair_pass(start, b, w, f):
    """The minimal pair loop, out_a = sum_b w_ab f_b: the machine's pair-loop limit
    (one gather, one multiply-add per pair) that docs/performance.md measures steps in."""
    n = len(start) - 1
    out = np.empty(n)
    for a in range(n):
        s = 0.0
        for q in range(start[a], start[a + 1]):
            s += w[q] * f[b[q]]
        out[a] = s
    return out


@_jit
def monaghan(start, b, g, x, r, vel, mass, rho, alpha_c, hs):
    """The artificial viscosity of parsph.core.viscosity.monaghan_acceleration, the offsets
    and kernel gradients g_ab (x_a - x_b) formed per pair (alpha_c = alpha c, hs = h / 2)."""
    n, d = len(start) - 1, x.shape[1]
    out = np.zeros((n, d))
    for a in range(n):
        for q in range(start[a], start[a + 1]):
            j = b[q]
            if j == a:
                continue
            vr = 0.0
            for k in range(d):
                vr += (vel[a, k] - vel[j, k]) * (x[a, k] - x[j, k])
            mu = hs * vr / (r[q] * r[q] + 0.01 * hs * hs)
            if mu >= 0.0:
                continue            # receding pairs: no viscosity
            coef = -mass[j] * (-alpha_c * mu / (0.5 * (rho[a] + rho[j])))
            for k in range(d):
                out[a, k] += coef * (g[q] * (x[a, k] - x[j, k]))
    return out


@_jit
def morris(start, b, g, x, r, mass, rho, vel, nu, eta2, scale):
    """The laminar viscous acceleration of parsph.core.viscosity.morris_acceleration
    (scale: (n_total,) pair factors (s_a + s_b)/2, or empty for none); the offsets and kernel
    gradients g_ab (x_a - x_b) formed per pair (g: (P,) W'(r)/r, x: (n_total, d)), the same
    products as PairKernel.gradW, without its (P, d) array."""
    n, d = len(start) - 1, vel.shape[1]
    out = np.zeros((n, d))
    scaled = len(scale) > 0
    for a in range(n):
        for q in range(start[a], start[a + 1]):
            j = b[q]
            if j == a:
                continue
            laminar_pair(out, a, j, r[q], g[q], x, mass, rho, vel, nu, eta2, scale, scaled)
    return out


@_jit
def laminar_pair(out, a, j, r, g, x, mass, rho, vel, nu, eta2, scale, scaled):
    """out[a] += the laminar term's share of the pair (a, j) at distance r with g = W'(r)/r."""
    rdotg = 0.0
    for k in range(x.shape[1]):
        rab = x[a, k] - x[j, k]
        rdotg += rab * (g * rab)
    coef = mass[j] * nu * (rho[a] + rho[j]) / (rho[a] * rho[j]) * rdotg / (r * r + eta2)
    if scaled:
        coef *= 0.5 * (scale[a] + scale[j])
    for k in range(x.shape[1]):
        out[a, k] += coef * (vel[a, k] - vel[j, k])


@_jit
def concentration_gradient(start, b, W, g, x, mass, rho, W_dx, tensile, exponent):
    """parsph.core.shifting.concentration_gradient, the kernel gradients g_ab (x_a - x_b)
    formed per pair (g: (P,), x: (n_total, d))."""
    n, d = len(start) - 1, x.shape[1]
    out = np.zeros((n, d))
    for a in range(n):
        for q in range(start[a], start[a + 1]):
            j = b[q]
            vol = mass[j] / rho[j]
            if tensile > 0:
                vol *= 1.0 + tensile * (W[q] / W_dx) ** exponent
            for k in range(d):
                out[a, k] += vol * (g[q] * (x[a, k] - x[j, k]))
    return out


@_jit
def velocity_gradient(start, b, g, x, mass, rho, vel):
    """parsph.core.shifting.velocity_gradient: (n_owned, d, d), the kernel gradients formed
    per pair as in concentration_gradient."""
    n, d = len(start) - 1, vel.shape[1]
    out = np.zeros((n, d, d))
    grad = np.empty(d)
    for a in range(n):
        for q in range(start[a], start[a + 1]):
            j = b[q]
            vol = mass[j] / rho[j]
            for m in range(d):
                grad[m] = g[q] * (x[a, m] - x[j, m])
            for k in range(d):
                dv = vol * (vel[j, k] - vel[a, k])
                for m in range(d):
                    out[a, k, m] += dv * grad[m]
    return out


# the closure's loops live in their own module (re-exported: backend.compiled() is this one)
from parsph.core.compiled_closure import laplacian_pairs, laplacian_rows, pair_pass_transpose, row_sort, strong_pairs  # noqa: E402,F401
from parsph.core.compiled_rows import (forces_wendland, morris_wendland, position_divergence, row_index, rows_reaching, wall_repulsion, row_scale, row_sum,  # noqa: E402,F401
                                       row_sum_k, self_pairs, self_shape, shift_gradients_wendland,
                                       wendland_row_sum)
