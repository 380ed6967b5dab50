"""Pair search over owned + ghost particles equals brute force, periodic images included."""
import itertools

import numpy as np
import pytest
from mpi4py import MPI

from parsph.core.neighbours import find_pairs
from parsph.testing import Setup, lattice_case


def brute_pairs(X, L, periodic, h):
    """{(id_a, id_b, image)} with |x_a - (x_b + image)| < h over the periodic box."""
    d = X.shape[1]
    shifts = np.array(list(itertools.product(*[(-1, 0, 1) if p else (0,) for p in periodic]))) * L
    out = set()
    for s in shifts:
        D = X[:, None, :] - (X[None, :, :] + s)
        r = np.sqrt((D ** 2).sum(-1))
        for a, b in zip(*np.nonzero(r < h)):
            out.add((int(a), int(b), tuple(np.round(s, 9))))
    return out


@pytest.mark.parametrize("dim,n", [(2, 12), (3, 6)])
def test_pairs_equal_brute_force_periodic(tmp_path, dim, n):
    case = lattice_case(tmp_path, n=n, dim=dim, disorder=0.3, support=2.5)
    s = Setup(case, MPI.COMM_SELF)
    pr = s.pairs
    ids, x = s.p.id, s.p.position
    X = np.zeros((len(np.unique(ids)), dim))
    X[ids[:s.n]] = x[:s.n]
    got = set()
    for a, b in zip(pr.a, pr.b):
        shift = x[b] - X[ids[b]]
        got.add((int(ids[a]), int(ids[b]), tuple(np.round(shift, 9))))
    assert len(got) == len(pr)                     # no duplicates
    want = brute_pairs(X, np.ones(dim), [True] * dim, case.support_radius)
    assert got == want
    assert np.all(pr.a[pr.self_index] == pr.b[pr.self_index])
    assert np.all(np.diff(pr.a) >= 0) and pr.start[-1] == len(pr)


def test_no_owned_particles():
    x = np.random.default_rng(0).random((5, 2))
    pr = find_pairs(x, 0, 0.3)
    assert len(pr) == 0 and pr.start.tolist() == [0]
