"""The C1 (first-order consistent) max-ent shape functions as pure pair sums (no
communication); docs/theory.md, "C1 extension".

At each evaluation point a (owned) the shape functions of its nodes b are

    phi_b(r_a) = W_ab exp(p_b / (rho_a c^2) + lam_a . (r_b - r_a)) / Z_a,

with the multiplier lam_a (1/m, (d,)) minimising the convex log Z_a. At the minimum
grad log Z_a = sum_b phi_b(r_a) (r_b - r_a) = 0: the shape functions reproduce linear
fields. Near a boundary (a point on the hull of its neighbours) the minimum recedes to
infinity; lam is then capped at |lam| h = lam_max and the point flagged (`bounded`),
which is also the C1 boundary detection.

Conventions as parsph.core.c0: pairs (a, b), a owned, rab = r_a - r_b; arrays of b need
valid ghost rows (p, rho, lam, logZ), filled by a halo update before the call.
"""
import numpy as np

from parsph.core.c0 import forces as c0_forces, group_sum, segment_logsumexp

LAM_MAX = 50.0        # cap of |lam| h: the minimum lies beyond it (exp(-50) ~ 2e-22)
# |lam| h at and above which a point is on the boundary: on the initial drop and dam-break
# columns it flags exactly the outer layer (precision = recall = 1), where the cap flags only
# the hull's vertices (recall 0.64 / 0.93) and C0's div r < d - 0.5 misses some (0.79 /
# 0.97); python -m parsph.benchmarks.boundary, docs/theory.md
BOUNDARY_LAM_H = 2.0


def boundary(lam, h, threshold=BOUNDARY_LAM_H):
    """(n,) bool: points with |lam| h >= threshold, and (n, d) outward normals lam/|lam| there (0 elsewhere)."""
    norm = np.sqrt((lam * lam).sum(1))
    flag = norm * h >= threshold
    return flag, np.where(flag[:, None], lam / np.maximum(norm, 1e-300)[:, None], 0.0)


def _exponent(pairs, pk, p, rho, c, lam):
    """t_ab = log W_ab + p_b/(rho_a c^2) + lam_a . (r_b - r_a) per pair, (P,)."""
    return pk.logW + p[pairs.b] / (rho[pairs.a] * c * c) - np.einsum("pk,pk->p", lam[pairs.a], pairs.rab)


def moments(pairs, phi, h):
    """g = sum_b phi_b(r_a) (r_b - r_a), (n_owned, d), and H = its covariance under phi,
    (n_owned, d, d), with a ridge: 1e-10 trace(H) (a singular H, all neighbours on a line,
    is rank-deficient; a smaller ridge is lost to rounding in a rank-1 H) plus 1e-30 h^2
    (H = 0 where phi sits on the point alone)."""
    d = pairs.rab.shape[1]
    off = -pairs.rab
    g = group_sum(pairs, phi[:, None] * off)
    H = group_sum(pairs, phi[:, None] * (off[:, :, None] * off[:, None, :]).reshape(-1, d * d))
    H = H.reshape(-1, d, d) - g[:, :, None] * g[:, None, :]
    H += (1e-10 * np.trace(H, axis1=1, axis2=2) + 1e-30 * h * h)[:, None, None] * np.eye(d)
    return g, H


