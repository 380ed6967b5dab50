"""A free-surface scene as a newcomer writes it (tests/cases/drop_into_pool.toml: a pool at
hydrostatic pressure, a drop falling into it, walls, gravity, surface detection, no numerics
set) survives on the defaults: its targets are the initial volumes, so the start is the
closure's equilibrium and the energy holds before the impact; with lattice targets instead the
mismatch turns into kinetic energy at once, and the run says so (issue 36, item 0)."""
import csv

import pytest

from conftest import ROOT, parsph

CASE = ROOT / "tests" / "cases" / "drop_into_pool.toml"


def test_targets_default_to_initial_with_a_free_surface_only():
    from parsph.case import load_case
    assert load_case(CASE).closure.targets == "initial"
    assert load_case(ROOT / "cases" / "taylor_green.toml").closure.targets == "reference"
    assert load_case(ROOT / "cases" / "cavity.toml").closure.targets == "reference"


def _rows(out):
    return list(csv.DictReader(open(out / "diagnostics.csv")))


@pytest.mark.mpi
def test_the_drop_into_a_pool_keeps_its_energy_before_the_impact(tmp_path):
    """2 ranks to t = 0.015 s (the drop meets the pool near t = 0.13 s): |E - E0| within 1e-2
    E_k(0) at every step, the pool at rest (its kinetic energy is the drop's, which only gravity
    changes), and no warning."""
    out = tmp_path / "o"
    r = parsph(2, [str(CASE), "--out", str(out), "--t-end", "0.015", "--output-every", "1000"], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "warning: at step" not in r.stderr, r.stderr
    rows = _rows(out)
    K0, E0 = float(rows[0]["kinetic"]), float(rows[0]["total"])
    assert max(abs(float(x["total"]) - E0) for x in rows) <= 1e-2 * K0
    last = rows[-1]
    assert float(last["kinetic"]) - K0 == pytest.approx(float(last["work_gravity"]), rel=1e-2)


@pytest.mark.mpi
def test_a_start_out_of_equilibrium_is_a_warning(tmp_path):
    """The same scene with lattice targets ([closure] targets = "reference"): within a few steps
    the kinetic energy rises far beyond what gravity supplies; one warning says where it comes
    from and what to set, and the run goes on (exit 0)."""
    case = tmp_path / "ref.toml"
    case.write_text(CASE.read_text() + '\n[closure]\ntargets = "reference"\n')
    out = tmp_path / "o"
    r = parsph(2, [str(case), "--out", str(out), "--steps", "10", "--output-every", "1000"], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stderr.count("warning: at step") == 1, r.stderr
    assert "more than gravity supplied" in r.stderr and 'targets = "initial"' in r.stderr
