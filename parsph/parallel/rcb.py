"""Recursive coordinate bisection over any number of ranks (not only powers of two).

The tree is built collectively from the particles every rank owns; afterwards it is a
small replicated structure (2P-1 nodes) that maps any point to its owner and gives each
rank an axis-aligned box. The boxes tile the domain box, so every point has exactly one
owner, particles outside a non-periodic box included (they go to the nearest leaf).
"""
from dataclasses import dataclass

import numpy as np
from mpi4py import MPI

_BISECT_ITERS = 64


@dataclass
class RCBTree:
    """Replicated bisection tree.

    axis, cut: (nodes,) split axis and coordinate of internal nodes (-1, nan at leaves);
    left, right: (nodes,) child indices (-1 at leaves); rank: (nodes,) owning rank at
    leaves (-1 elsewhere); boxes: (P, 2, d) lower/upper corner of each rank's box.
    """

    axis: np.ndarray
    cut: np.ndarray
    left: np.ndarray
    right: np.ndarray
    rank: np.ndarray
    boxes: np.ndarray

    def owner_of(self, x):
        """Owning rank of each point; x: (n, d) -> (n,) int."""
        node = np.zeros(len(x), dtype=np.int64)
        active = np.flatnonzero(self.left[node] >= 0)
        while active.size:
            nd = node[active]
            go_left = x[active, self.axis[nd]] < self.cut[nd]
            node[active] = np.where(go_left, self.left[nd], self.right[nd])
            active = active[self.left[node[active]] >= 0]
        return self.rank[node]


def build_rcb(comm, x, weights, lower, upper):
    """Build the tree collectively.

    comm: communicator; x: (n, d) owned positions on this rank (n may be 0); weights: (n,)
    work per particle; lower, upper: (d,) the domain box. Each split divides a group of
    ranks [r0, r1) into floor/ceil halves and puts the matching fraction of the weight on
    each side, along the longest axis of the group's particle bounds.
    """
    P = comm.size
    d = len(lower)
    x = np.asarray(x, dtype=float).reshape(-1, d)
    weights = np.asarray(weights, dtype=float)
    axis, cut, left, right, rank = [], [], [], [], []
    box_of_rank = np.zeros((P, 2, d))

    def new_node():
        axis.append(-1)
        cut.append(np.nan)
        left.append(-1)
        right.append(-1)
        rank.append(-1)
        return len(axis) - 1

    root = new_node()
    # a level of the tree at a time: every open node is split with one set of reductions
    open_nodes = [(root, 0, P, np.array(lower, float), np.array(upper, float))]
    label = np.zeros(len(x), dtype=np.int64)   # index into open_nodes of each particle
    while open_nodes:
        splitting = np.array([r1 - r0 > 1 for (_, r0, r1, _, _) in open_nodes])
        m = len(open_nodes)
        ax, c, xa = _level_cuts(comm, x, weights, label, open_nodes, d)

        next_nodes = []
        child_of = np.full((m, 2), -1, dtype=np.int64)
        for k, (nid, r0, r1, blo, bhi) in enumerate(open_nodes):
            if not splitting[k]:
                rank[nid] = r0
                box_of_rank[r0, 0], box_of_rank[r0, 1] = blo, bhi
                continue
            # a cut outside the node's box (particles that left a closed domain) is clipped,
            # so that the boxes still tile the domain
            c[k] = min(max(c[k], blo[ax[k]]), bhi[ax[k]])
            axis[nid], cut[nid] = int(ax[k]), float(c[k])
            rmid = r0 + (r1 - r0) // 2
            lbhi = bhi.copy()
            lbhi[ax[k]] = c[k]
            rblo = blo.copy()
            rblo[ax[k]] = c[k]
            ln, rn = new_node(), new_node()
            left[nid], right[nid] = ln, rn
            child_of[k] = (len(next_nodes), len(next_nodes) + 1)
            next_nodes.append((ln, r0, rmid, blo, lbhi))
            next_nodes.append((rn, rmid, r1, rblo, bhi))
        if len(x):
            goes_left = xa < c[label]
            label = np.where(goes_left, child_of[label, 0], child_of[label, 1])
            keep = label >= 0
            x, weights, label = x[keep], weights[keep], label[keep]
        open_nodes = next_nodes
    return RCBTree(np.array(axis), np.array(cut), np.array(left), np.array(right),
                   np.array(rank), box_of_rank)


