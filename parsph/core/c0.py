"""The C0 information-theoretic model as pure pair sums (no communication).

Notation (docs/theory.md): phi_i(r_j) is the shape function of node i at evaluation point
j. A PairList holds directed pairs (a, b) with a owned; each pair carries two shape
values: phi_b(r_a) ("at": node b at the owned point a, used for Z_a and smoothing at a)
and phi_a(r_b) ("of": owned node a at point b, used for the volume V_a).

Arrays indexed by particle have the owned rows first; quantities of b (rho, logZ, p,
pbar) must hold valid ghost rows, filled by a halo update before the call. Units: p in Pa,
rho in kg/m^d, c in m/s, m in kg, volumes in m^d, forces in N (per unit depth in 2D).
Every exponent is formed in log space: p/(rho c^2) of several hundred cannot overflow.
"""

import numpy as np

from parsph.core import backend


class PairKernel:
    """Kernel values on a PairList: W (P,), log W (P,), and grad_a W_ab (P, d) = g_ab r_ab
    with g = W'(r) / r (P,) (0 on self pairs). log W is formed with the pairs (the closure
    reads it); W, g and gradW when first read (g from the distances, gradW from g and the
    pairs' offsets). keep_log_only() frees W, g and gradW for a phase that reads only log W
    (the closure); each is computed again from the distances when next read, alone
    (bitwise the same: `compute` is the function that made them). wendland: (h, sigma,
    order, dim) of a compiled Wendland kernel, with which the density's sum and the C0
    forces form W and g per pair inside their loops (no (P,) array), else None.

    log W is the log of the dimensionless kernel W h^d (hd = h^d, m^d), and so is every
    log Z formed from it: a log of a dimensional value would differ between unit systems
    by a constant, which cancels in phi but not in rounding (docs/theory.md,
    "Scale-free parameters")."""

    def __init__(self, W, logW, g, pairs, compute=None, wendland=None, hd=1.0):
        self._W, self._logW, self._g = W, logW, g
        self._pairs, self._gradW, self._compute = pairs, None, compute
        self.wendland, self.hd = wendland, hd

    def row_sum_W(self):
        """sum_b W_ab per owned row (n_owned,), without storing W when it is not stored."""
        jit = backend.compiled()
        if self._W is None and self.wendland is not None and jit is not None:
            return jit.wendland_row_sum(self._pairs.start, self._pairs.r, *self.wendland)
        return group_sum(self._pairs, self.W)

    @property
    def logW(self):
        if self._logW is None:
            self._logW = self._compute(W=False, log=True, g=False)[1]
        return self._logW

    def release_log(self):
        """Free log W too while a phase that reads no kernel value runs (the AMG set-up, the
        closure's peak in 3D); formed again from the distances when next read, bitwise."""
        if self._compute is not None:
            self._logW = None

    def form_log(self):
        """log W, formed now if it was released (release_log)."""
        return self.logW

    @property
    def W(self):
        if self._W is None:
            self._W = self._compute(W=True, log=False, g=False)[0]
        return self._W

    @property
    def g(self):
        if self._g is None:
            self._g = self._compute(W=False, log=False, g=True)[2]
        return self._g

    @property
    def gradW(self):
        if self._gradW is None:
            self._gradW = self.g[:, None] * self._pairs.rab
        return self._gradW

    def keep_log_only(self):
        self._gradW = None
        if self._compute is not None:
            self._W = self._g = None


