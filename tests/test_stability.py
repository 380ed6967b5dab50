"""Stability at the extremes (docs/stability.md): each extreme setting or input either runs
stably (finite, bounded energy) or stops every rank with exit status 4 and one diagnosis,
never NaN in the output, never a traceback or a hang."""
import csv
import glob
import tomllib

import h5py
import numpy as np
import pytest

from conftest import ROOT, parsph
from parsph.benchmarks.extremes import LONE      # the lone-particle scene, shared with the extremes matrix
from parsph.studies.knobs import apply_knobs, toml_dump


def _case(tmp_path, base, knobs, name="x"):
    """The case `base` with `knobs`, as the plain Lagrangian model unless the knobs say otherwise
    (these extremes are the model's; the standard regularisation's are test_default_formulation's)."""
    doc = tomllib.loads((ROOT / "cases" / f"{base}.toml").read_text())
    doc, args = apply_knobs(doc, {"regularisation": "none"} | knobs)
    doc.setdefault("fluid", [{}])
    path = tmp_path / f"{name}.toml"
    path.write_text(toml_dump(doc))
    return path, args


def _run(tmp_path, case, args=(), ranks=0, run=("--steps", "40")):
    out = tmp_path / "o"
    r = parsph(ranks, [str(case), "--out", str(out), "--output-every", "10", *run, *args], timeout=300)
    return r, out


def _outputs_finite(out):
    for f in glob.glob(str(out / "data" / "*.h5")):
        if f.endswith("topology.h5"):
            continue
        with h5py.File(f) as h:
            assert all(np.isfinite(h[k][...]).all() for k in ("position", "velocity", "pressure")), f


def _energy_error(out):
    """max |E - E0| / E_k(0) over the run (a loss counts like a gain), and its step count."""
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    E = np.array([float(r["total"]) for r in rows])
    K0 = float(rows[0]["kinetic"])
    return np.abs(E - E[0]).max() / K0, len(rows) - 1


def _stable(r, out, max_error, steps=None):
    """The run finished, every output is finite, and its energy (conserved: these cases have
    no viscosity and no regularisation) stayed within max_error E_k(0) of its start, below
    as above."""
    assert r.returncode == 0, r.stdout + r.stderr
    _outputs_finite(out)
    error, n = _energy_error(out)
    assert error < max_error, error
    if steps is not None:
        assert n == steps
    return error


def _stops(r, out, *phrases):
    assert r.returncode == 4, r.stdout + r.stderr
    err = r.stderr
    assert err.count("parsph: error:") == 1 and "Traceback" not in err, err
    for ph in phrases:
        assert ph in err, err
    _outputs_finite(out)
    return err


# --- time step ----------------------------------------------------------------------
def test_dt_far_below_the_cfl_limit_conserves_energy(tmp_path):
    """dt = 1e-4 s, 1/57 of the acoustic limit dx/(c + U) at 16^2: E kept to 1e-7 E_k(0) in
    both directions (a loss fails like a gain; measured: a steady loss of 4.5e-8 E_k(0) over
    the 100 steps, whose cause is not identified: the closure's tolerance is the suspect)."""
    case, a = _case(tmp_path, "taylor_green", {"resolution": 16, "dt": 1e-4})
    r, out = _run(tmp_path, case, a, run=("--steps", "100"))
    _stable(r, out, 1e-7, steps=100)
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    E = np.array([float(x["total"]) for x in rows])
    assert np.abs(E - E[0]).max() < 1e-7 * float(rows[0]["kinetic"])


@pytest.mark.parametrize("knob", [{"dt": 0.02}, {"cfl": 2.0}], ids=["dt-3.5x-cfl-limit", "cfl-2"])
def test_dt_beyond_the_cfl_limit_stops_on_energy_growth(tmp_path, knob):
    """Beyond the acoustic limit the leapfrog is unstable while every value stays finite:
    the energy guard stops it within a few steps, before anything non-finite is written."""
    case, a = _case(tmp_path, "taylor_green", {"resolution": 16, **knob})
    r, out = _run(tmp_path, case, a, run=("--t-end", "0.5"))
    _stops(r, out, "energy grew", "max_energy_growth", "reduce cfl or dt")


