"""Reductions over ranks that accept empty local arrays (a rank may own no particles)."""
import numpy as np
from mpi4py import MPI


def allsum(comm, x, axis=0):
    """Sum of `x` over its `axis` and over all ranks; an empty x contributes 0."""
    x = np.asarray(x, dtype=float)
    local = np.array(x.sum(axis=axis if x.ndim else None), dtype=float)
    out = np.empty_like(local)
    comm.Allreduce(local, out, op=MPI.SUM)
    return out if out.ndim else float(out)


def _allext(comm, x, axis, fill, npfun, op):
    x = np.asarray(x, dtype=float)
    if x.shape[axis] if x.ndim else x.size:
        local = npfun(x, axis=axis)
    else:
        shape = list(x.shape)
        del shape[axis]
        local = np.full(shape, fill)
    local = np.array(local, dtype=float)
    out = np.empty_like(local)
    comm.Allreduce(local, out, op=op)
    return out if out.ndim else float(out)


def allmax(comm, x, axis=0):
    """Max over ranks; -inf where every rank is empty."""
    return _allext(comm, x, axis, -np.inf, np.max, MPI.MAX)


def allmin(comm, x, axis=0):
    """Min over ranks; +inf where every rank is empty."""
    return _allext(comm, x, axis, np.inf, np.min, MPI.MIN)
