"""`Distributor`: the one object that knows the parallel layout of the particles."""
import itertools

import numpy as np
from mpi4py import MPI
from scipy.spatial import cKDTree

from parsph.parallel.halo import Halo
from parsph.parallel.rcb import build_rcb

_TAG_BUILD = 7201
_TAG_KEEP = 7202


def _mpi_type(dtype):
    return MPI._typedict[np.dtype(dtype).char]


def alltoallv_rows(comm, a, send_counts, recv_counts):
    """Exchange rows of `a` (sorted by destination) with MPI Alltoallv; returns the rows received."""
    a = np.ascontiguousarray(a)
    per_row = int(np.prod(a.shape[1:], dtype=np.int64))
    sc = np.asarray(send_counts, dtype=np.int64) * per_row
    rc = np.asarray(recv_counts, dtype=np.int64) * per_row
    sd = np.concatenate([[0], np.cumsum(sc)[:-1]])
    rd = np.concatenate([[0], np.cumsum(rc)[:-1]])
    out = np.empty((int(recv_counts.sum()),) + a.shape[1:], dtype=a.dtype)
    t = _mpi_type(a.dtype)
    comm.Alltoallv([a.reshape(-1), (sc, sd), t], [out.reshape(-1), (rc, rd), t])
    return out


def _box_distance(x, lo, hi):
    """Euclidean distance from points x (n, d) to the box [lo, hi] (0 inside)."""
    g = np.maximum(lo - x, 0.0) + np.maximum(x - hi, 0.0)
    return np.sqrt((g * g).sum(axis=-1))


