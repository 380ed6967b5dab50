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


def gather_rows(comm, rows, root=0):
    """({name: rows of every rank concatenated in rank order}, (P,) rows per rank) on `root`,
    (None, None) elsewhere: each array moves as a numpy buffer (Gatherv), not pickled.
    rows: {name: (n, ...) array}, the same names, dtypes and trailing shapes on every rank
    (n may be 0)."""
    from mpi4py import MPI
    n = len(next(iter(rows.values()))) if rows else 0
    counts = comm.gather(n, root=root)
    counts = np.array(counts, dtype=np.int64) if comm.rank == root else None
    out = {} if comm.rank == root else None
    for name in sorted(rows):
        a = np.ascontiguousarray(rows[name])
        width = int(np.prod(a.shape[1:])) if a.ndim > 1 else 1
        recv = None
        if comm.rank == root:
            buf = np.empty((int(counts.sum()),) + a.shape[1:], dtype=a.dtype)
            recv = [buf, counts * width, MPI._typedict[a.dtype.char]]
        comm.Gatherv([a, MPI._typedict[a.dtype.char]], recv, root=root)
        if comm.rank == root:
            out[name] = buf
    return (out, counts) if comm.rank == root else (None, None)
