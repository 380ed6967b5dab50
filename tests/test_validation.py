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
    rows = validate(tmp_path, "--cases", "taylor_green", "gresho", "taylor_green_re100", "--resolutions", "16",
                    "--t-end", "taylor_green=0.05", "gresho=0.05", "taylor_green_re100=0.05")
    r = rows[("taylor_green", 16)]                                 # the plain Lagrangian model
    assert float(r["velocity_L2"]) < 0.08, r
    assert abs(float(r["dEk_over_Ek0"])) < 5e-3, r               # inviscid: E_k nearly kept
    assert float(r["energy_drift"]) < 1e-4, r                      # E = E_k + U conserved
    # gresho ships with shifting (not Lagrangian): E is kept only to the shift's work
    # (measured 2026-12-16 at 16^2, t = 0.05: L2 0.081, dE_k/E_k -9.7e-3, drift 4.4e-3)
    r = rows[("gresho", 16)]
    assert float(r["velocity_L2"]) < 0.12, r
    assert abs(float(r["dEk_over_Ek0"])) < 2e-2, r
    assert float(r["energy_drift"]) < 1e-2, r
    r = rows[("taylor_green_re100", 16)]
    t = float(r["t_end"])
    Ek_ratio = 1 + float(r["dEk_over_Ek0"])
    assert Ek_ratio == pytest.approx(np.exp(-16 * np.pi ** 2 * 0.01 * t), rel=0.02), r


@pytest.mark.validation
def test_full_validation_table(tmp_path):
    rows = validate(tmp_path, "--resolutions", "16", "32", "64", "--t-end", "taylor_green=1.0",
                    "taylor_green_re100=1.0", timeout=7200)
    assert len(rows) == 9
