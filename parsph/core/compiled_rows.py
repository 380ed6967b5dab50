"""Compiled (numba) row passes that keep (P,) arrays from being stored: sums over a pair
list's rows without its row index a, the self pairs, and the Wendland kernel's W and
W'(r)/r formed per pair inside the loops that read them (the density's sum, the C0
forces, the laminar viscous sum, the shift's gradients) instead of as (P,) arrays. Each repeats the arithmetic of the stored form
(parsph.core.compiled.wendland, distances), so the results are bitwise the same
(tests/test_compiled.py). Re-exported by parsph.core.compiled; pure functions of their arrays.
"""
import numpy as np

from parsph.core.compiled import _jit, force_factors, laminar_pair, wendland_shape


@_jit
def row_sum(start, values):
    """sum over each row's pairs of values (P,): (n,); a row's pairs added in order from
    0.0, as np.bincount(a, weights=values) adds them (bitwise the same)."""
    n = len(start) - 1
    out = np.zeros(n)
    for a in range(n):
        s = 0.0
        for q in range(start[a], start[a + 1]):
            s += values[q]
        out[a] = s
    return out


@_jit
def wall_repulsion(start, b, r, x, fluid, D, r0, mass):
    """Monaghan's repulsion (parsph.core.boundary) over the pairs of an owned fluid row a and
    a wall b closer than r0: ((n, d) acceleration, sum of m_a Phi_ab)."""
    n, d = len(start) - 1, x.shape[1]
    acc = np.zeros((n, d))
    energy = 0.0
    for a in range(n):
        if not fluid[a]:
            continue
        for q in range(start[a], start[a + 1]):
            j = b[q]
            rq = r[q]
            if fluid[j] or not (0.0 < rq < r0):
                continue
            q4 = (r0 / rq) ** 4
            coef = D * (q4 ** 3 - q4) / (rq * rq)
            for k in range(d):
                acc[a, k] += coef * (x[a, k] - x[j, k])
            energy += mass[a] * D * ((q4 ** 3 - 1) / 12 - (q4 - 1) / 4)
    return acc, energy


@_jit
def rows_reaching(start, b, r, flag, r_max):
    """(n,) bool: some pair q of row a with flag[b_q] and r_q < r_max."""
    n = len(start) - 1
    out = np.zeros(n, np.bool_)
    for a in range(n):
        for q in range(start[a], start[a + 1]):
            if flag[b[q]] and r[q] < r_max:
                out[a] = True
                break
    return out


@_jit
def position_divergence(start, b, g, r, vol):
    """-sum over each row's pairs of vol_b g r^2 (div r from the stored g = W'(r)/r and r): (n,)."""
    n = len(start) - 1
    out = np.empty(n)
    for a in range(n):
        s = 0.0
        for q in range(start[a], start[a + 1]):
            s += vol[b[q]] * (g[q] * r[q] * r[q])
        out[a] = -s
    return out


@_jit
def row_sum_k(start, values):
    """row_sum of values (P, k): (n, k)."""
    n, k = len(start) - 1, values.shape[1]
    out = np.zeros((n, k))
    for a in range(n):
        for q in range(start[a], start[a + 1]):
            for m in range(k):
                out[a, m] += values[q, m]
    return out


@_jit
def row_scale(start, values, f):
    """values[q] *= f[a] for every pair q of row a, in place (values (P,), f (n_owned,) or longer)."""
    for a in range(len(start) - 1):
        fa = f[a]
        for q in range(start[a], start[a + 1]):
            values[q] *= fa


@_jit
def row_index(start):
    """The row a of every pair (P,) int32 (what np.repeat(arange(n), diff(start)) gives)."""
    n = len(start) - 1
    a = np.empty(start[n], np.int32)
    for i in range(n):
        for q in range(start[i], start[i + 1]):
            a[q] = i
    return a


@_jit
def self_pairs(start, b):
    """Index (n,) int64 of each row's self pair (a, a) (-1 where a row has none)."""
    n = len(start) - 1
    out = np.full(n, -1, np.int64)
    for a in range(n):
        for q in range(start[a], start[a + 1]):
            if b[q] == a:
                out[a] = q
                break
    return out


@_jit
def wendland_row_sum(start, r, h, sigma, order, d):
    """sum_b W_ab per row (n,), W formed per pair as parsph.core.compiled.wendland forms it."""
    n = len(start) - 1
    out = np.zeros(n)
    s0 = sigma / h ** d
    for a in range(n):
        s = 0.0
        for q in range(start[a], start[a + 1]):
            u = r[q] / h
            if u >= 1.0:
                s += 0.0
                continue
            s += s0 * wendland_shape(u, order)[0]
        out[a] = s
    return out


