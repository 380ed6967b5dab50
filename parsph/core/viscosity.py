"""Viscosity as pair sums (no communication): the laminar term of Morris, Fox and Zhu
(1997) and the artificial viscosity of Monaghan (1992).

Laminar:

    a_i += sum_j m_j nu (rho_i + rho_j) / (rho_i rho_j) (r_ij . grad_i W_ij) / (r_ij^2 + eta^2) v_ij

with v_ij = v_i - v_j and eta = ETA h (h the support radius), which keeps the quotient
finite as r_ij -> 0. eta was 0.1 h until the TG error floor was traced to it: it lowers the
weight of the nearest neighbours by r^2 / (r^2 + eta^2), i.e. the decay rate by 5.5 % at
every resolution (`python -m parsph.benchmarks.viscous_symbol`; docs/theory.md, "Viscosity").
With `scale` (s_i = d / (div r)_i, the trace of the operator's second moment) each pair
carries (s_i + s_j) / 2: the operator is then exact for quadratic fields on any locally
uniform arrangement (a strained lattice too), not only on an isotropic one. The pair terms
are antisymmetric, so linear momentum is conserved; the term dissipates kinetic energy.
It is computed only when a case sets [physics] viscosity > 0. Walls enter it with the
no-slip velocity of Adami, Hu & Adams (2012) (no_slip_wall_velocity).
"""

import numpy as np

from parsph.core import backend
from parsph.core.c0 import divergence_of_position, group_sum
from parsph.core.kinds import KIND_FLUID

ETA = 0.01      # eta / h by default ([physics] viscosity_eta): only keeps coincident pairs finite


def no_slip_wall_velocity(pairs, pk, kind, velocity):
    """(n_owned, d) velocities that wall rows carry in the laminar term (Adami, Hu & Adams
    2012): 2 v_w - sum_f v_f W_wf / sum_f W_wf over fluid neighbours f, so that the velocity
    interpolated across the wall face is v_w there (no slip); v_w, the prescribed wall
    velocity, is kept where a wall has no fluid neighbour. Fluid rows: their own velocity.
    kind, velocity: (n_total,), (n_total, d) with ghost rows."""
    n = pairs.n_owned
    a, b = pairs.a, pairs.b
    w = np.where(kind[b] == KIND_FLUID, pk.W, 0.0)
    wsum = np.bincount(a, weights=w, minlength=n)
    vbar = group_sum(pairs, w[:, None] * velocity[b])
    out = velocity[:n].copy()
    wall = (kind[:n] != KIND_FLUID) & (wsum > 0)
    out[wall] = 2.0 * velocity[:n][wall] - vbar[wall] / wsum[wall, None]
    return out


def morris_acceleration(pairs, pk, mass, rho, velocity, nu, h, scale=None, eta=ETA):
    """(n_owned, d) viscous acceleration (m/s^2); velocity (and scale, (n_total,) or None)
    must hold valid ghost rows; eta: eta / h."""
    eta2 = (eta * h) ** 2
    jit = backend.compiled()
    if jit is not None and pairs.x is not None and pk._g is None and pk.wendland is not None:
        # r and g formed per pair: no (P,) array stored (issue 20's 3D memory)
        return jit.morris_wendland(pairs.start, pairs.b, pairs.x, *pk.wendland[:3], mass, rho,
                                   np.ascontiguousarray(velocity), float(nu), eta2,
                                   np.ones(0) if scale is None else np.ascontiguousarray(scale))
    if jit is not None and pairs.x is not None:
        # per pair, without the (P, d) offsets and gradients
        return jit.morris(pairs.start, pairs.b, pk.g, pairs.x, pairs.r, mass, rho,
                          np.ascontiguousarray(velocity), float(nu), eta2,
                          np.ones(0) if scale is None else np.ascontiguousarray(scale))
    a, b = pairs.a, pairs.b
    rdotg = (pairs.rab * pk.gradW).sum(axis=1)
    coef = mass[b] * nu * (rho[a] + rho[b]) / (rho[a] * rho[b]) * rdotg / (pairs.r ** 2 + eta2)
    if scale is not None:
        coef = coef * 0.5 * (scale[a] + scale[b])
    return group_sum(pairs, coef[:, None] * (velocity[a] - velocity[b]))


def stiffness(kernel, support, dim, eta=ETA, nk=16):
    """sigma_max dx^2: the largest decay rate of the laminar term on the uniform lattice, in
    units of nu / dx^2 (dimensionless). kernel: a parsph.core.kernels.Kernel; support: h / dx;
    eta: eta / h.

    Applied to v = e^{i k.x} the term is -nu sigma(k) v with
    sigma(k) = -2 sum_j V r_j W'(r_j) / (r_j^2 + eta^2) (1 - cos k.r_j), V = dx^d (the
    symbol of benchmarks/viscous_symbol.py), largest at the lattice's shortest waves; the
    maximum is taken over the Brillouin zone [0, pi]^d in units of 1/dx (nk + 1 points a side).
    """
    import itertools
    H = float(support)
    R = int(np.ceil(H))
    pts = np.array([q for q in itertools.product(range(-R, R + 1), repeat=dim) if any(q)], float)
    r = np.linalg.norm(pts, axis=1)
    pts, r = pts[r < H], r[r < H]
    c = -2.0 * r * kernel.derivative(r, H, dim) / (r * r + (eta * H) ** 2)
    ks = np.array(list(itertools.product(np.linspace(0.0, np.pi, nk + 1), repeat=dim)))
    return float(((1.0 - np.cos(ks @ pts.T)) @ c).max())