# --- sound speed --------------------------------------------------------------------
@pytest.mark.parametrize("c", [0.5, 1.0, 100.0], ids=["c-0.5U", "c-1U", "c-100U"])
def test_sound_speed_from_below_the_flow_speed_to_100x_is_stable(tmp_path, c):
    """c from half the peak speed (compressible: inaccurate, docs/stability.md) to 100 U: the
    closure converges every step and the energy stays within 1e-2 E_k(0)."""
    case, a = _case(tmp_path, "taylor_green", {"resolution": 16, "c": c, "cfl": 0.5})
    r, out = _run(tmp_path, case, a, run=("--t-end", "0.2") if c < 10 else ("--steps", "100"))
    _stable(r, out, 1e-2)


# --- support and disorder -----------------------------------------------------------
@pytest.mark.parametrize("support,disorder,bound", [(4.0, 0.25, 1e-3), (3.0, 0.5, 2e-2)],
                         ids=["support-4", "disorder-0.5"])
def test_wide_support_and_strong_disorder_are_stable(tmp_path, support, disorder, bound):
    """Stable, and E kept both ways: to the leapfrog's error on a strongly disordered start,
    where clumps of particles make the closure stiff (docs/stability.md, the matrix)."""
    case, a = _case(tmp_path, "taylor_green", {"resolution": 16, "support": support, "disorder": disorder})
    r, out = _run(tmp_path, case, a, run=("--t-end", "0.1"))
    _stable(r, out, bound)


def test_support_1_2_on_a_disordered_lattice_stops_naming_the_neighbour_count(tmp_path):
    case, a = _case(tmp_path, "taylor_green", {"resolution": 16, "support": 1.2, "disorder": 0.25})
    r, out = _run(tmp_path, case, a)
    _stops(r, out, "closure failed at step 0", "neighbours on average", "larger [kernel] support")


def test_support_1_2_on_a_lattice_stops_on_energy_growth(tmp_path):
    """Three neighbours per particle: the energy jumps within a step, and the run stops at the
    next one, by the energy guard or by the closure that can no longer hold the volumes
    (which of the two comes first depends on where its Krylov solves stop); either stop names
    its cause and what to change."""
    case, a = _case(tmp_path, "taylor_green", {"resolution": 16, "support": 1.2})
    r, out = _run(tmp_path, case, a, run=("--t-end", "0.3"))
    _stops(r, out)
    assert "energy grew" in r.stderr or ("neighbours on average" in r.stderr and "larger [kernel] support" in r.stderr)


# --- pressures far above rho c^2 ---------------------------------------------------------
def test_initial_pressure_of_300_rho_c2_is_only_a_warm_start(tmp_path):
    """A constant initial pressure 300 rho c^2 is a gauge away from the solution: the closure
    returns to the background pressure at step 0 and the run is the ordinary one."""
    case, a = _case(tmp_path, "taylor_green", {"resolution": 16})
    text = case.read_text().replace('pressure = "taylor_green"', "pressure = 30000.0")
    case.write_text(text)
    r, out = _run(tmp_path, case, a)
    _stable(r, out, 1e-3)


def test_background_pressure_of_100_rho_c2_stops_on_energy_growth(tmp_path):
    """p_b = 100 rho c^2 acts as the potential -p_b sum m/rho (docs/theory.md): a stiff force
    the CFL rule does not see; the run stops with the energy diagnosis."""
    case, a = _case(tmp_path, "taylor_green", {"resolution": 16, "background_pressure": 1e4})
    r, out = _run(tmp_path, case, a, run=("--t-end", "0.3"))
    _stops(r, out, "energy grew")


def test_hydrostatic_pressure_of_100_rho_c2_stops_naming_c(tmp_path):
    """A water column with c = sqrt(gH)/10: the hydrostatic pressure reaches ~100 rho c^2,
    where V(p) is exponentially steep and Newton fails; the message says c is too small."""
    case, a = _case(tmp_path, "hydrostatic", {"c": 0.313})
    r, out = _run(tmp_path, case, a)
    _stops(r, out, "closure failed", "rho0 c^2", "c is too small")


# --- isolated and coincident particles ----------------------------------------------------


def _lone_case(tmp_path, dim, surface, block=(1.0, 1.6), lone=(3.0, 3.1), v=(0.5, -0.25, 0.125)):
    v = list(v[:dim])
    text = LONE.format(dim=dim, lo=[0.0] * dim, up=[4.0] * dim, blo=[block[0]] * dim, bup=[block[1]] * dim,
                       plo=[lone[0]] * dim, pup=[lone[1]] * dim, vel=v,
                       surface="[free_surface]\ndetect = true" if surface else "")
    path = tmp_path / f"lone{dim}.toml"
    path.write_text(text)
    return path, np.array(v)


