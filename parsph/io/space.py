"""Writes that cannot fail half-way: free space checked collectively before a write, and a
write that fails anyway (another process filled the disk) cleaned up and reported on every
rank as one OutputError (exit status 5), never a traceback or a hang inside MPI-IO.

A collective HDF5 write that runs out of space can leave the MPI-IO layer of some ranks
waiting for the others (measured: a 2-rank run on a full 2 MiB tmpfs hung), so the check
comes first and the try/except is the second line.
"""
import os

import numpy as np

from parsph.errors import OutputError

# HDF5 metadata (superblock, object headers, one chunk of attributes) per file, and the
# margin kept free beyond what a write needs (a file system near 100 % fragments)
FILE_OVERHEAD = 16 * 1024
RESERVE = 256 * 1024


def free_bytes(directory):
    """Bytes the calling process may still write under `directory` (statvfs f_bavail)."""
    st = os.statvfs(directory)
    return st.f_bavail * st.f_frsize


def rows_bytes(n_rows, arrays):
    """Bytes of n_rows rows of each array in `arrays` (dict of (n, ...) arrays: dtype and row shape)."""
    return int(sum(n_rows * np.dtype(a.dtype).itemsize * int(np.prod(a.shape[1:], dtype=np.int64))
                   for a in arrays.values()))


def _summary(nbytes):
    for unit, size in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= size:
            return f"{nbytes / size:.3g} {unit}"
    return f"{int(nbytes)} B"


def ensure_space(comm, directory, needed, what, hint=""):
    """Collective: OutputError on every rank unless `directory` has `needed` bytes (plus a
    reserve) free, as rank 0 sees it."""
    problem = None
    if comm.rank == 0:
        try:
            free = free_bytes(directory)
            if free < needed + RESERVE:
                problem = (f"{directory}: no space left for {what} (it needs about {_summary(needed)} and "
                           f"{_summary(RESERVE)} kept free; {_summary(free)} free)")
        except OSError as exc:
            problem = f"{directory}: cannot check the free space for {what} ({exc.strerror or exc})"
    problem = comm.bcast(problem, root=0)
    if problem:
        raise OutputError(problem + (f"; {hint}" if hint else ""))


def agree(comm, error, what, directory, tmp=None, hint=""):
    """Collective: if any rank's `error` (an exception or None) is set, remove the temporary
    file `tmp` (rank 0) and raise one OutputError on every rank naming the directory and the
    write; otherwise return. Every rank must call it after the write it guards."""
    text = f"{type(error).__name__}: {error}" if error is not None else None
    texts = comm.allgather(text)
    failed = [t for t in texts if t]
    if not failed:
        return
    if comm.rank == 0 and tmp and os.path.exists(tmp):
        try:
            os.remove(tmp)
        except OSError:
            pass
    comm.Barrier()
    first = failed[0].splitlines()[0]
    if "errno = 28" in failed[0] or "No space left" in failed[0]:
        first = "no space left on the device"
    raise OutputError(f"{directory}: writing {what} failed ({first[:300]})" + (f"; {hint}" if hint else ""))


HINT = ("every output step the XDMF index names is complete; free space, then continue with --restart "
        "from the last checkpoint")


def on_rank0(comm, fn, what, directory, tmp=None):
    """Collective: fn() on rank 0 (a write only rank 0 does); an exception there becomes one
    OutputError on every rank (agree). Returns fn's result on rank 0, None elsewhere."""
    out, err = None, None
    if comm.rank == 0:
        try:
            out = fn()
        except Exception as exc:          # OSError, h5py's RuntimeError: the write failed
            err = exc
    agree(comm, err, what, directory, tmp, HINT)
    return out
