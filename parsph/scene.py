"""Build the initial particles of a case, in parallel and independent of the rank count.

Every rank generates a contiguous slice of the global ids; positions follow from the id
(lattice index), so the same case gives the same particles on any number of ranks.
"""
import numpy as np

from parsph.fields import pressure_field, velocity_field
from parsph.particles import KIND_FLUID, Particles


def block_shape(case, block):
    """Lattice points per axis of a fluid block (cell-centred, spacing dx)."""
    dx = case.spacing
    return tuple(int(np.floor((u - l) / dx + 1e-9)) for l, u in zip(block.lower, block.upper))


def count_particles(case):
    """Total number of particles of the scene."""
    return int(sum(np.prod(block_shape(case, b)) for b in case.fluid))


def hash_uniform(seed, ids, stream):
    """Uniform [0, 1) numbers from (seed, id, stream) by splitmix64: rank-independent noise."""
    with np.errstate(over="ignore"):
        z = (np.asarray(ids, np.uint64) * np.uint64(0x9E3779B97F4A7C15)
             + np.uint64(seed) * np.uint64(0xD1B54A32D192ED03) + np.uint64(stream) * np.uint64(0x94D049BB133111EB))
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.float64) / float(2 ** 53)


def generate_particles(case, comm):
    """This rank's slice of the scene's particles (not yet partitioned): a Particles."""
    d, dx = case.dimension, case.spacing
    n_total = count_particles(case)
    start, stop = (comm.rank * n_total) // comm.size, ((comm.rank + 1) * n_total) // comm.size
    ids, pos, vel, prs = [], [], [], []
    offset = 0
    for b in case.fluid:
        shape = block_shape(case, b)
        nb = int(np.prod(shape))
        lo, hi = max(start, offset), min(stop, offset + nb)
        if hi > lo:
            gid = np.arange(lo, hi, dtype=np.int64)
            idx = np.stack(np.unravel_index(gid - offset, shape), axis=1)
            x = np.asarray(b.lower) + (idx + 0.5) * dx
            if b.disorder > 0:
                for a in range(d):
                    x[:, a] += (2 * hash_uniform(b.seed, gid, a) - 1) * b.disorder * dx
            ids.append(gid)
            pos.append(x)
            vel.append(velocity_field(b.velocity, x))
            prs.append(pressure_field(b.pressure, x, case.rho0))
        offset += nb
    if not ids:
        return Particles.empty(d)
    x = np.concatenate(pos)
    n = len(x)
    return Particles(dim=d, n_owned=n, id=np.concatenate(ids), kind=np.full(n, KIND_FLUID, np.int32),
                     mass=np.full(n, case.mass), position=x, velocity=np.concatenate(vel),
                     acceleration=np.zeros((n, d)), pressure=np.concatenate(prs),
                     density=np.full(n, case.rho0), volume=np.full(n, case.mass / case.rho0))