def solve_lambda(pairs, pk, p, rho, c, h, lam0=None, tol=1e-12, max_it=60, lam_max=LAM_MAX):
    """Multipliers lam (n_owned, d) (1/m) and log Z (n_owned,) at the owned points.

    Newton on the convex log Z_a(lam_a), every point at once (d x d Hessians = covariance of
    r_b - r_a under phi), each step halved until log Z decreases (safeguard), |lam| h capped
    at lam_max. Stops a point when |grad log Z| <= tol h. Returns (lam, logZ, bounded, its):
    bounded (n_owned,) bool marks the points whose minimum lies beyond the cap or that did
    not converge in max_it (the per-point failure policy: keep the capped lam, flag it).
    lam0: warm start (owned rows), e.g. the previous step's."""
    n, d = pairs.n_owned, pairs.rab.shape[1]
    lam = np.zeros((pairs.n_total, d)) if lam0 is None else np.array(lam0, dtype=float)
    if lam.shape[0] < pairs.n_total:
        lam = np.vstack([lam, np.zeros((pairs.n_total - lam.shape[0], d))])
    lam[n:] = 0.0        # only lam of the point a enters phi_b(r_a): ghost rows are not used here
    active = np.ones(n, bool)
    t = _exponent(pairs, pk, p, rho, c, lam)
    logZ = segment_logsumexp(pairs, t)
    its = 0
    for its in range(1, max_it + 1):
        phi = np.exp(t - logZ[pairs.a])
        g, H = moments(pairs, phi, h)
        active &= np.sqrt((g * g).sum(1)) > tol * h
        if not active.any():
            break
        step = np.zeros((n, d))
        step[active] = -np.linalg.solve(H[active], g[active][:, :, None])[:, :, 0]
        # trust region: a point on the hull has a nearly singular H and a huge step; no step
        # needs to be longer than the cap (and a longer one overflows lam . d)
        step = np.nan_to_num(_cap(step, 2.0 * lam_max / h), nan=0.0)
        scale = np.ones(n)
        for _ in range(40):                       # backtracking: log Z must not increase
            trial = lam.copy()
            trial[:n] = _cap(lam[:n] + scale[:, None] * step, lam_max / h)
            tt = _exponent(pairs, pk, p, rho, c, trial)
            lz = segment_logsumexp(pairs, tt)
            worse = active & (lz > logZ + 1e-15 * np.abs(logZ))
            if not worse.any():
                break
            scale[worse] *= 0.5
        lam, t, logZ = trial, tt, lz
    phi = np.exp(t - logZ[pairs.a])
    g = group_sum(pairs, phi[:, None] * -pairs.rab)
    bounded = (np.sqrt((g * g).sum(1)) > np.sqrt(tol) * h) | (np.sqrt((lam[:n] ** 2).sum(1)) * h >= lam_max * (1 - 1e-9))
    return lam[:n], logZ, bounded, its


def _cap(lam, lmax):
    with np.errstate(over="ignore"):      # an infinite norm caps to 0 * inf = nan: the caller zeroes it
        norm = np.sqrt((lam * lam).sum(1))
    return lam * np.minimum(1.0, lmax / np.maximum(norm, 1e-300))[:, None]


def shape_at(pairs, pk, p, rho, logZ, c, lam):
    """phi_b(r_a) per pair: node b at owned point a (lam of the owned points)."""
    return np.exp(_exponent(pairs, pk, p, rho, c, lam) - logZ[pairs.a])


def shape_of(pairs, pk, p, rho, logZ, c, lam):
    """phi_a(r_b) per pair: owned node a at point b (needs rho, logZ, lam of ghosts):
    log W_ab + p_a/(rho_b c^2) + lam_b . (r_a - r_b) - log Z_b."""
    return np.exp(pk.logW + p[pairs.a] / (rho[pairs.b] * c * c)
                  + np.einsum("pk,pk->p", lam[pairs.b], pairs.rab) - logZ[pairs.b])


def zero_pressure(pairs, pk, h, lam0=None):
    """lam0 (n_owned, d), log Z0 (n_owned,), bounded: the C1 multipliers and partition
    function at p = 0 (a function of the positions only), for the C1 density choices."""
    zero = np.zeros(pairs.n_total)
    lam, logZ, bounded, _ = solve_lambda(pairs, pk, zero, zero + 1.0, 1.0, h, lam0=lam0)
    return lam, logZ, bounded


