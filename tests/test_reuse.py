"""What the speed knobs may change and what they may not (issue 7): the Verlet skin, the
reuse of the AMG set-up and the numpy / numba backends give the same trajectory to
round-off or to the solver tolerance, on 1 and 2 ranks; the skin really skips rebuilds."""
import glob
import re

import h5py
import numpy as np
import pytest

from conftest import ROOT, TIGHT_CLOSURE, parsph


def _run(tmp_path, tag, ranks, extra_case="", args=()):
    # the machinery's knobs on the plain model (the standard's own terms: test_regularisation's rank test)
    text = (ROOT / "cases" / "taylor_green.toml").read_text() + '\n[model]\nregularisation = "none"\n'
    if extra_case:
        text += "\n[kernel]\n" + extra_case + "\n"
    case = tmp_path / f"{tag}.toml"
    case.write_text(text)
    out = tmp_path / tag
    r = parsph(ranks, [str(case), "--steps", "40", "--out", str(out), "--output-every", "40", *args], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    last = sorted(f for f in glob.glob(str(out / "data" / "*.h5")) if "topology" not in f)[-1]
    with h5py.File(last) as f:
        state = {k: f[k][:] for k in ("position", "velocity", "pressure")}
    rebuilds = int(re.search(r"layout: (\d+) neighbour rebuilds", r.stdout).group(1))
    return state, rebuilds, r.stdout


def _close(a, b, pos, vel, pres):
    assert np.abs(a["position"] - b["position"]).max() < pos
    assert np.abs(a["velocity"] - b["velocity"]).max() < vel
    assert np.abs(a["pressure"] - b["pressure"]).max() < pres


@pytest.mark.mpi
@pytest.mark.parametrize("ranks", [1, 2])
def test_skin_changes_rebuilds_not_results(tmp_path, ranks):
    """skin 0: a search every step; skin 0.5 dx: far fewer; the same trajectory to
    round-off (the same pairs, summed in another order)."""
    a, ra, _ = _run(tmp_path, "s0", ranks, "skin = 0.0", ["-pressure_pc_setup_every", "1"])
    b, rb, _ = _run(tmp_path, "s5", ranks, "skin = 0.5", ["-pressure_pc_setup_every", "1"])
    assert ra == 41                       # the initial one and one per step
    assert rb <= ra // 2
    _close(a, b, 1e-10, 1e-9, 1e-7)      # (the shift's and the take-back's sums in another order too)
    # positions are not wrapped between rebuilds, but the output always is
    assert np.all(b["position"][:, :2] >= -0.5) and np.all(b["position"][:, :2] < 0.5)


@pytest.mark.mpi
@pytest.mark.parametrize("ranks", [1, 2])
def test_amg_reuse_changes_iterations_not_solution(tmp_path, ranks):
    """AMG set up every solve or every 10: the closure converges to the same tolerance,
    so the trajectories agree to that tolerance (RMS volume error 1e-10). On one rank the
    set-up every 10 steps spans the ghost rebuilds in between (no particle migrates)."""
    a, _, _ = _run(tmp_path, "every1", ranks, args=["-pressure_pc_setup_every", "1", *TIGHT_CLOSURE])
    b, _, _ = _run(tmp_path, "every10", ranks, args=["-pressure_pc_setup_every", "10", *TIGHT_CLOSURE])
    _close(a, b, 1e-10, 1e-8, 1e-5)


@pytest.mark.mpi
def test_the_amg_set_up_outlives_a_ghost_rebuild(tmp_path):
    """A rebuild that migrates no particle keeps every rank's owned rows (sorted by id), and
    the AMG hierarchy, which sees only those, is kept through it: with a small skin (many
    rebuilds) and a set-up scheduled only at step 1, one rank sets AMG up twice (the first
    solve, step 1) however often the ghosts were rebuilt; on two ranks a rebuild that
    migrates a particle adds one (this short run may have none)."""
    counts = {}
    for ranks in (1, 2):
        _, rebuilds, out = _run(tmp_path, f"r{ranks}", ranks, "skin = 0.1", ["-pressure_pc_setup_every", "100"])
        setups = int(re.search(r"(\d+) closure AMG set-ups", out).group(1))
        counts[ranks] = (rebuilds, setups)
    print(f"(rebuilds, AMG set-ups) in 40 steps by ranks: {counts}")
    assert counts[1][0] >= 8 and counts[1][1] == 2, counts
    assert 2 <= counts[2][1] <= 1 + counts[2][0], counts


@pytest.mark.mpi
def test_extrapolated_warm_start_changes_iterations_not_solution(tmp_path):
    """The closure started from the last solution or from its extrapolation in time
    (-pressure_warm_start): the same trajectory to the closure's tolerance, fewer Newton
    iterations extrapolated; and the sparser AMG operator (-pressure_pc_drop) the same."""
    a, _, out_a = _run(tmp_path, "last", 2, args=["-pressure_warm_start", "last", *TIGHT_CLOSURE])
    b, _, out_b = _run(tmp_path, "extrapolate", 2, args=["-pressure_warm_start", "extrapolate", *TIGHT_CLOSURE])
    c, _, _ = _run(tmp_path, "drop", 2, args=["-pressure_pc_drop", "0.003", *TIGHT_CLOSURE])
    _close(a, b, 1e-10, 1e-8, 1e-5)
    _close(b, c, 1e-10, 1e-8, 1e-5)
    newton = [float(re.search(r"closure: ([0-9.]+) Newton", o).group(1)) for o in (out_a, out_b)]
    assert newton[1] < 0.9 * newton[0], newton


def test_numpy_and_numba_backends_agree(tmp_path):
    a, _, out_a = _run(tmp_path, "numba", 0, args=["--backend", "numba"])
    b, _, _ = _run(tmp_path, "numpy", 0, args=["--backend", "numpy"])
    _close(a, b, 1e-11, 1e-9, 1e-7)


@pytest.mark.parametrize("option,value", [("-pressure_pc_setup_every", "0"), ("-pressure_pc_drop", "1.5"),
                                          ("-pressure_pc_drop", "weak"), ("-pressure_pc_newton_rebuild", "2"),
                                          ("-pressure_warm_start", "quadratic")])
def test_bad_closure_option(tmp_path, option, value):
    r = parsph(0, ["taylor_green", "--steps", "1", "--out", str(tmp_path / "o"), option, value])
    assert r.returncode == 2 and f"{option} {value}: allowed" in r.stderr + r.stdout
    assert "Traceback" not in r.stderr + r.stdout
    assert not (tmp_path / "o").exists()


@pytest.mark.mpi
def test_taylor_green_3d_workload_runs(tmp_path):
    """The 3D benchmark case (the standard regularisation), coarsened to 12^3: runs on 2 ranks,
    keeps its momentum (zero) and its energy to what the closure damping takes from the start's
    fast band (the closure's answer to the disordered start; at 12^3 it is a few per cent of
    E_k(0) in 10 steps; a loss fails like a gain)."""
    text = (ROOT / "cases" / "taylor_green_3d.toml").read_text()
    text = re.sub(r"(?m)^spacing = .*$", f"spacing = {1 / 12!r}", text)
    case = tmp_path / "tg3d.toml"
    case.write_text(text)
    r = parsph(2, [str(case), "--steps", "10", "--out", str(tmp_path / "o")], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    m = re.search(r"max\|E - E0\| = \S+ J \(([0-9.e+-]+) of E_k\(0\)\).*max\|P - P0\| = (\S+);", r.stdout)
    # momentum: the shift's velocity correction is not antisymmetric, and off the lattice it acts from
    # the first step (M = 1 kg, speeds of order 1)
    assert float(m.group(1)) < 8e-2 and float(m.group(2)) < 1e-3


def test_a_failed_solve_with_a_reused_amg_setup_is_redone_with_a_fresh_one(tmp_path, monkeypatch):
    """A kept AMG set-up can go stale (a dam break at 0.0125 m with the fast preset failed
    its linear solve at step 116): the solve is redone once with a fresh set-up, and only
    then would the run stop."""
    from mpi4py import MPI
    from parsph.models.c0 import C0Model
    from parsph.solvers.pressure import ClosureError
    from parsph.testing import Setup, lattice_case
    case = lattice_case(tmp_path, n=16, disorder=0.2)
    s = Setup(case, MPI.COMM_SELF)
    model = C0Model(case, MPI.COMM_SELF)
    model.evaluate(s.p, s.halo, 0)                   # the first solve sets AMG up
    closure, real = model.closure, model.closure._solve
    attempts = []

    def stale_once(*a, fresh_pc=False, **k):
        out = real(*a, fresh_pc=fresh_pc, **k)
        attempts.append((closure._reuse_pc, fresh_pc))
        if closure._reuse_pc and not fresh_pc:
            raise ClosureError("linear solve failed with the kept set-up")
        return out
    monkeypatch.setattr(closure, "_solve", stale_once)
    model.evaluate(s.p, s.halo, 2)                   # same rows: the set-up is reused, fails, is redone
    assert attempts == [(True, False), (False, True)] and closure.pc_retries == 1
    assert closure.last["max_volume_error"] < 1e-8
    with pytest.raises(ClosureError):                # a fresh set-up that fails is final
        monkeypatch.setattr(closure, "_solve", lambda *a, **k: (_ for _ in ()).throw(ClosureError("x")))
        closure._reuse_pc = False
        model.evaluate(s.p, s.halo, 3)


def test_the_amg_matrix_is_dropped_after_its_set_up_and_the_set_up_kept(tmp_path):
    """With BoomerAMG set up once per fresh solve (the default), P goes once its hierarchy
    is built (issue 20: BoomerAMG holds its own copy of P's values): the closure then holds
    a one-entry-per-row stand-in, the reused solves keep the hierarchy (no set-up from the
    stand-in: as many Krylov iterations as with P kept) and the solution is the same."""
    from mpi4py import MPI
    from parsph.models.c0 import C0Model
    from parsph.testing import Setup, lattice_case
    case = lattice_case(tmp_path, n=16, disorder=0.2)
    runs = {}
    for keep in (False, True):
        s = Setup(case, MPI.COMM_SELF)
        model = C0Model(case, MPI.COMM_SELF)
        closure = model.closure
        if keep:        # a lag the run sets itself keeps P (PETSc's default lag, 1)
            closure.options.values["snes_lag_preconditioner"] = "1"
        its, nnz = [], []
        for step in range(4):
            model.evaluate(s.p, s.halo, step)
            its.append(closure.last["ksp_its"])
            nnz.append(closure.P.getInfo()["nz_used"])
        runs[keep] = (s.p.pressure[:s.p.n_owned].copy(), its, nnz, closure._p_dropped)
        closure.close()
    (p_drop, its_drop, nnz_drop, dropped), (p_keep, its_keep, nnz_keep, kept_dropped) = runs[False], runs[True]
    n = len(p_drop)
    assert dropped and not kept_dropped
    assert all(z == n for z in nnz_drop) and all(z > 10 * n for z in nnz_keep)
    assert its_drop == its_keep
    assert np.abs(p_drop - p_keep).max() <= 1e-9 * np.abs(p_keep).max()
