"""The decomposition at scale: parsph's bisection partitioner alone, for 64 to 4096 ranks,
on a large synthetic particle set (no physics, one process).

    python -m parsph.benchmarks.decomposition [--dim 2] [--n 2048] [--ranks 64,256,1024,4096]
                                              [--csv FILE]

The particles are a jittered lattice of n^d points on the periodic unit box with the
default support h = 3 dx. The real partitioner (parsph.parallel.rcb.build_rcb) runs with
a stand-in communicator of P ranks that holds every particle, so the tree is exactly the
one P real ranks would build. For each rank it counts the owned particles, the ghosts
(particles of other ranks, or periodic images, closer than h to one of its particles,
i.e. what Distributor.build_halo would send it) and its neighbour ranks, and prints load
imbalance (max / mean owned), ghost/owned (mean and max), neighbour ranks (mean, max) and
the Steiner-formula prediction of the ghosts of a box (docs/performance.md):

    2D: n_ghost = (P_box g + pi g^2) / dx^2            (P_box the box perimeter)
    3D: n_ghost = (S_box g + pi E_box g^2 + 4/3 pi g^3) / dx^3
        (S_box the surface, E_box the sum of the three edge lengths), g = h - dx/2:
        the lattice points sit dx/2 inside the box faces.
"""
import argparse
import csv
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

from parsph.parallel.rcb import build_rcb


class LumpedComm:
    """A communicator of `size` ranks whose data all sit in this process: the reductions
    of build_rcb are then identities, and the tree is the one `size` ranks would build."""

    def __init__(self, size):
        self.size, self.rank = int(size), 0

    def Allreduce(self, sendbuf, recvbuf=None, op=None):
        from mpi4py import MPI
        if sendbuf is not MPI.IN_PLACE and recvbuf is not None:
            recvbuf[...] = sendbuf


def steiner_ghosts(box, h, dx):
    """Particles within h outside a box (2, d) (m) at spacing dx (Steiner's formula)."""
    s = box[1] - box[0]
    if len(s) == 2:
        vol = 2 * (s[0] + s[1]) * h + np.pi * h * h
    else:
        surf = 2 * (s[0] * s[1] + s[1] * s[2] + s[0] * s[2])
        vol = surf * h + np.pi * s.sum() * h * h + 4.0 / 3.0 * np.pi * h ** 3
    return vol / dx ** len(s)


def synthetic(dim, n, jitter=0.2, seed=0):
    """(n^d, d) jittered lattice on the periodic unit box; spacing 1/n."""
    dx = 1.0 / n
    g = (np.arange(n) + 0.5) * dx
    x = np.stack(np.meshgrid(*([g] * dim), indexing="ij"), axis=-1).reshape(-1, dim)
    x += jitter * dx * (np.random.default_rng(seed).random(x.shape) - 0.5)
    return np.mod(x, 1.0), dx


def decompose(x, dx, h, P):
    """Owned, ghost and neighbour-rank counts per rank for P ranks; returns a dict."""
    d = x.shape[1]
    tree = build_rcb(LumpedComm(P), x, np.ones(len(x)), np.zeros(d), np.ones(d))
    owner = tree.owner_of(x)
    owned = np.bincount(owner, minlength=P)
    pairs = cKDTree(x, boxsize=1.0).query_pairs(h, output_type="ndarray")
    oi, oj = owner[pairs[:, 0]], owner[pairs[:, 1]]
    cross = oi != oj
    i, j, oi, oj = pairs[cross, 0], pairs[cross, 1], oi[cross], oj[cross]
    # ghost (rank, particle) entries both ways, each counted once
    key = np.unique(np.concatenate([oi * len(x) + j, oj * len(x) + i]))
    ghosts = np.bincount(key // len(x), minlength=P)
    nb = np.unique(np.concatenate([oi * P + oj, oj * P + oi]))
    neighbours = np.bincount(nb // P, minlength=P)
    # particles sit dx/2 inside their box, so the ghost layer reaches h - dx/2 past its faces
    predicted = np.array([steiner_ghosts(b, h - 0.5 * dx, dx) for b in tree.boxes])
    return {"owned": owned, "ghosts": ghosts, "neighbours": neighbours, "predicted": predicted,
            "boxes": tree.boxes}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dim", type=int, default=2, choices=(2, 3))
    ap.add_argument("--n", type=int, default=None, help="particles per side (default 2048 in 2D, 128 in 3D)")
    ap.add_argument("--ranks", default="64,256,1024,4096")
    ap.add_argument("--support", type=float, default=3.0, help="h / dx")
    ap.add_argument("--csv", default=None, help="append the rows to this CSV file")
    args = ap.parse_args(argv)
    n = args.n or (2048 if args.dim == 2 else 128)
    x, dx = synthetic(args.dim, n)
    h = args.support * dx
    rows = []
    print(f"{args.dim}D, N = {len(x):,} particles, h = {args.support:g} dx")
    print(f"{'ranks':>6} {'owned/rank':>10} {'imbalance':>9} {'ghost/owned':>11} {'(max)':>6} "
          f"{'Steiner':>7} {'nbr ranks':>9} {'(max)':>5} {'s':>5}")
    for P in [int(v) for v in args.ranks.split(",")]:
        t0 = time.perf_counter()
        r = decompose(x, dx, h, P)
        ratio = r["ghosts"] / np.maximum(r["owned"], 1)
        row = {"dim": args.dim, "N": len(x), "ranks": P, "owned_mean": r["owned"].mean(),
               "imbalance": r["owned"].max() / r["owned"].mean(), "ghost_owned_mean": ratio.mean(),
               "ghost_owned_max": ratio.max(), "steiner_ghost_owned_mean": (r["predicted"] / np.maximum(r["owned"], 1)).mean(),
               "steiner_error_max": np.abs(r["predicted"] / np.maximum(r["ghosts"], 1) - 1).max(),
               "neighbours_mean": r["neighbours"].mean(), "neighbours_max": int(r["neighbours"].max()),
               "seconds": time.perf_counter() - t0}
        rows.append(row)
        print(f"{P:>6} {row['owned_mean']:>10.0f} {row['imbalance']:>9.4f} {row['ghost_owned_mean']:>11.3f} "
              f"{row['ghost_owned_max']:>6.3f} {row['steiner_ghost_owned_mean']:>7.3f} {row['neighbours_mean']:>9.1f} "
              f"{row['neighbours_max']:>5d} {row['seconds']:>5.1f}")
        sys.stdout.flush()
    if args.csv:
        new = not _exists(args.csv)
        with open(args.csv, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            if new:
                w.writeheader()
            w.writerows(rows)
    return rows


def _exists(path):
    import os
    return os.path.exists(path)


if __name__ == "__main__":
    main()