@pytest.mark.parametrize("dim", [2, 3])
def test_isolated_particle_without_a_free_surface_stops_naming_it(tmp_path, dim):
    case, _ = _lone_case(tmp_path, dim, surface=False)
    r, out = _run(tmp_path, case)
    n_block = 6 ** dim
    _stops(r, out, "1 particle(s) have no neighbour within the support", f"ids {n_block}", "[free_surface] detect")


def test_isolated_particle_with_a_free_surface_flies_at_zero_pressure(tmp_path):
    """Detected as surface (div r = 0), held at p = 0: it moves ballistically, exactly."""
    case, v = _lone_case(tmp_path, 2, surface=True)
    r, out = _run(tmp_path, case, run=("--steps", "30"))
    assert r.returncode == 0, r.stdout + r.stderr
    _outputs_finite(out)
    last = sorted(f for f in glob.glob(str(out / "data" / "*.h5")) if not f.endswith("topology.h5"))[-1]
    with h5py.File(last) as h:
        t, ids, x, p = h.attrs["time"], h["id"][...], h["position"][:, :2], h["pressure"][...]
    k = np.flatnonzero(ids == 36)[0]
    assert np.allclose(x[k], 3.05 + v * t, atol=1e-12, rtol=0) and p[k] == 0.0


def test_coincident_particles_stop_naming_them(tmp_path):
    from mpi4py import MPI
    from parsph.errors import BlowUp
    from parsph.models.c0 import C0Model
    from parsph.testing import Setup, lattice_case
    case = lattice_case(tmp_path, n=8, disorder=0.1)
    s = Setup(case, MPI.COMM_SELF)
    x = s.owned["position"].copy()
    x[5] = x[9]
    s.rebuild(x)
    with pytest.raises(BlowUp, match=r"2 particle\(s\) coincide with another particle \(ids 5, 9\)"):
        C0Model(case, MPI.COMM_SELF).evaluate(s.p, s.halo, 0)


# --- ranks that own one particle or none ------------------------------------------------
@pytest.mark.mpi
def test_ranks_owning_one_particle_or_none(tmp_path):
    """Two particles (free surface, p = 0) on 3 ranks: one rank owns none, two own one; the
    moving one crosses into the other's box and within its support, with a checkpoint on
    the way. Every reduction, halo, write and checkpoint copes (an empty rank once hung the
    parallel HDF5 write), the motion is x0 + v t exactly, and the result is the 1-rank one."""
    case, v = _lone_case(tmp_path, 2, surface=True, block=(1.0, 1.1), lone=(1.3, 1.4), v=(-2.0, -1.0))
    res = []
    for ranks in (1, 3):
        r, out = _run(tmp_path / f"r{ranks}", case, ranks=ranks, run=("--steps", "60", "--checkpoint-every", "20"))
        assert r.returncode == 0, r.stdout + r.stderr
        if ranks == 3:
            assert "rank 1: 0 owned" in parsph(3, [str(case), "--out", str(out / "v"), "--steps", "0", "-v"]).stdout
        last = sorted(f for f in glob.glob(str(out / "data" / "*.h5")) if not f.endswith("topology.h5"))[-1]
        with h5py.File(last) as h:
            res.append((h["id"][...], h["position"][:, :2], h.attrs["time"]))
    (i1, x1, t1), (i3, x3, t3) = res
    assert sorted(i1) == sorted(i3) == [0, 1] and t1 == t3
    assert np.array_equal(x1[np.argsort(i1)], x3[np.argsort(i3)])
    x = x1[np.argsort(i1)]
    assert np.allclose(x[0], 1.05, rtol=0, atol=1e-12) and np.allclose(x[1], 1.35 + v * t1, rtol=0, atol=1e-12)
    assert x[1][0] < 1.2       # it has crossed the middle, into the other particle's support


# --- 3D -------------------------------------------------------------------------------
def test_3d_beyond_the_cfl_limit_stops_and_disordered_3d_is_stable(tmp_path):
    case, a = _case(tmp_path, "taylor_green_3d", {"resolution": 10, "cfl": 2.0}, name="big")
    r, out = _run(tmp_path / "a", case, a, run=("--t-end", "2.0"))
    _stops(r, out, "energy grew")
    case, a = _case(tmp_path, "taylor_green_3d", {"resolution": 10, "disorder": 0.5}, name="dis")
    r, out = _run(tmp_path / "b", case, a, run=("--steps", "20"))
    _stable(r, out, 1e-2, steps=20)