def kernel_on_pairs(pairs, kernel, h, dim):
    """The PairKernel of `kernel` (support radius h, m) on `pairs` in `dim` dimensions."""
    jit = backend.compiled()
    if jit is not None and kernel.order:
        def compute(W=True, log=True, g=True):
            return jit.wendland(pairs.r, float(h), kernel.norm[dim], kernel.order, dim, W, log, g)
        _, logW, _ = compute(W=False, g=False)
        return PairKernel(None, logW, None, pairs, compute, (float(h), float(kernel.norm[dim]), kernel.order, dim),
                          hd=float(h) ** dim)

    def compute(W=True, log=True, g=True):
        val = kernel.value(pairs.r, h, dim) if (W or log) else None
        grad = None
        if g:
            dW = kernel.derivative(pairs.r, h, dim)
            with np.errstate(divide="ignore", invalid="ignore"):
                grad = np.where(pairs.r > 0, dW / pairs.r, 0.0)
        return val, np.log(val * hd) if log else None, grad
    hd = float(h) ** dim
    W, logW, _ = compute(g=False)
    return PairKernel(W, logW, None, pairs, compute, hd=hd)


def group_sum(pairs, values):
    """Sum of per-pair values over each owned a: (P,) or (P, k) -> (n_owned,) or (n_owned, k)."""
    jit = backend.compiled()
    if jit is not None:          # rows walked in order: no int64 copy of a, bitwise bincount's sums
        values = np.ascontiguousarray(values)
        return jit.row_sum(pairs.start, values) if values.ndim == 1 else jit.row_sum_k(pairs.start, values)
    if values.ndim == 1:
        return np.bincount(pairs.a, weights=values, minlength=pairs.n_owned)
    return np.stack([np.bincount(pairs.a, weights=values[:, k], minlength=pairs.n_owned)
                     for k in range(values.shape[1])], axis=1)


def density(pairs, pk, mass):
    """rho_a = m_a sum_b W_ab for owned a (self term included): (n_owned,)."""
    return mass[:pairs.n_owned] * pk.row_sum_W()


def divergence_of_position(pairs, pk, mass, rho):
    """div r_i = -sum_j (m_j/rho_j) r_ij . grad_i W_ij (owned, (n_owned,)): d in the bulk,
    about half that on a flat free surface (Lee et al. 2008)."""
    # r_ab . grad_a W_ab = g_ab r_ab^2: no (P, d) array
    jit = backend.compiled()
    if jit is not None:
        return jit.position_divergence(pairs.start, pairs.b, pk.g, pairs.r, mass / rho)
    vol = mass[pairs.b] / rho[pairs.b]
    return -group_sum(pairs, vol * (pk.g * pairs.r * pairs.r))


def log_partition(pairs, pk, p, rho, c):
    """log Z_a = log sum_b W_ab exp(p_b / (rho_a c^2)) for owned a, by a stable logsumexp."""
    jit = backend.compiled()
    if jit is not None:
        return jit.log_partition(pairs.start, pairs.b, pk.logW, p, rho, c * c)
    return segment_logsumexp(pairs, pk.logW + p[pairs.b] / (rho[pairs.a] * c * c))


def segment_logsumexp(pairs, t):
    """log sum_b exp(t_ab) over the pairs of each owned a, (P,) -> (n_owned,), without overflow."""
    tmax = np.maximum.reduceat(t, pairs.start[:-1])
    s = np.bincount(pairs.a, weights=np.exp(t - tmax[pairs.a]), minlength=pairs.n_owned)
    return tmax + np.log(s)


def shape_at(pairs, pk, p, rho, logZ, c):
    """phi_b(r_a) per pair: node b at owned point a. Sums to 1 over b for each a."""
    jit = backend.compiled()
    if jit is not None:
        return jit.shape_at(pairs.start, pairs.b, pk.logW, p, rho, logZ, c * c)
    return np.exp(pk.logW + p[pairs.b] / (rho[pairs.a] * c * c) - logZ[pairs.a])


def shape_of(pairs, pk, p, rho, logZ, c):
    """phi_a(r_b) per pair: owned node a at point b (needs rho, logZ of ghosts)."""
    jit = backend.compiled()
    if jit is not None:
        return jit.shape_of(pairs.start, pairs.b, pk.logW, p, rho, logZ, c * c)
    return np.exp(pk.logW + p[pairs.a] / (rho[pairs.b] * c * c) - logZ[pairs.b])


