"""Build the initial particles of a case, in parallel and independent of the rank count.

Every rank generates a contiguous slice of the global ids; positions follow from the id
(lattice index), so the same case gives the same particles on any number of ranks.
"""
import numpy as np

from parsph.case.case import WallBlock
from parsph.fields import expression_values, hydrostatic_pressure, hydrostatic_surface, pressure_field, velocity_field
from parsph.particles import KIND_FLUID, KIND_MOVING_WALL, KIND_WALL, Particles
from parsph.wall_motion import WallMotion


def block_shape(case, block):
    """Lattice points per axis of a fluid block (cell-centred, spacing dx)."""
    dx = case.particles.spacing
    return tuple(int(np.floor((u - l) / dx + 1e-9)) for l, u in zip(block.lower, block.upper))


def block_points(case, block):
    """(k, d) lattice indices of a block's particles in id order, or None for a full box
    (then the index follows from the id by unravelling, without listing the block)."""
    if getattr(block, "shape", "box") == "box":
        return None
    shape = block_shape(case, block)
    idx = np.stack(np.unravel_index(np.arange(int(np.prod(shape))), shape), axis=1)
    # the ellipsoid inscribed in the block, tested at the lattice points (cell centres)
    q = ((idx + 0.5) / np.asarray(shape) - 0.5) * 2.0
    return idx[(q ** 2).sum(axis=1) <= 1.0]


def block_count(case, block):
    if getattr(block, "points", None) is not None:
        return len(block.points)
    pts = block_points(case, block)
    return int(np.prod(block_shape(case, block))) if pts is None else len(pts)


def count_particles(case):
    """Total number of particles of the scene (fluid and walls)."""
    return int(sum(block_count(case, b) for b in case.fluid + case.walls.blocks))


def hash_uniform(seed, ids, stream):
    """Uniform [0, 1) numbers from (seed, id, stream) by splitmix64: rank-independent noise."""
    with np.errstate(over="ignore"):
        z = (np.asarray(ids, np.uint64) * np.uint64(0x9E3779B97F4A7C15)
             + np.uint64(seed) * np.uint64(0xD1B54A32D192ED03) + np.uint64(stream) * np.uint64(0x94D049BB133111EB))
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.float64) / float(2 ** 53)


def solenoidal_displacement(seed, idx, shape, wrap):
    """(n, d) displacements, in units of the spacing, that are the discrete curl of random
    potentials on the lattice's cell corners (a stream function in 2D, a vector potential in
    3D, each uniform in [-1, 1] from (seed, corner id)): divergence-free at every wave length
    the lattice resolves, so that the start off the lattice makes no long-wave volume error
    for the closure to answer with pressure (docs/theory.md, "The start off the lattice").
    idx: (n, d) lattice indices; shape: the block's points per axis; wrap: per axis, whether
    the corners wrap around (a block spanning a periodic axis), so the field is periodic too."""
    import itertools
    idx = np.asarray(idx, np.int64)
    n, d = idx.shape
    cshape = tuple(s if w else s + 1 for s, w in zip(shape, wrap))
    comps = 1 if d == 2 else 3
    grad = np.zeros((n, comps, d))          # d(potential component)/d(axis), per particle
    for corner in itertools.product((0, 1), repeat=d):
        c = idx + np.asarray(corner)
        for a in range(d):
            if wrap[a]:
                c[:, a] %= shape[a]
        cid = np.ravel_multi_index(tuple(c.T), cshape)
        for k in range(comps):
            psi = 2.0 * hash_uniform(seed, cid, 101 + k) - 1.0
            for a in range(d):
                grad[:, k, a] += (1.0 if corner[a] else -1.0) * psi
    grad /= 2 ** (d - 1)
    if d == 2:
        return np.stack([grad[:, 0, 1], -grad[:, 0, 0]], axis=1)
    return np.stack([grad[:, 2, 1] - grad[:, 1, 2], grad[:, 0, 2] - grad[:, 2, 0], grad[:, 1, 0] - grad[:, 0, 1]], axis=1)


def _wraps(case, block):
    """Per axis: the block spans a periodic axis of the domain."""
    dx = case.particles.spacing
    return tuple(bool(per) and abs(bl - dl) < 0.5 * dx and abs(bu - du) < 0.5 * dx
                 for per, bl, bu, dl, du in zip(case.domain.periodic, block.lower, block.upper,
                                                 case.domain.lower, case.domain.upper))


