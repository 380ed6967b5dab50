"""The closure's relative stop (`-pressure_volume_rtol`, `-pressure_volume_max`; docs/theory.md,
"The closure's tolerance"): Newton stops once the residual is a fraction of the step's own
volume change, which is second order in dt; the stop saves Newton iterations and leaves the
flow where the absolute tolerance puts it."""
import csv

import h5py
import numpy as np
import pytest
from petsc4py import PETSc

from conftest import ROOT, parsph

RTOL, VMAX = 1e-2, 1e-7          # the defaults (parsph.solvers.closure_options)


def _coarse_dam_break(cfl=None):
    text = (ROOT / "cases" / "dam_break_2d.toml").read_text()
    for a, b in (("spacing = 0.025", "spacing = 0.05"), ("-0.075", "-0.15"), ("2.575", "2.65")):
        assert a in text
        text = text.replace(a, b)
    if cfl is not None:
        assert "[time]\n" in text
        text = text.replace("[time]\n", f"[time]\ncfl = {cfl}\n", 1)
    return text


def _run(tmp_path, name, text, *args):
    case = tmp_path / f"{name}.toml"
    case.write_text(text)
    out = tmp_path / name
    r = parsph(2, [str(case), "--out", str(out), "--t-end", "0.3", "--output-every", "100000", *args], timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    last = sorted(f for f in (out / "data").glob("*.h5") if "topology" not in f.name)[-1]
    with h5py.File(last) as h:
        x = h["position"][:][np.argsort(h["id"][:])]
    return rows[1:], x


@pytest.mark.mpi
def test_the_relative_stop_saves_newton_steps_and_keeps_the_flow(tmp_path):
    """Through the collapse of the coarse dam break: fewer Newton iterations than the absolute
    tolerance alone, each step's leftover within the bound (RMS below volume_rtol times the
    step's own change, the largest below volume_max), the same kinetic energy to 1e-4 and the
    particles within 1e-3 dx of the absolute run's."""
    text = _coarse_dam_break()
    (abs_rows, x_abs) = _run(tmp_path, "absolute", text, "-pressure_volume_rtol", "0")
    (rel_rows, x_rel) = _run(tmp_path, "relative", text)
    newton = {k: sum(int(r["newton"]) for r in rows) for k, rows in (("abs", abs_rows), ("rel", rel_rows))}
    print(f"Newton iterations over the run: absolute {newton['abs']}, relative {newton['rel']}")
    assert newton["rel"] < 0.85 * newton["abs"], newton
    for r in rel_rows:
        change, rms = float(r["step_volume_change"]), float(r["rms_volume_error"])
        assert change > 0 and rms <= 1.5 * max(RTOL * change, 1e-10), r
        assert float(r["max_volume_error"]) <= 1.5 * VMAX, r
    K = {k: float(rows[-1]["kinetic"]) for k, rows in (("abs", abs_rows), ("rel", rel_rows))}
    assert K["rel"] == pytest.approx(K["abs"], rel=1e-4), K
    assert np.abs(x_rel - x_abs).max() < 1e-3 * 0.05


@pytest.mark.mpi
def test_the_steps_volume_change_is_second_order_in_dt(tmp_path):
    """The residual a step's closure starts from, its median over the run, falls 4x when the
    step halves (dt^2; between dt^1.5 and dt^2.5 passes): so the stop's leftover does too."""
    med = {}
    for cfl in (1.0, 0.5):
        rows, _ = _run(tmp_path, f"cfl{int(cfl * 10)}", _coarse_dam_break(cfl))
        med[cfl] = float(np.median([float(r["step_volume_change"]) for r in rows[5:]]))
    order = np.log2(med[1.0] / med[0.5])
    print(f"median step volume change: CFL 1 {med[1.0]:.3e}, CFL 0.5 {med[0.5]:.3e}: order {order:.2f}")
    assert 1.5 <= order <= 2.5, (med, order)


@pytest.mark.mpi
def test_one_and_two_ranks_agree_to_the_stops_tolerance(tmp_path):
    """At the defaults 1 and 2 ranks stop Newton at different iterates inside the bound: the
    coarse dam break through its collapse agrees to well below the particle spacing, and the
    pressures to a small part of rho0 g H (the comparisons to round-off solve with
    volume_rtol = 0: TIGHT_CLOSURE)."""
    text = _coarse_dam_break()
    got = []
    for n in (1, 2):
        case = tmp_path / f"r{n}.toml"
        case.write_text(text)
        out = tmp_path / f"r{n}"
        r = parsph(n, [str(case), "--out", str(out), "--t-end", "0.1", "--output-every", "100000"], timeout=600)
        assert r.returncode == 0, r.stdout + r.stderr
        last = sorted(f for f in (out / "data").glob("*.h5") if "topology" not in f.name)[-1]
        with h5py.File(last) as h:
            order = np.argsort(h["id"][:])
            got.append({k: h[k][:][order] for k in ("position", "pressure")})
    assert np.abs(got[0]["position"] - got[1]["position"]).max() < 1e-5 * 0.05
    assert np.abs(got[0]["pressure"] - got[1]["pressure"]).max() < 1e-4 * 1000 * 9.81 * 0.6


def _blended_solve(tmp_path, options=None, steps=(0,)):
    """A closure on a disordered lattice with a tenth of its rows held at p = 0 (blended rows:
    GMRES), solved once per entry of `steps`, the first from zero pressures, each next one
    from the last one's solution; returns the closure and each solve's Newton iterations."""
    from mpi4py import MPI
    from parsph.models.c0 import target_volumes
    from parsph.solvers.pressure import PressureClosure
    from parsph.testing import Setup, lattice_case
    comm = MPI.COMM_SELF
    case = lattice_case(tmp_path, n=12, disorder=0.25)
    s = Setup(case, comm)
    V0 = target_volumes(comm, s.p.mass[:s.n], s.p.density[:s.n], case.physics.rho0)
    surface = np.zeros(s.n)
    surface[::10] = 1.0
    closure = PressureClosure(comm, case.physics.c, case.physics.rho0, options=options, dim=case.dimension)
    its, p = [], np.zeros(s.p.n)
    for step in steps:
        sol = closure.solve(s.pairs, s.pk, s.p.mass, s.p.density, s.halo, V0, p, step=step, surface=surface.copy())
        its.append(closure.last["newton_its"])
        p = sol.pressure.copy()
    return closure, its


def test_blended_rows_solve_gmres_on_the_right_in_the_true_residual(tmp_path):
    """With held rows the linear solves are GMRES preconditioned on the right, so that their
    tolerance (the stop's, in the units of the volume error) is on the true residual; an
    explicit -pressure_ksp_pc_side wins."""
    closure, _ = _blended_solve(tmp_path)
    ksp = closure.snes.getKSP()
    assert ksp.getType() == "gmres" and ksp.getPCSide() == PETSc.PC.Side.RIGHT
    assert ksp.getNormType() == PETSc.KSP.NormType.UNPRECONDITIONED
    closure.close()
    closure, _ = _blended_solve(tmp_path, options={"ksp_pc_side": "left", "ksp_norm_type": "preconditioned"})
    assert closure.snes.getKSP().getPCSide() == PETSc.PC.Side.LEFT
    closure.close()


def test_the_solves_of_one_step_answer_to_its_first_solves_bound(tmp_path):
    """A second solve in the same step (as an active set's re-solve) that starts at the
    first's solution is within the step's bound already and takes no Newton iteration; the
    same start in the next step is that step's first solve, whose bound is a fraction of its
    own start: it iterates."""
    closure, its = _blended_solve(tmp_path, steps=(1, 1, 2))
    closure.close()
    assert its[0] >= 1 and its[1] == 0 and its[2] >= 1, its