@_jit
def forces_wendland(start, b, x, h, sigma, order, mass, rho, p, logZ, pbar, c2, hd):
    """parsph.core.compiled.forces with g = W'(r)/r of the Wendland kernel formed per pair
    from the positions x (n_total, d) (the arithmetic of distances and wendland): no (P,)
    distance or g array is read."""
    n = len(start) - 1
    d = x.shape[1]
    delta, inv, m2r, m2p = force_factors(mass, rho, logZ, pbar, c2, hd)
    s0, s1 = sigma / h ** d, sigma / h ** (d + 1)
    out = np.zeros((n, d))
    for a in range(n):
        for q in range(start[a], start[a + 1]):
            j = b[q]
            if j == a:
                continue
            _, _, g = wendland_pair(x, a, j, h, s0, s1, order)
            e_ab = np.expm1(p[a] * inv[j] + delta[j])
            e_ba = np.expm1(p[j] * inv[a] + delta[a])
            coef = m2r[j] * e_ab + m2r[a] * e_ba - (m2p[j] + m2p[a])
            for k in range(d):
                out[a, k] += coef * (g * (x[a, k] - x[j, k]))
    return out


@_jit
def self_shape(self_index, logW, p, rho, logZ, c2):
    """phi_a(r_a) (n_owned,): shape_at's value on each row's self pair, bitwise, without the
    (P,) array."""
    n = len(self_index)
    out = np.empty(n)
    for a in range(n):
        inv = 1.0 / (rho[a] * c2)
        out[a] = np.exp(logW[self_index[a]] + p[a] * inv - logZ[a])
    return out


@_jit
def wendland_pair(x, a, j, h, s0, s1, order):
    """(r, W, g = W'(r)/r) of the pair (a, j) from the positions x (n_total, d), with the
    arithmetic of parsph.core.compiled.distances and wendland (s0 = sigma / h^d,
    s1 = sigma / h^(d+1)): bitwise what they store."""
    s = 0.0
    for k in range(x.shape[1]):
        t = x[a, k] - x[j, k]
        s += t * t
    r = np.sqrt(s)
    u = r / h
    if u >= 1.0:
        return r, 0.0, 0.0
    f, df = wendland_shape(u, order)
    return r, s0 * f, (s1 * df / r if r > 0 else 0.0)


@_jit
def morris_wendland(start, b, x, h, sigma, order, mass, rho, vel, nu, eta2, scale):
    """parsph.core.compiled.morris with r and g formed per pair (wendland_pair): no (P,)
    distance or g array is read."""
    n, d = len(start) - 1, vel.shape[1]
    s0, s1 = sigma / h ** d, sigma / h ** (d + 1)
    out = np.zeros((n, d))
    scaled = len(scale) > 0
    for a in range(n):
        for q in range(start[a], start[a + 1]):
            j = b[q]
            if j == a:
                continue
            r, _, g = wendland_pair(x, a, j, h, s0, s1, order)
            laminar_pair(out, a, j, r, g, x, mass, rho, vel, nu, eta2, scale, scaled)
    return out


@_jit
def shift_gradients_wendland(start, b, x, h, sigma, order, mass, rho, vel, W_dx, tensile, exponent):
    """parsph.core.compiled.concentration_gradient (n, d) and velocity_gradient (n, d, d) in
    one pass, W and g formed per pair (wendland_pair)."""
    n, d = len(start) - 1, x.shape[1]
    s0, s1 = sigma / h ** d, sigma / h ** (d + 1)
    grad_c = np.zeros((n, d))
    grad_v = np.zeros((n, d, d))
    grad = np.empty(d)
    for a in range(n):
        for q in range(start[a], start[a + 1]):
            j = b[q]
            _, W, g = wendland_pair(x, a, j, h, s0, s1, order)
            vol = mass[j] / rho[j]
            volc = vol
            if tensile > 0:
                volc *= 1.0 + tensile * (W / W_dx) ** exponent
            for m in range(d):
                grad[m] = g * (x[a, m] - x[j, m])
                grad_c[a, m] += volc * grad[m]
            for k in range(d):
                dv = vol * (vel[j, k] - vel[a, k])
                for m in range(d):
                    grad_v[a, k, m] += dv * grad[m]
    return grad_c, grad_v