def _shape_spring(pairs, pk, w, q_ab, q_ba, lam):
    """sum_b (w_b q_ab + w_a q_ba) grad_a W_ab + sum_b w_b W_ab q_ab lam_b - w_a lam_a, (n_owned, d):
    the form of f2 + f4 / c^2 (w = m, q_ab = phi_a(r_b)/W_ab, q_ba = phi_b(r_a)/W_ab) and of
    -dsum_j A_j log Z_j/dr for weights A = w (envelope theorem at lam's optimum)."""
    a, b, n = pairs.a, pairs.b, pairs.n_owned
    f = group_sum(pairs, (w[b] * q_ab + w[a] * q_ba)[:, None] * pk.gradW)
    return f + group_sum(pairs, (w[b] * pk.W * q_ab)[:, None] * lam[b]) - w[:n, None] * lam[:n]


def _q(pairs, pk, p, rho, logZ, c, lam):
    """phi_a(r_b)/W_ab and phi_b(r_a)/W_ab per pair (P,) each, without forming W/W (logZ of
    the dimensionless kernel W h^d: the h^d returns as a factor)."""
    a, b = pairs.a, pairs.b
    rab = pairs.rab
    q_ab = np.exp(p[a] / (rho[b] * c * c) + np.einsum("pk,pk->p", lam[b], rab) - logZ[b]) * pk.hd
    q_ba = np.exp(p[b] / (rho[a] * c * c) - np.einsum("pk,pk->p", lam[a], rab) - logZ[a]) * pk.hd
    return q_ab, q_ba


def forces_partition(pairs, pk, mass, rho, p, logZ, pbar, c, lam, logZ0, lam0):
    """Forces (n_owned, d) (N) with the C1 partition density rho_j = m_j Z0_j (Z0 = C1 Z at
    p = 0, multipliers lam0): -dU/dr of U = c^2 sum m [log(rho/m^2) - log Z - 1] + sum p V0.

        f = c^2 S(m; phi, lam) - S(B; phi0, lam0),   B_j = m_j (c^2 + pbar_j / rho_j),

    S the form of _shape_spring (docs/theory.md, "The C1 density"). At p = 0, phi = phi0 and
    lam = lam0: f = 0. rho, logZ0, lam0, pbar: valid ghost rows."""
    c2 = c * c
    zero = np.zeros_like(p)
    q_ab, q_ba = _q(pairs, pk, p, rho, logZ, c, lam)
    q0_ab, q0_ba = _q(pairs, pk, zero, rho, logZ0, c, lam0)
    B = mass * (c2 + pbar / rho)
    return c2 * _shape_spring(pairs, pk, mass, q_ab, q_ba, lam) - _shape_spring(pairs, pk, B, q0_ab, q0_ba, lam0)


def forces(pairs, pk, mass, rho, p, logZ, pbar, c, lam):
    """f = f1 + f2 + f3 + f4 on the owned particles, (n_owned, d) (N); equals -dU/dr at
    fixed p with lam at its optimum (envelope theorem: dlogZ/dlam = 0 there).

    f1, f3 as in C0 (pbar with the C1 phi), f2 with phi/W in place of z/Z, and the
    spring-like f4_k = c^2 [sum_j m_j phi_k(r_j) lam_j - m_k lam_k] (sum over k is zero)."""
    a, b, n = pairs.a, pairs.b, pairs.n_owned
    lam_dot_ab = np.einsum("pk,pk->p", lam[b], pairs.rab)       # lam_b . (r_a - r_b)
    f = c0_forces(pairs, pk, mass, rho, p, logZ, pbar, c, extra_ab=lam_dot_ab,
                  extra_ba=-np.einsum("pk,pk->p", lam[a], pairs.rab))      # lam_a . (r_b - r_a)
    phi_of = shape_of(pairs, pk, p, rho, logZ, c, lam)
    f += c * c * (group_sum(pairs, (mass[b] * phi_of)[:, None] * lam[b]) - mass[:n, None] * lam[:n])
    return f