def _hydrostatic_surface(case):
    """The surface point of the hydrostatic initial pressure: the upper corner, along -g,
    of the highest fluid block that asks for it (None if none does)."""
    blocks = [(b.lower, b.upper) for b in case.fluid if b.pressure == "hydrostatic"]
    return hydrostatic_surface(blocks, case.physics.gravity)[0] if blocks else None


def _hydrostatic(case, x):
    return hydrostatic_pressure(x, case.physics.rho0, case.physics.gravity, _hydrostatic_surface(case))


def generate_particles(case, comm):
    """This rank's slice of the scene's particles (not yet partitioned): a Particles."""
    d, dx = case.dimension, case.particles.spacing
    n_total = count_particles(case)
    start, stop = (comm.rank * n_total) // comm.size, ((comm.rank + 1) * n_total) // comm.size
    ids, pos, vel, prs, kinds = [], [], [], [], []
    offset = 0
    for b in case.fluid + case.walls.blocks:
        wall = isinstance(b, WallBlock)
        meshed = wall and b.points is not None
        shape = block_shape(case, b)
        pts = None if meshed else block_points(case, b)
        nb = block_count(case, b)
        lo, hi = max(start, offset), min(stop, offset + nb)
        if hi > lo:
            gid = np.arange(lo, hi, dtype=np.int64)
            if meshed:
                x = b.points[gid - offset].copy()
            else:
                idx = (np.stack(np.unravel_index(gid - offset, shape), axis=1) if pts is None
                       else pts[gid - offset])
                x = np.asarray(b.lower) + (idx + 0.5) * dx
            if wall:
                v = np.tile(np.asarray(b.velocity, float), (len(x), 1))
                hydro = _hydrostatic_surface(case) is not None
                pr = _hydrostatic(case, x) if hydro else np.zeros(len(x))
            else:
                if b.disorder > 0 and b.disorder_kind == "solenoidal":
                    x += solenoidal_displacement(b.seed, idx, shape, _wraps(case, b)) * b.disorder * dx
                elif b.disorder > 0:
                    for a in range(d):
                        x[:, a] += (2 * hash_uniform(b.seed, gid, a) - 1) * b.disorder * dx
                values = expression_values(case, x)
                v = velocity_field(b.velocity, x, values)
                pr = (_hydrostatic(case, x) if b.pressure == "hydrostatic"
                      else pressure_field(b.pressure, x, case.physics.rho0, values))
            ids.append(gid)
            pos.append(x)
            vel.append(v)
            prs.append(pr)
            kind = (KIND_MOVING_WALL if b.motion in ("translate", "prescribed") else KIND_WALL) if wall else KIND_FLUID
            kinds.append(np.full(len(x), kind, np.int32))
        offset += nb
    if not ids:
        return Particles.empty(d)
    x = np.concatenate(pos)
    n = len(x)
    out = Particles(dim=d, n_owned=n, id=np.concatenate(ids), kind=np.concatenate(kinds),
                     mass=np.full(n, case.mass), position=x, velocity=np.concatenate(vel),
                     acceleration=np.zeros((n, d)), pressure=np.concatenate(prs),
                     density=np.full(n, case.physics.rho0), volume=np.full(n, case.mass / case.physics.rho0),
                     target=np.full(n, np.nan), surface=np.zeros(n))
    motion = WallMotion.of_case(case)
    if motion is not None:
        motion.place(out, 0.0)
    return out


def estimate_particles(case):
    """The scene's particle count without generating any point (a box block: the product of
    its lattice shape; an ellipsoid: the box times its volume fraction): the count a memory
    check can afford before the scene is built."""
    import math
    n = 0.0
    for b in case.fluid + case.walls.blocks:
        if getattr(b, "points", None) is not None:
            n += len(b.points)
            continue
        box = float(np.prod([max(int(round((hi - lo) / case.particles.spacing)), 1) for lo, hi in zip(b.lower, b.upper)]))
        if getattr(b, "shape", "box") == "ellipsoid":
            box *= math.pi / 4 if case.dimension == 2 else math.pi / 6
        n += box
    return n
