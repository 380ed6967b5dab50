"""Pair search over owned + ghost particles.

Periodic images need no special treatment here: they are ghosts, placed by the halo at
their shifted positions. The pair list is directed and grouped by its first index, which
is always an owned particle; it includes the self pair (a, a).
"""
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from parsph.core import backend


class PairList:
    """Directed pairs (a, b), a owned, b owned or ghost, |r_a - r_b| < h, self pairs included.

    a, b: (P,) int32 (row indices fit: a rank holds far fewer than 2^31 rows), sorted by a
    (then b); rab: (P, d) r_a - r_b (m); r: (P,) distance (m); start: (n_owned + 1,) int64
    offsets of each a's group; self_index: (n_owned,) index of (a, a). x: the (n_total, d)
    positions the pairs were found at; with them, forget_geometry() frees rab and r until
    they are next read, when they are computed again from x (bitwise the same while x is
    unchanged). a (None: not stored) is formed from start when first read: the compiled
    loops walk the rows, so only the numpy code and a few scene terms read it, and the
    default 3D step then holds 4 bytes per pair less.
    """

    def __init__(self, n_owned, n_total, a, b, rab, r, start, self_index, x=None):
        self.n_owned, self.n_total = int(n_owned), int(n_total)
        self._a, self.b, self.start, self.self_index = a, b, start, self_index
        self._rab, self._r, self.x = rab, r, x

    @property
    def a(self):
        if self._a is None:
            jit = backend.compiled()
            self._a = (jit.row_index(self.start) if jit is not None else
                       np.repeat(np.arange(self.n_owned, dtype=np.int32), np.diff(self.start)))
        return self._a

    @property
    def rab(self):
        if self._rab is None:
            self._rab = self.x[self.a] - self.x[self.b]
        return self._rab

    @property
    def r(self):
        if self._r is None:
            jit = backend.compiled()
            self._r = (jit.distances(self.x, self.start, self.b) if jit is not None else
                       np.sqrt((self.rab * self.rab).sum(axis=1)))
        return self._r

    @property
    def dim(self):
        return (self.x if self.x is not None else self.rab).shape[1]

    def offsets(self, k):
        """r_a - r_b of the pairs k (an index array), without forming all of rab."""
        if self._rab is not None or self.x is None:
            return self.rab[k]
        return self.x[self.a[k]] - self.x[self.b[k]]

    def forget_geometry(self):
        """Free rab (P, d), r (P,) and a (P,) while a phase that reads none of them runs (the
        closure); they are formed again from the positions and rows when next read, by the
        arithmetic that made them (bitwise the same). A no-op without the positions."""
        if self.x is not None:
            self._rab = self._r = self._a = None

    def __len__(self):
        return len(self.a)


@dataclass
class CandidateList:
    """Verlet candidates: the pairs within a radius above h (h + skin) as rows and columns
    only, 4 bytes per pair; within() computes the distances from the current positions.

    start: (n_owned + 1,) int64 row offsets; b: (P,) int32 columns (owned or ghost rows).
    """

    n_owned: int
    n_total: int
    start: np.ndarray
    b: np.ndarray

    def __len__(self):
        return len(self.b)


def find_candidates(x, n_owned, radius):
    """The CandidateList of all pairs within `radius` of the owned particles; x: (n_total, d) (m)."""
    x = np.asarray(x, dtype=float)
    jit = backend.compiled()
    if jit is not None and n_owned:
        start, b = jit.find_rows(np.ascontiguousarray(x), int(n_owned), float(radius))
        return CandidateList(int(n_owned), len(x), start, b)
    pairs = find_pairs(x, n_owned, radius)
    return CandidateList(int(n_owned), len(x), pairs.start, pairs.b)


def find_pairs(x, n_owned, h):
    """All directed pairs within h of the owned particles. x: (n_total, d) positions (m)."""
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n_owned == 0:
        z = np.zeros(0, np.int32)
        return PairList(0, n, z, z.copy(), np.zeros((0, x.shape[1])), np.zeros(0), np.zeros(1, np.int64),
                        np.zeros(0, np.int64), np.ascontiguousarray(x))
    jit = backend.compiled()
    if jit is not None:
        # cell list, rows sorted as they are filled (no global sort)
        x = np.ascontiguousarray(x)
        b, r, start = jit.find_pairs(x, int(n_owned), float(h))
        return PairList(n_owned, n, None, b, None, r, start, jit.self_pairs(start, b), x)
    und = cKDTree(x).query_pairs(h, output_type="ndarray")   # i < j, distance <= h
    i, j = und[:, 0], und[:, 1]
    own_i, own_j = i < n_owned, j < n_owned
    selfs = np.arange(n_owned, dtype=np.int64)
    a = np.concatenate([i[own_i], j[own_j], selfs]).astype(np.int32)
    b = np.concatenate([j[own_i], i[own_j], selfs]).astype(np.int32)
    rab = x[a] - x[b]
    r = np.sqrt((rab * rab).sum(axis=1))
    keep = r < h          # W vanishes at r = h; drop those so every pair has W > 0
    a, b, rab, r = a[keep], b[keep], rab[keep], r[keep]
    order = np.lexsort((b, a))
    a, b, rab, r = a[order], b[order], rab[order], r[order]
    start = np.searchsorted(a, np.arange(n_owned + 1))
    self_index = np.flatnonzero(a == b)
    return PairList(n_owned, n, a, b, rab, r, start, self_index, x)


def within(cand, x, h):
    """The pairs of `cand` (a CandidateList or PairList found with a radius above h, e.g. h + a Verlet skin)
    closer than h at positions x (n_total, d): a PairList as find_pairs(x, n_owned, h)
    would give, provided no particle moved more than half the skin since `cand` was found.
    Row order and, within rows, the order of `cand` are kept."""
    x = np.asarray(x, dtype=float)
    jit = backend.compiled()
    if jit is not None:
        x = np.ascontiguousarray(x)
        b, r, start = jit.within(x, cand.start, cand.b, float(h))
        # a and the offsets formed where they are read (PairList.a, PairList.rab)
        return PairList(cand.n_owned, cand.n_total, None, b, None, r, start, jit.self_pairs(start, b), x)
    ca = np.repeat(np.arange(cand.n_owned, dtype=np.int32), np.diff(cand.start))
    rab = x[ca] - x[cand.b]
    r = np.sqrt((rab * rab).sum(axis=1))
    keep = r < h
    a, b, rab, r = ca[keep], cand.b[keep], rab[keep], r[keep]
    start = np.searchsorted(a, np.arange(cand.n_owned + 1))
    return PairList(cand.n_owned, cand.n_total, a, b, rab, r, start, np.flatnonzero(a == b), x)


def row_order(pairs, keys):
    """Permutation of the pairs that sorts each owned row by keys (P,) (e.g. global column
    numbers for a CSR matrix); rows stay in order."""
    jit = backend.compiled()
    if jit is not None:
        return jit.row_sort(pairs.start, np.asarray(keys))
    return np.lexsort((keys, pairs.a))
