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