def volumes(pairs, phi_of, mass, rho):
    """V_a = sum_b (m_b / rho_b) phi_a(r_b) for owned a: (n_owned,)."""
    return group_sum(pairs, mass[pairs.b] / rho[pairs.b] * phi_of)


def volumes_at(pairs, pk, p, rho, logZ, mass, c):
    """V_a at pressures p (owned, (n_owned,)): volumes(shape_of(...)) in one pass."""
    jit = backend.compiled()
    if jit is not None:
        return jit.volumes(pairs.start, pairs.b, pk.logW, p, rho, logZ, mass, c * c)
    return volumes(pairs, shape_of(pairs, pk, p, rho, logZ, c), mass, rho)


def smooth(pairs, phi_at, f):
    """Smoothing fbar_a = sum_b phi_b(r_a) f_b at owned a; f: (n,) -> (n_owned,)."""
    return group_sum(pairs, phi_at * f[pairs.b])


def forces(pairs, pk, mass, rho, p, logZ, pbar, c, extra_ab=0.0, extra_ba=0.0):
    """f = f1 + f2 + f3 on owned particles, (n_owned, d); equals -dU/dr at fixed p.

    f1 + f2 is formed with expm1 so that the two large, nearly cancelling terms (they
    cancel exactly at p = 0) keep their relative accuracy. extra_ab, extra_ba: (P,) terms
    added to the exponents of phi_a(r_b) / W_ab and phi_b(r_a) / W_ab (the C1 multipliers,
    parsph.core.c1); with them the numpy loop runs.
    """
    jit = backend.compiled()
    if jit is not None and np.isscalar(extra_ab) and np.isscalar(extra_ba) and extra_ab == extra_ba == 0.0:
        if pk._g is None and pk.wendland is not None:        # g formed per pair: no (P,) r or g
            return jit.forces_wendland(pairs.start, pairs.b, pairs.x, *pk.wendland[:3], mass, rho, p, logZ, pbar, c * c,
                                       pk.hd)
        return jit.forces(pairs.start, pairs.b, pk.g, pairs.x, mass, rho, p, logZ, pbar, c * c, pk.hd)
    a, b = pairs.a, pairs.b
    c2 = c * c
    # delta = log(rho h^d/m) - log Z: zero at p = 0, where Z = sum W h^d = rho h^d/m
    delta = np.log(rho * pk.hd / mass) - logZ
    ma, mb, ra, rb = mass[a], mass[b], rho[a], rho[b]
    with np.errstate(over="ignore"):
        e_ab = np.expm1(p[a] / (rb * c2) + extra_ab + delta[b])   # (m_b phi_a(r_b)/W_ab) / (m_b/rho_b) - 1
        e_ba = np.expm1(p[b] / (ra * c2) + extra_ba + delta[a])
    coef = c2 * (mb * mb / rb * e_ab + ma * ma / ra * e_ba) \
        - (mb * mb * pbar[b] / (rb * rb) + ma * ma * pbar[a] / (ra * ra))
    return group_sum(pairs, coef[:, None] * pk.gradW)


def potential_terms(pairs, pk, mass, rho, logZ, c):
    """Per owned particle c^2 m [log(rho/m^2) - log Z - 1] + c^2 m (log m + 1) (J): their sum
    over all ranks is U without the sum p V0 term (see docs/theory.md for why that is the
    conserved part) and without the constant -c^2 sum m (log m + 1), U at p = 0, so that each
    particle's share is 0 at p = 0 (an isolated particle's always): removing one (outflow)
    takes only its own energy away. logZ: of the dimensionless kernel (PairKernel), so
    rho/m carries the h^d."""
    n = pairs.n_owned
    m = mass[:n]
    return c * c * m * (np.log(rho[:n] * pk.hd / m) - logZ[:n])
