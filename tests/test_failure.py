"""Collective failure: an exception on one rank ends the whole job with that rank's message."""
import time

import pytest

from conftest import ROOT, mpirun

SCRIPT = str(ROOT / "tests" / "mpi" / "failing_rank.py")


@pytest.mark.mpi
@pytest.mark.parametrize("n,rank", [(2, 1), (3, 0), (3, 2)])
def test_failing_rank_ends_job(tmp_path, n, rank):
    t0 = time.perf_counter()
    r = mpirun(n, [SCRIPT, str(rank), "3", str(tmp_path / "out")], timeout=60)
    elapsed = time.perf_counter() - t0
    assert r.returncode != 0
    assert f"rank {rank} of {n}" in r.stderr and f"deliberate failure on rank {rank}" in r.stderr, r.stderr
    assert elapsed < 30, f"job took {elapsed:.1f}s to end"
