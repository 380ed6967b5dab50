"""Short validation runs against exact solutions (the full table: -m validation, not in CI)."""
import csv

import numpy as np
import pytest

from conftest import mpirun


def validate(tmp_path, *args, timeout=600):
    r = mpirun(2, ["-m", "parsph.studies.validate", "--out", str(tmp_path)] + list(args), timeout=timeout)
    assert r.returncode == 0, r.stdout + r.stderr
    print(r.stdout)
    with open(tmp_path / "validation.csv") as f:
        return {(row["case"], int(row["n"])): row for row in csv.DictReader(f)}


@pytest.mark.mpi
def test_short_runs_track_the_exact_solutions(tmp_path):
    """24², inside every case's range (taylor_green_re100 is meant from about 24² up), to
    t = 0.1: the inviscid cases (the standard regularisation: a conserving shift, a damping that
    only dissipates) keep their energy and their vortex, and the viscous vortex decays
    at the exact rate 16 pi^2 nu in both directions (a 10 % rate error fails; the exact decay
    to t = 0.1 is 15 %, so an E_k ratio within 2 % would let a 13 % rate error pass)."""
    rows = validate(tmp_path, "--cases", "taylor_green", "gresho", "taylor_green_re100", "--resolutions", "24",
                    "--t-end", "taylor_green=0.1", "gresho=0.1", "taylor_green_re100=0.1")
    for case in ("taylor_green", "gresho"):
        r = rows[(case, 24)]
        assert float(r["velocity_L2"]) < 0.1, r
        assert abs(float(r["dEk_over_Ek0"])) < 2e-2, r             # inviscid: E_k kept, either way
        assert float(r["energy_drift"]) < 3e-2, r    # the damping takes the disordered start's fast band
    r = rows[("taylor_green_re100", 24)]
    t = float(r["t_end"])
    decay = -np.log(1 + float(r["dEk_over_Ek0"])) / t             # the mean decay rate of E_k to t
    assert decay == pytest.approx(16 * np.pi ** 2 * 0.01, rel=0.1), r
    assert abs(float(r["decay_rate_error"])) < 0.1, r


@pytest.mark.validation
def test_full_validation_table(tmp_path):
    """The table of docs/validation.md: every case runs, its velocity error falls with
    resolution (Gresho from 32²), the viscous decay rate is right to 2 % at the finest, and
    the inviscid cases keep E_k to 5 % both ways."""
    rows = validate(tmp_path, "--resolutions", "24", "32", "48", "--t-end", "taylor_green=1.0",
                    "taylor_green_re100=1.0", timeout=7200)
    for case, ns in (("taylor_green", (24, 32, 48)), ("gresho", (32, 48)), ("taylor_green_re100", (24, 32, 48))):
        errs = [float(rows[(case, n)]["velocity_L2"]) for n in ns]
        assert all(a > b for a, b in zip(errs, errs[1:])), (case, errs)
    assert abs(float(rows[("taylor_green_re100", 48)]["decay_rate_error"])) < 0.02
    for case in ("taylor_green", "gresho"):
        for n in (24, 32, 48):
            r = rows[(case, n)]
            assert not r["failure"] and abs(float(r["dEk_over_Ek0"])) < 0.05, r


@pytest.mark.mpi
def test_poiseuille_flow_converges_to_the_series_solution(tmp_path):
    """Plane Poiseuille flow from rest driven by a body force along the periodic axis, between
    no-slip walls (cases/poiseuille.toml, compared with the series solution it declares in
    [exact], Morris et al. 1997), to t = 1 s (steady): the largest |u - u_exact| / u_peak over
    the fluid and the sampled times falls with resolution and is within 2 % at 20 particles
    across the channel."""
    rows = validate(tmp_path, "--cases", "poiseuille", "--resolutions", "10", "20")
    coarse, fine = (float(rows[("poiseuille", n)]["profile_error"]) for n in (10, 20))
    assert fine < 0.6 * coarse and fine < 0.02, (coarse, fine)
    assert not rows[("poiseuille", 20)]["failure"]
