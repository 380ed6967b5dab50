"""Halo (ghost) exchange plans: which owned particles are ghosts where, and the updates.

A plan is built once per neighbour-list rebuild (Distributor.build_halo) and reused for
every field: positions (with the periodic image shift added), p, Z, rho... Messages go
point-to-point to the neighbour ranks only, as numpy buffers (no pickling).
"""
import itertools

import numpy as np
from mpi4py import MPI

from parsph.profiling import phase

_TAG_FWD = 7101
_TAG_REV = 7102
_EPOCHS = itertools.count(1)     # rebuild epochs: one per ghost layout made in this process


class Halo:
    """Ghost exchange plan of one rank.

    send_idx: (ns,) owned indices to send, grouped by destination rank in rank order;
    send_shift: (ns, d) periodic image shift added to positions sent;
    send_counts, recv_counts: (P,) entries to / from each rank; ghosts are stored after the
    owned particles in order of source rank, then in the source's send order.
    """

    def __init__(self, comm, n_owned, send_idx, send_shift, send_counts, recv_counts):
        self.comm = comm
        # the rebuild epoch: what caches of "the same rows as last time" compare (a new
        # layout, a new epoch; every rank rebuilds at the same step, so epochs agree in
        # meaning across ranks)
        self.epoch = next(_EPOCHS)
        # the owned rows' epoch: the layout's own unless the rebuild that made it kept every
        # rank's owned particles in the same order (Simulation carries it over then); what
        # the closure's AMG set-up is bound to (it sees the owned rows only)
        self.rows_epoch = self.epoch
        self.n_owned = int(n_owned)
        self.send_idx = np.asarray(send_idx, dtype=np.int64)
        self.send_shift = np.asarray(send_shift, dtype=float)
        self.send_counts = np.asarray(send_counts, dtype=np.int64)
        self.recv_counts = np.asarray(recv_counts, dtype=np.int64)
        self.send_off = np.concatenate([[0], np.cumsum(self.send_counts)])
        self.recv_off = np.concatenate([[0], np.cumsum(self.recv_counts)])
        self.n_ghost = int(self.recv_off[-1])
        me = comm.rank
        self.dests = [r for r in np.flatnonzero(self.send_counts) if r != me]
        self.sources = [r for r in np.flatnonzero(self.recv_counts) if r != me]
        # traffic of update(): rows to other ranks (periodic images of one's own are copies)
        self.remote_rows = int(self.send_counts.sum() - self.send_counts[me])
        self.updates, self.bytes_sent = 0, 0

    @property
    def n_total(self):
        return self.n_owned + self.n_ghost

    @property
    def neighbour_ranks(self):
        """Ranks (other than this one) that this rank exchanges ghosts with."""
        return sorted(set(self.dests) | set(self.sources))

    def _exchange(self, sendbuf, recvbuf, soff, roff, dests, sources, tag):
        """Point-to-point: rows soff[r]:soff[r+1] of sendbuf go to rank r, into roff rows."""
        comm, me = self.comm, self.comm.rank
        reqs = [comm.Irecv(recvbuf[roff[r]:roff[r + 1]], source=r, tag=tag) for r in sources]
        reqs += [comm.Isend(sendbuf[soff[r]:soff[r + 1]], dest=r, tag=tag) for r in dests]
        recvbuf[roff[me]:roff[me + 1]] = sendbuf[soff[me]:soff[me + 1]]
        MPI.Request.Waitall(reqs)

    def update(self, a, shift=False):
        """Fill the ghost rows a[n_owned:] from their owners, in place; returns a.

        a: (n_owned + n_ghost, ...) array; shift=True adds the periodic image shift
        (for positions, (n, d)).
        """
        with phase("halo"):
            return self._update(a, shift)

    def _update(self, a, shift):
        sendbuf = np.ascontiguousarray(a[self.send_idx])
        if shift:
            sendbuf += self.send_shift
        self.updates += 1
        self.bytes_sent += self.remote_rows * (sendbuf.nbytes // max(len(sendbuf), 1))
        recvbuf = np.empty((self.n_ghost,) + a.shape[1:], dtype=a.dtype)
        self._exchange(sendbuf, recvbuf, self.send_off, self.recv_off, self.dests, self.sources, _TAG_FWD)
        a[self.n_owned:] = recvbuf
        return a

    def reverse_add(self, a):
        """Add every ghost row a[n_owned:] into its owner's row, in place; returns a.

        The transpose of update(): for quantities accumulated on ghosts (e.g. pair sums
        computed from the ghost side).
        """
        sendbuf = np.ascontiguousarray(a[self.n_owned:])
        recvbuf = np.empty((len(self.send_idx),) + a.shape[1:], dtype=a.dtype)
        self._exchange(sendbuf, recvbuf, self.recv_off, self.send_off, self.sources, self.dests, _TAG_REV)
        np.add.at(a, self.send_idx, recvbuf)
        return a

    def extend(self, a, shift=False):
        """A new (n_owned + n_ghost, ...) array: a's owned rows, then the ghosts filled."""
        out = np.empty((self.n_total,) + a.shape[1:], dtype=a.dtype)
        out[:self.n_owned] = a[:self.n_owned]
        return self.update(out, shift=shift)