def _level_cuts(comm, x, weights, label, open_nodes, d):
    """One level's cuts, collectively: for every open node the axis (the longest of its
    particles' bounds), and the cut that puts the node's share of the weight below it,
    placed midway between the particles either side. Returns (axis (m,), cut (m,), each
    particle's coordinate along its node's axis (n,))."""
    m = len(open_nodes)
    # particle bounds and total weight per open node
    lo = np.full((m, d), np.inf)
    hi = np.full((m, d), -np.inf)
    wsum = np.zeros(m)
    if len(x):
        for a in range(d):
            np.minimum.at(lo[:, a], label, x[:, a])
            np.maximum.at(hi[:, a], label, x[:, a])
        wsum += np.bincount(label, weights=weights, minlength=m)
    comm.Allreduce(MPI.IN_PLACE, lo, op=MPI.MIN)
    comm.Allreduce(MPI.IN_PLACE, hi, op=MPI.MAX)
    comm.Allreduce(MPI.IN_PLACE, wsum, op=MPI.SUM)
    empty = ~np.isfinite(lo[:, 0])
    ax = np.zeros(m, dtype=np.int64)
    a_lo = np.zeros(m)
    a_hi = np.zeros(m)
    for k, (_, r0, r1, blo, bhi) in enumerate(open_nodes):
        ext = (bhi - blo) if empty[k] else (hi[k] - lo[k])
        ax[k] = int(np.argmax(ext))
        if empty[k]:
            a_lo[k] = a_hi[k] = 0.5 * (blo[ax[k]] + bhi[ax[k]])
        else:
            a_lo[k], a_hi[k] = lo[k, ax[k]], hi[k, ax[k]]
    frac = np.array([((r1 - r0) // 2) / max(r1 - r0, 1) for (_, r0, r1, _, _) in open_nodes])
    target = frac * wsum
    xa = x[np.arange(len(x)), ax[label]] if len(x) else np.zeros(0)
    # bisection on the cut coordinate: weight strictly below the cut vs target
    a = a_lo.copy()
    b = a_hi + 1e-12 * np.maximum(1.0, np.abs(a_hi))
    for _ in range(_BISECT_ITERS):
        mid = 0.5 * (a + b)
        below = np.zeros(m)
        if len(x):
            below += np.bincount(label, weights=weights * (xa < mid[label]), minlength=m)
        comm.Allreduce(MPI.IN_PLACE, below, op=MPI.SUM)
        too_many = below > target
        b = np.where(too_many, mid, b)
        a = np.where(too_many, a, mid)
    # of the two bracketing cuts take the one nearer the target weight, then put the cut
    # midway between the particles either side of it, which is robust to rounding
    wa = np.zeros(m)
    if len(x):
        wa += np.bincount(label, weights=weights * (xa < a[label]), minlength=m)
    comm.Allreduce(MPI.IN_PLACE, wa, op=MPI.SUM)
    wb = np.zeros(m)
    if len(x):
        wb += np.bincount(label, weights=weights * (xa < b[label]), minlength=m)
    comm.Allreduce(MPI.IN_PLACE, wb, op=MPI.SUM)
    chosen = np.where(np.abs(wb - target) < np.abs(wa - target), b, a)
    below_max = np.full(m, -np.inf)
    above_min = np.full(m, np.inf)
    if len(x):
        is_below = xa < chosen[label]
        np.maximum.at(below_max, label[is_below], xa[is_below])
        np.minimum.at(above_min, label[~is_below], xa[~is_below])
    comm.Allreduce(MPI.IN_PLACE, below_max, op=MPI.MAX)
    comm.Allreduce(MPI.IN_PLACE, above_min, op=MPI.MIN)
    fb, fa = np.isfinite(below_max), np.isfinite(above_min)
    with np.errstate(invalid="ignore"):   # inf + -inf in the branches not taken
        c = np.where(fb & fa, 0.5 * (below_max + above_min),
                     np.where(fb, np.nextafter(below_max, np.inf), np.where(fa, above_min, chosen)))
    c = np.where(empty, a_lo, c)
    return ax, c, xa