class Distributor:
    """Parallel layout: bisection tree, migration, ghosts and id-ordered blocks.

    comm: the communicator (passed in, never a global); lower, upper: (d,) domain box in m;
    periodic: (d,) bools. Particle data is a dict of arrays whose first axis is the
    particle; it must hold an int64 "id" (persistent global id) and a float "position" (n, d).
    """

    def __init__(self, comm, lower, upper, periodic):
        self.comm = comm
        self.rank, self.size = comm.rank, comm.size
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.dim = len(self.lower)
        self.periodic = np.asarray(periodic, dtype=bool)
        self.length = self.upper - self.lower
        self.tree = None

    # -- layout -----------------------------------------------------------------------
    def partition(self, x_owned, weights=None):
        """(Re)build the bisection tree from the owned positions of all ranks (collective)."""
        x_owned = self.wrap(np.asarray(x_owned, dtype=float).reshape(-1, self.dim))
        w = np.ones(len(x_owned)) if weights is None else np.asarray(weights, float)
        self.tree = build_rcb(self.comm, x_owned, w, self.lower, self.upper)
        return self.tree

    @property
    def boxes(self):
        """(P, 2, d) each rank's box."""
        return self.tree.boxes

    def wrap(self, x):
        """Positions mapped into the box along periodic axes (a copy)."""
        x = np.array(x, dtype=float)
        for a in np.flatnonzero(self.periodic):
            lo, L = self.lower[a], self.length[a]
            x[:, a] = lo + np.mod(x[:, a] - lo, L)
            x[x[:, a] >= lo + L, a] -= L   # np.mod can round up to L
        return x

    def owner_of(self, x):
        """Owning rank of each (wrapped) position (n, d)."""
        return self.tree.owner_of(self.wrap(x))

    # -- moving particles --------------------------------------------------------------
    def exchange(self, data, dest):
        """Send each particle (row of every array in `data`) to rank dest[i] (collective).

        Returns the received dict, sorted by id so that the local order is deterministic.
        """
        dest = np.asarray(dest, dtype=np.int64)
        order = np.argsort(dest, kind="stable")
        send_counts = np.bincount(dest, minlength=self.size).astype(np.int64)
        recv_counts = np.empty_like(send_counts)
        self.comm.Alltoall(send_counts, recv_counts)
        out = {k: alltoallv_rows(self.comm, v[order], send_counts, recv_counts) for k, v in sorted(data.items())}
        by_id = np.argsort(out["id"], kind="stable")
        return {k: v[by_id] for k, v in out.items()}

    def migrate(self, data):
        """Send owned particles to the ranks whose boxes hold them; positions wrapped."""
        data = dict(data)
        data["position"] = self.wrap(data["position"])
        return self.exchange(data, self.tree.owner_of(data["position"]))

    def id_block(self, n_global):
        """[start, stop) of the global ids this rank holds in id-ordered output."""
        r, P = self.rank, self.size
        return (r * n_global) // P, ((r + 1) * n_global) // P

    def to_id_blocks(self, data, n_global):
        """Redistribute so that rank r holds ids [r N / P, (r+1) N / P) in order (ids 0..N-1)."""
        starts = (np.arange(self.size, dtype=np.int64) * n_global) // self.size
        dest = np.searchsorted(starts, data["id"], side="right") - 1
        return self.exchange(data, dest)

    # -- ghosts -----------------------------------------------------------------------
    def _shifts(self):
        """All periodic image shifts (k, d): 0 or +-L on periodic axes."""
        choices = [(-1, 0, 1) if p else (0,) for p in self.periodic]
        return np.array(list(itertools.product(*choices)), dtype=float) * self.length

    def build_halo(self, x_owned, width):
        """Plan the ghosts of every rank: each particle (or periodic image) closer than
        `width` (m) to one of the rank's owned particles (collective).

        x_owned: (n, d) owned positions (wrapped, i.e. after migrate). Requires width <= the
        periodic lengths so that one image per direction suffices. Returns a Halo.
        """
        comm, P, me, d = self.comm, self.size, self.rank, self.dim
        x = np.asarray(x_owned, dtype=float).reshape(-1, d)
        if np.any(width > self.length[self.periodic]):
            raise ValueError(f"ghost width {width} exceeds a periodic length {self.length[self.periodic]}")
        # bounding boxes of every rank's owned particles (empty rank: an empty box)
        bb = np.empty((2, d))
        if len(x):
            bb[0], bb[1] = x.min(axis=0), x.max(axis=0)
        else:
            bb[0], bb[1] = np.inf, -np.inf
        allbb = np.empty((P, 2, d))
        comm.Allgather(bb, allbb)
        shifts = self._shifts()
        # candidates: (rank, shift) whose box comes within width of my shifted box
        cand_idx, cand_shift, cand_rank = [], [], []
        if len(x):
            for r in range(P):
                if not np.all(np.isfinite(allbb[r])):
                    continue
                for s in shifts:
                    if r == me and not np.any(s):
                        continue
                    g = np.maximum(allbb[r, 0] - (bb[1] + s), 0) + np.maximum((bb[0] + s) - allbb[r, 1], 0)
                    if np.sqrt((g * g).sum()) >= width:
                        continue
                    near = np.flatnonzero(_box_distance(x + s, allbb[r, 0], allbb[r, 1]) < width)
                    if near.size:
                        cand_idx.append(near)
                        cand_shift.append(np.broadcast_to(s, (near.size, d)))
                        cand_rank.append(np.full(near.size, r))
        if cand_idx:
            ci, cs, cr = np.concatenate(cand_idx), np.concatenate(cand_shift), np.concatenate(cand_rank)
        else:
            ci, cs, cr = np.zeros(0, np.int64), np.zeros((0, d)), np.zeros(0, np.int64)
        order = np.lexsort((ci, cr))        # by destination, then by owned index
        ci, cs, cr = ci[order], cs[order], cr[order]
        sc = np.bincount(cr, minlength=P).astype(np.int64)
        rc = np.empty_like(sc)
        comm.Alltoall(sc, rc)
        trial = Halo(comm, len(x), ci, cs, sc, rc)
        # ship candidate positions, keep those within width of an owned particle, and tell
        # the senders which ones were kept
        ghost_x = trial.extend(x, shift=True)[len(x):]
        keep = np.zeros(trial.n_ghost, dtype=np.int8)
        if len(x) and trial.n_ghost:
            dist, _ = cKDTree(x).query(ghost_x, k=1, distance_upper_bound=width)
            keep = (dist < width).astype(np.int8)
        kept_by_sender = np.zeros(len(ci), dtype=np.int8)
        trial._exchange(keep, kept_by_sender, trial.recv_off, trial.send_off, trial.sources, trial.dests, _TAG_KEEP)
        k = kept_by_sender.astype(bool)
        ci, cs, cr = ci[k], cs[k], cr[k]
        sc = np.bincount(cr, minlength=P).astype(np.int64)
        rc = np.empty_like(sc)
        comm.Alltoall(sc, rc)
        return Halo(comm, len(x), ci, cs, sc, rc)

    def with_ghosts(self, owned, width):
        """(owned + ghost arrays, Halo): the ghost layer `width` (m) deep of the owned arrays
        (dict of (n, ...) arrays with "position"), built and filled in one call (collective).
        The one way the time loop, the test set-ups and the benchmarks make ghosts."""
        halo = self.build_halo(owned["position"], width)
        return self.add_ghosts(owned, halo), halo

    def add_ghosts(self, data, halo):
        """Owned data (dict) -> owned + ghost data; positions get their image shift."""
        return {k: halo.extend(v, shift=(k == "position")) for k, v in data.items()}
