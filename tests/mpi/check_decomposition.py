"""Run under mpirun: partition, migration and ghosts against a brute-force serial search.

Usage: mpirun -n N python check_decomposition.py [--empty] [--dim D]
Exits non-zero (MPI abort) on the first failed check.
"""
import argparse
import sys

import numpy as np
from mpi4py import MPI

from parsph.parallel import Distributor, allsum


def brute_force_ghosts(X, lower, upper, periodic, owned_mask, width):
    """Set of (id, image shift) within width of any owned particle (serial reference)."""
    d = X.shape[1]
    L = np.asarray(upper) - np.asarray(lower)
    import itertools
    shifts = np.array(list(itertools.product(*[(-1, 0, 1) if p else (0,) for p in periodic]))) * L
    own = X[owned_mask]
    out = set()
    for s in shifts:
        Y = X + s
        if len(own) == 0:
            continue
        dist = np.sqrt(((Y[:, None, :] - own[None, :, :]) ** 2).sum(-1)).min(axis=1)
        for i in np.flatnonzero(dist < width):
            if not np.any(s) and owned_mask[i]:
                continue
            out.add((int(i), tuple(np.round(s, 12))))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--empty", action="store_true", help="all particles in a corner: some ranks own none")
    ap.add_argument("--dim", type=int, default=2)
    ap.add_argument("--n", type=int, default=400)
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    d = args.dim
    lower, upper = np.zeros(d), np.array([1.0, 0.7, 0.5][:d])
    periodic = [True, False, True][:d]
    width = 0.12
    rng = np.random.default_rng(42)
    N = args.n
    X = lower + rng.random((N, d)) * (upper - lower)
    if args.empty:
        X = lower + rng.random((N, d)) * 0.05 * (upper - lower)
    V = rng.standard_normal((N, d))
    # each rank starts with an arbitrary slice (not spatial)
    mine = np.arange(comm.rank, N, comm.size)
    data = {"id": mine.astype(np.int64), "position": X[mine].copy(), "velocity": V[mine].copy()}
    dist = Distributor(comm, lower, upper, periodic)
    dist.partition(data["position"])
    data = dist.migrate(data)
    n_own = len(data["id"])
    # owned exactly once
    all_ids = np.concatenate(comm.allgather(data["id"]))
    assert len(all_ids) == N and len(np.unique(all_ids)) == N, "particle owned more or less than once"
    assert np.allclose(data["velocity"], V[data["id"]]), "migration corrupted fields"
    assert np.all(dist.owner_of(data["position"]) == comm.rank), "particle not in its owner's box"
    assert allsum(comm, np.ones(n_own)) == N
    # ghosts
    halo = dist.build_halo(data["position"], width)
    full = dist.add_ghosts(data, halo)
    gid = full["id"][n_own:]
    gx = full["position"][n_own:]
    shift = gx - X[gid]
    got = {(int(i), tuple(np.round(s, 12))) for i, s in zip(gid, shift)}
    owned_mask = np.zeros(N, bool)
    owned_mask[data["id"]] = True
    want = brute_force_ghosts(X, lower, upper, periodic, owned_mask, width)
    assert len(got) == len(gid), "duplicate ghost"
    assert got == want, f"rank {comm.rank}: ghosts differ: missing {len(want - got)}, extra {len(got - want)}"
    assert np.allclose(full["velocity"][n_own:], V[gid])
    # reverse_add: every ghost contributes 1 to its owner
    acc = np.zeros(halo.n_total)
    acc[n_own:] = 1.0
    halo.reverse_add(acc)
    copies = np.zeros(N)
    np.add.at(copies, gid, 1.0)
    copies = comm.allreduce(copies)
    assert np.allclose(acc[:n_own], copies[data["id"]]), "reverse_add mismatch"
    # particles move; migrate keeps ids and fields
    data["position"] = data["position"] + 0.3 * data["velocity"]
    moved = {i: (x, v) for i, x, v in zip(data["id"], data["position"], data["velocity"])}
    data2 = dist.migrate(data)
    ids2 = np.concatenate(comm.allgather(data2["id"]))
    assert len(ids2) == N and len(np.unique(ids2)) == N
    allmoved = {}
    for part in comm.allgather(moved):
        allmoved.update(part)
    for i, x, v in zip(data2["id"], data2["position"], data2["velocity"]):
        x0, v0 = allmoved[i]
        assert np.allclose(v, v0)
        dx = x - x0
        for a in range(d):
            if periodic[a]:
                L = upper[a] - lower[a]
                dx[a] -= L * np.round(dx[a] / L)
        assert np.allclose(dx, 0, atol=1e-12)
    # id blocks for output
    blk = dist.to_id_blocks(data2, N)
    s, e = dist.id_block(N)
    assert np.array_equal(blk["id"], np.arange(s, e))
    counts = comm.allgather(n_own)
    if not args.empty and N >= 100:
        levels = int(np.ceil(np.log2(comm.size))) if comm.size > 1 else 0
        assert max(counts) - min(counts) <= 2 * levels, f"load imbalance {counts}"
    if comm.rank == 0:
        print(f"OK ranks={comm.size} dim={d} empty={args.empty} owned={counts} ghosts(rank0)={halo.n_ghost}")


if __name__ == "__main__":
    from parsph.parallel.failure import run_collectively
    sys.exit(run_collectively(MPI.COMM_WORLD, main))   # any failure aborts every rank
