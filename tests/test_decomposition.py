"""Decomposition: ownership, ghosts against brute force (periodic images), empty ranks, migration."""
import pytest

from conftest import ROOT, mpirun

SCRIPT = str(ROOT / "tests" / "mpi" / "check_decomposition.py")


@pytest.mark.mpi
@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_ownership_ghosts_migration_2d(n):
    r = mpirun(n, [SCRIPT, "--dim", "2"])
    assert r.returncode == 0, r.stdout + r.stderr
    assert "OK" in r.stdout


@pytest.mark.mpi
@pytest.mark.parametrize("n", [2, 3])
def test_ownership_ghosts_migration_3d(n):
    r = mpirun(n, [SCRIPT, "--dim", "3"])
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.mpi
def test_empty_ranks():
    # 3 particles in a corner on 4 ranks: at least one rank owns nothing
    r = mpirun(4, [SCRIPT, "--empty", "--n", "3"])
    assert r.returncode == 0, r.stdout + r.stderr
    assert "owned=[0" in r.stdout or ", 0" in r.stdout


@pytest.mark.mpi
def test_no_particles_at_all():
    r = mpirun(3, [SCRIPT, "--n", "0"])
    assert r.returncode == 0, r.stdout + r.stderr


def test_partitioner_projection_matches_steiner():
    """The partitioner alone for 16 and 64 ranks (parsph.benchmarks.decomposition): loads
    balanced to the particle, 8 neighbour ranks per rank in 2D, and the ghost counts of
    Steiner's formula for the layer h - dx/2 around each box: 3 % on the mean, 10 % on
    any rank (the jittered lattice makes a small box's count fluctuate)."""
    from parsph.benchmarks.decomposition import decompose, synthetic
    import numpy as np
    x, dx = synthetic(2, 128)
    for P in (16, 64):
        r = decompose(x, dx, 3 * dx, P)
        assert r["owned"].max() - r["owned"].min() <= 1
        assert np.all(r["neighbours"] == 8)
        ratio = r["predicted"] / r["ghosts"]
        assert abs(ratio.mean() - 1) < 0.03 and np.abs(ratio - 1).max() < 0.10
