"""Short-range repulsion of fluid particles by wall particles (no communication).

Monaghan's (1994) boundary force, written as a pair potential so that it enters the
Lagrangian like every other force (docs/theory.md, "No penetration"):

    Phi(r) = D [ ((r0/r)^12 - 1) / 12 - ((r0/r)^4 - 1) / 4 ]     (r < r0, else 0),
    a_i   = -grad_i Phi = D [ (r0/r)^12 - (r0/r)^4 ] r_ij / r_ij^2,

per unit mass of the fluid particle i, for every wall particle j within r0. Phi and its
force vanish at r0, so a fluid particle at or beyond r0 from every wall particle (the rest
state: the first fluid layer sits one spacing from the first wall layer) feels nothing.
The walls' side of the pair is not applied (walls follow their prescription); where they
move, its power is what they put into the scene (repulsion_power).
"""
import numpy as np

from parsph.core import backend
from parsph.core.kinds import KIND_FLUID


def _wall_pairs(pairs, kind, r0):
    a, b = pairs.a, pairs.b
    return np.flatnonzero((kind[a] == KIND_FLUID) & (kind[b] != KIND_FLUID) & (pairs.r < r0) & (pairs.r > 0))


def _compiled(pairs, kind, mass, D, r0):
    jit = backend.compiled()
    if jit is None or pairs.x is None:
        return None
    return jit.wall_repulsion(pairs.start, pairs.b, pairs.r, pairs.x, np.ascontiguousarray(kind == KIND_FLUID),
                              float(D), float(r0), mass)


def repulsion(pairs, kind, D, r0):
    """(n_owned, d) acceleration (m/s^2) of owned fluid particles away from wall particles
    closer than r0 (m); D in m^2/s^2. kind: (n_total,) with ghost rows."""
    got = _compiled(pairs, kind, np.ones(len(kind)), D, r0)     # unit masses: its energy is not read
    if got is not None:
        return got[0]
    k = _wall_pairs(pairs, kind, r0)
    out = np.zeros((pairs.n_owned, pairs.dim))
    if len(k) == 0:
        return out
    r = pairs.r[k]
    q4 = (r0 / r) ** 4
    coef = D * (q4 ** 3 - q4) / (r * r)
    np.add.at(out, pairs.a[k], coef[:, None] * pairs.offsets(k))
    return out


def repulsion_power(pairs, kind, mass, velocity, D, r0):
    """W, this rank: the power the repulsion's reactions on moving walls put into the scene,
    sum over pairs (owned fluid a, wall b) of m_a a_ab . v_b (the reaction on b is -m_a a_ab);
    velocity: (n_total, d) with ghost rows. 0 where the walls stand still."""
    k = _wall_pairs(pairs, kind, r0)
    if len(k) == 0:
        return 0.0
    r = pairs.r[k]
    q4 = (r0 / r) ** 4
    coef = mass[pairs.a[k]] * D * (q4 ** 3 - q4) / (r * r)
    return float((coef[:, None] * pairs.offsets(k) * velocity[pairs.b[k]]).sum())


def repulsion_energy(pairs, kind, mass, D, r0):
    """sum over owned fluid particles of m_i sum_j Phi(r_ij) (J), this rank only."""
    got = _compiled(pairs, kind, mass, D, r0)
    if got is not None:
        return float(got[1])
    k = _wall_pairs(pairs, kind, r0)
    if len(k) == 0:
        return 0.0
    q4 = (r0 / pairs.r[k]) ** 4
    return float((mass[pairs.a[k]] * D * ((q4 ** 3 - 1) / 12 - (q4 - 1) / 4)).sum())


def closest_wall_distance(pairs, kind):
    """(n_owned,) distance (m) from each owned fluid particle to its nearest wall particle
    within the support (inf where there is none, and on walls)."""
    k = _wall_pairs(pairs, kind, np.inf)
    out = np.full(pairs.n_owned, np.inf)
    np.minimum.at(out, pairs.a[k], pairs.r[k])
    return out


def neighbour_flagged(pairs, flag, r_max=np.inf):
    """(n_owned,) bool: some particle closer than r_max (m) to owned particle a, within its
    support, has flag set. flag: (n_total,) bool with ghost rows. Two calls, the first's
    answer extended to the ghosts in between, give "within two supports" (the dry-wall reach
    of models/boundaries.py)."""
    jit = backend.compiled()
    if jit is not None:
        return jit.rows_reaching(pairs.start, pairs.b, pairs.r, np.ascontiguousarray(flag), float(r_max))
    w = flag[pairs.b] & (pairs.r < r_max)
    return np.bincount(pairs.a, weights=w.astype(float), minlength=pairs.n_owned) > 0