def step_limit(nu, dx, kernel, support, dim, eta=ETA):
    """The largest time step (s) the leapfrog keeps the laminar term's fastest mode
    monotone at, with a factor 2 to spare for the walls: 1 / (nu sigma_max).

    The kick-drift-kick applies the term at v_n and again at v_{n+1/2}: a mode decaying at
    rate lambda = nu sigma is multiplied by (1 - dt lambda / 2)^2 per step, stable for
    dt lambda < 4 and monotone for dt lambda < 2. A wall row carries the mirrored no-slip
    velocity 2 v_w - v_f (no_slip_wall_velocity), which can double the operator on the fluid
    next to it; dt = 1/lambda_max keeps that inside the monotone range (docs/theory.md,
    "Viscosity": the viscous step bound)."""
    return dx * dx / (nu * stiffness(kernel, support, dim, eta))


def trace_scale(pairs, pk, mass, rho, dim):
    """s_i = d / (div r)_i (owned, (n_owned,)): the factor that makes the laminar term's
    second moment have the trace of the continuum's where the arrangement is strained or
    disordered (1 - 3e-3 on the perfect lattice of Wendland C2, support 3 dx)."""
    return dim / divergence_of_position(pairs, pk, mass, rho)


def monaghan_acceleration(pairs, pk, mass, rho, velocity, alpha, c, h):
    """(n_owned, d) artificial viscosity of Monaghan (1992), alpha term only:

        a_i += -sum_j m_j Pi_ij grad_i W_ij,  Pi_ij = -alpha c mu_ij / rho_bar_ij  (v_ij . r_ij < 0),
        mu_ij = h_s v_ij . r_ij / (r_ij^2 + 0.01 h_s^2),

    h_s = h/2 the smoothing length of a kernel with support h; 0 for receding pairs.
    Antisymmetric in the pair (momentum kept); dissipates E. Its shear viscosity is about
    alpha c h_s / (2 (d + 2)) (m^2/s), so it vanishes at first order as h -> 0.
    """
    hs = 0.5 * h
    jit = backend.compiled()
    if jit is not None and pairs.x is not None:
        # per pair, without the (P, d) temporaries of the numpy form (in 3D at 5e5 particles
        # per rank they are GBs: issue 20)
        return jit.monaghan(pairs.start, pairs.b, pk.g, pairs.x, pairs.r, velocity, mass, rho, alpha * c, hs)
    a, b = pairs.a, pairs.b
    vr = ((velocity[a] - velocity[b]) * pairs.rab).sum(axis=1)
    mu = np.minimum(hs * vr / (pairs.r ** 2 + 0.01 * hs * hs), 0.0)
    pi = -alpha * c * mu / (0.5 * (rho[a] + rho[b]))
    return group_sum(pairs, (-mass[b] * pi)[:, None] * pk.gradW)


def wall_normal_viscosity(pairs, pk, kind, mass, rho, velocity, alpha, c, h):
    """(n_owned, d) the artificial viscosity of the fluid-wall pairs on the wall-normal
    approach only ([walls] slip = "free_damped"; docs/theory.md, "Free slip with a normal
    damping"): with n_i the unit vector along sum_w V_w grad_i W_iw over fluid i's wall
    neighbours w, Monaghan's pair term with v_iw . r_iw replaced by (v_iw . n_i)(r_iw . n_i)
    and grad_i W_iw by (n_i . grad_i W_iw) n_i. A tangential slide feels nothing; the power on
    the fluid relative to the walls, sum v_iw . a_i m_i, is -(...)(v_iw . n_i)^2 <= 0.
    Wall rows and fluid without wall neighbours get 0. kind, mass, rho, velocity: with
    ghost rows."""
    n = pairs.n_owned
    out = np.zeros((n, velocity.shape[1]))
    a_all, b_all = pairs.a, pairs.b
    k = np.nonzero((kind[a_all] == KIND_FLUID) & (kind[b_all] != KIND_FLUID))[0]
    if len(k) == 0:
        return out
    a, b = a_all[k], b_all[k]
    rab = pairs.offsets(k)
    g = pk.g[k]                                  # grad_a W = g r_ab
    towards = _group_rows(a, (mass[b] / rho[b] * g)[:, None] * rab, n)
    size = np.sqrt((towards * towards).sum(axis=1))
    unit = np.divide(towards, size[:, None], out=np.zeros_like(towards), where=size[:, None] > 0)
    na = unit[a]
    vn = ((velocity[a] - velocity[b]) * na).sum(axis=1)
    rn = (rab * na).sum(axis=1)
    hs = 0.5 * h
    mu = np.minimum(hs * vn * rn / (pairs.r[k] ** 2 + 0.01 * hs * hs), 0.0)
    pi = -alpha * c * mu / (0.5 * (rho[a] + rho[b]))
    return _group_rows(a, (-mass[b] * pi * g * rn)[:, None] * na, n)


def _group_rows(a, values, n):
    """(n, k) sums of the (m, k) values over their rows a (m,): a subset of the pairs."""
    return np.stack([np.bincount(a, weights=values[:, q], minlength=n) for q in range(values.shape[1])], axis=1)
