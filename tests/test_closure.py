"""The volume closure: Jacobian, Newton convergence, Jacobian modes, AMG scaling, rank invariance."""
import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from parsph.models.c0 import target_volumes
from parsph.solvers.pressure import PressureClosure
from parsph.testing import Setup, lattice_case
from conftest import ROOT, mpirun, parsph

SCRIPT = str(ROOT / "tests" / "mpi" / "check_closure.py")
COMM = MPI.COMM_SELF


def closure_at(tmp_path, jacobian="assembled", pc_matrix="auto", n=10):
    case = lattice_case(tmp_path, n=n, disorder=0.25)
    s = Setup(case, COMM)
    V0 = target_volumes(COMM, s.p.mass[:s.n], s.p.density[:s.n], case.physics.rho0)
    closure = PressureClosure(COMM, case.physics.c, case.physics.rho0, jacobian=jacobian, pc_matrix=pc_matrix, dim=case.dimension)
    cl = closure.problem_for(s.pairs, s.pk, s.p.mass, s.p.density, s.halo, V0)     # one solve's VolumeProblem
    cl.nullspace = PETSc.NullSpace().create(constant=True, comm=COMM)
    return s, cl, V0


def residual(cl, V0, phat):
    return (cl.volumes(phat) - V0) / cl.Vbar


@pytest.mark.parametrize("jacobian", ["assembled", "matrix_free"])
def test_jacobian_matches_finite_differences(tmp_path, jacobian):
    s, cl, V0 = closure_at(tmp_path, jacobian=jacobian)
    rng = np.random.default_rng(1)
    phat = rng.normal(0, 0.3, s.n)
    cl.fields(phat)
    cl.matrices()
    if jacobian == "assembled":
        J = cl.C
    else:
        J = PETSc.Mat().createPython(cl.sizes, cl.mf_ctx, comm=COMM)
        J.setUp()
    dense = np.zeros((s.n, s.n))
    x, y = J.createVecRight(), J.createVecLeft()
    for k in range(s.n):
        e = np.zeros(s.n)
        e[k] = 1
        x.setArray(e)
        J.mult(x, y)
        dense[:, k] = y.getArray()
    eps = 1e-6
    fd = np.zeros_like(dense)
    for k in range(s.n):
        e = np.zeros(s.n)
        e[k] = eps
        fd[:, k] = (residual(cl, V0, phat + e) - residual(cl, V0, phat - e)) / (2 * eps)
    assert np.abs(dense - fd).max() < 1e-7 * np.abs(fd).max()
    assert np.abs(dense - dense.T).max() < 1e-14 * np.abs(dense).max()      # symmetric
    assert np.abs(dense.sum(axis=1)).max() < 1e-13 * np.abs(dense).max()    # constant null space
    ev = np.linalg.eigvalsh(dense)
    assert ev[0] > -1e-12 * ev[-1] and ev[1] > 1e-6 * ev[-1]                # PSD, one zero mode


def test_pairs_preconditioner_is_a_laplacian(tmp_path):
    s, cl, V0 = closure_at(tmp_path, pc_matrix="pairs")
    cl.pc_shift = 0.0
    cl.fields(np.random.default_rng(2).normal(0, 0.3, s.n))
    cl.matrices()
    P = cl.P.convert("dense").getDenseArray()
    assert np.abs(P - P.T).max() < 1e-14 * np.abs(P).max()
    assert np.abs(P.sum(axis=1)).max() < 1e-13 * np.abs(P).max()
    assert np.all(P - np.diag(np.diag(P)) <= 0)


@pytest.mark.parametrize("name", ["numba", "numpy"])
def test_q_on_the_pairs_is_the_petsc_q(tmp_path, name):
    """The matrix-free product's Q (PairMatrix: values per pair, ghost columns through the
    halo both ways) multiplies like the assembled PETSc Q, and its transpose like Q^T."""
    from parsph.core import backend
    from parsph.solvers.volume_problem import PairMatrix
    if name == "numba" and not backend.available():
        pytest.skip("numba not installed")
    backend.use(name)
    try:
        s, cl, V0 = closure_at(tmp_path)
        cl.fields(np.random.default_rng(3).normal(0, 0.3, s.n))
        qvals = cl.q_values()[1].copy()
        cl.assemble_Q(qvals)
        Q = PairMatrix(cl.pairs, qvals, cl.halo)
        x = np.random.default_rng(4).normal(size=s.n)
        X, W = cl.Q.createVecRight(), cl.Q.createVecLeft()
        X.setArray(x)
        cl.Q.mult(X, W)
        assert np.abs(Q.mult(x) - W.getArray()).max() < 1e-13 * np.abs(W.getArray()).max()
        cl.Q.multTranspose(W, X)
        assert np.abs(Q.rmult(W.getArray()) - X.getArray()).max() < 1e-13 * np.abs(X.getArray()).max()
        assert s.halo.n_ghost > 0          # the periodic images are ghost columns
    finally:
        backend.use("numba" if backend.available() else "numpy")


def test_sparser_preconditioner_drops_weak_pairs_and_stays_a_laplacian(tmp_path):
    """-pressure_pc_drop t keeps the pairs with w_ab >= t sqrt(D_a D_b): P has fewer entries,
    stays symmetric with non-positive off-diagonals, and each row keeps the dropped weights
    on its diagonal (row sum = the dropped weights, >= 0: definite, the constant nearly P's
    null mode)."""
    full = {}
    for drop in (0.0, 0.003):
        s, cl, V0 = closure_at(tmp_path, pc_matrix="pairs")
        cl.pc_shift, cl.pc_drop = 0.0, drop
        cl.fields(np.random.default_rng(2).normal(0, 0.3, s.n))
        cl.matrices()
        full[drop] = cl.P.convert("dense").getDenseArray()
    P0, P = full[0.0], full[0.003]
    assert np.count_nonzero(P) < 0.8 * np.count_nonzero(P0)
    assert np.abs(P - P.T).max() < 1e-14 * np.abs(P).max()
    off = P - np.diag(np.diag(P))
    assert np.all(off <= 0) and np.array_equal(np.diag(P), np.diag(P0))
    dropped = (P0 - np.diag(np.diag(P0))) - off          # the weights P lost, row by row (<= 0)
    assert np.abs(P.sum(axis=1) + dropped.sum(axis=1)).max() < 1e-13 * np.abs(P).max()
    assert P.sum(axis=1).min() >= -1e-13 * np.abs(P).max()


# comparisons across ranks and solver modes hold to the solve's tolerance: they solve to the
# absolute floor (no relative stop, docs/theory.md "The closure's tolerance")
TIGHT = ["-pressure_volume_rtol", "0"]


def test_newton_converges_quadratically(tmp_path):
    # Newton's own convergence, to the absolute floor: no relative stop
    r = mpirun(1, [SCRIPT, str(tmp_path / "c.npz"), "--n", "32", "--disorder", "0.3"] + TIGHT)
    assert r.returncode == 0, r.stdout + r.stderr
    print(r.stdout)
    h = np.load(tmp_path / "c.npz")["history"]
    assert len(h) >= 3 and h[-1] < 1e-9
    # every step with a residual well above round-off: r_{k+1} <= C r_k^2
    for a, b in zip(h[:-1], h[1:]):
        if a > 1e-7:
            assert b <= 2.0 * a * a, h


def _run(tmp_path, n, name, extra=()):
    out = tmp_path / f"{name}.npz"
    r = mpirun(n, [SCRIPT, str(out)] + list(extra) + TIGHT, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    print(r.stdout.strip())
    return np.load(out)


def _compare(a, b, p_tol=1e-7):
    assert np.array_equal(a["id"], b["id"])
    pscale = np.abs(a["p"]).max()
    assert np.abs(a["p"] - b["p"]).max() < p_tol * pscale
    assert np.abs(a["rho"] - b["rho"]).max() < 1e-13 * a["rho"].max()
    assert np.abs(a["V"] - b["V"]).max() < 1e-9 * a["V"].max()
    fscale = np.abs(a["force"]).max()
    assert np.abs(a["force"] - b["force"]).max() < 10 * p_tol * fscale


@pytest.mark.mpi
def test_equal_on_1_2_3_ranks(tmp_path):
    runs = {n: _run(tmp_path, n, f"r{n}", ["--n", "24"]) for n in (1, 2, 3)}
    for n in (2, 3):
        _compare(runs[1], runs[n])
    assert abs(runs[1]["p"].mean()) < 1e-9 * np.abs(runs[1]["p"]).max()   # gauge: mean p = 0


@pytest.mark.mpi
def test_equal_on_1_and_3_ranks_3d(tmp_path):
    a = _run(tmp_path, 1, "a3", ["--n", "8", "--dim", "3"])
    b = _run(tmp_path, 3, "b3", ["--n", "8", "--dim", "3"])
    _compare(a, b)


@pytest.mark.mpi
@pytest.mark.parametrize("name,extra", [
    ("matrix_free", ["--jacobian", "matrix_free"]),
    ("matrix_free_full_pc", ["--jacobian", "matrix_free", "-pressure_pc_matrix", "full"]),
    ("pairs_pc", ["-pressure_pc_matrix", "pairs"]),
    ("fd_operator", ["-pressure_snes_mf_operator"]),
    ("gmres", ["-pressure_ksp_type", "gmres"]),
    ("sparser_pc", ["--jacobian", "matrix_free", "-pressure_pc_drop", "0.003"]),
    ("pc_per_newton_step", ["--jacobian", "matrix_free", "-pressure_pc_newton_rebuild", "1"]),
])
def test_jacobian_modes_give_the_same_pressures(tmp_path, name, extra):
    ref = _run(tmp_path, 2, "ref", ["--n", "24"])
    other = _run(tmp_path, 2, name, ["--n", "24"] + extra)
    _compare(ref, other, p_tol=1e-6)


@pytest.mark.mpi
def test_boomeramg_iterations_nearly_independent_of_size(tmp_path):
    """KSP iterations per Newton step at 10^3, 10^4 and 10^5 particles (printed)."""
    rows = []
    for side in (32, 100, 316):
        d = _run(tmp_path, 2, f"amg{side}", ["--n", str(side)])
        rows.append((side * side, int(d["newton"]), int(d["ksp"]), float(d["solve_seconds"])))
    print("\n  N        Newton  KSP  KSP/Newton  solve[s]")
    for N, nw, k, t in rows:
        print(f"  {N:<8d} {nw:^6d} {k:^4d} {k / nw:^10.1f} {t:8.2f}")
    per = [k / nw for _, nw, k, _ in rows]
    assert max(per) <= 1.6 * min(per) + 1, rows


def test_solver_options_stay_out_of_the_global_database(tmp_path):
    """The closure's defaults and the case's options reach its SNES (ksp_rtol read back from
    the KSP) but not PETSc's options database, before or after a solve; two closures with
    different case options do not see each other's."""
    case = lattice_case(tmp_path, n=10, disorder=0.25)
    s = Setup(case, COMM)
    V0 = target_volumes(COMM, s.p.mass[:s.n], s.p.density[:s.n], case.physics.rho0)
    before = PETSc.Options().getAll()
    for rtol in (1e-5, 1e-7):
        cl = PressureClosure(COMM, case.physics.c, case.physics.rho0, options={"ksp_rtol": rtol, "pc_setup_every": 3}, dim=case.dimension)
        assert PETSc.Options().getAll() == before
        cl.solve(s.pairs, s.pk, s.p.mass, s.p.density, s.halo, V0, np.zeros(s.p.n))
        assert cl.snes.getKSP().getTolerances()[0] == pytest.approx(rtol)
        assert cl.pc_setup_every == 3
        assert PETSc.Options().getAll() == before
        assert cl.options.full()["pressure_ksp_rtol"] == str(rtol)
        cl.close()


def test_a_solve_returns_its_fields_and_keeps_no_pair_arrays(tmp_path):
    """solve() returns a ClosureSolution (p, V, p and log Z with ghost rows, the effort) and
    afterwards holds none of the solve's pair arrays (the next evaluation's pairs are built
    without them: issue 20); a second solve from the returned pressures is at once converged."""
    from parsph.solvers.pressure import ClosureSolution
    case = lattice_case(tmp_path, n=10, disorder=0.25)
    s = Setup(case, COMM)
    V0 = target_volumes(COMM, s.p.mass[:s.n], s.p.density[:s.n], case.physics.rho0)
    import gc
    from parsph.solvers.volume_problem import VolumeProblem

    def problems():         # alive anywhere in this process (other tests' closures hold theirs)
        return sum(isinstance(o, VolumeProblem) for o in gc.get_objects())
    cl = PressureClosure(COMM, case.physics.c, case.physics.rho0, options={"volume_rtol": 0}, dim=case.dimension)
    gc.collect()
    before = problems()
    sol = cl.solve(s.pairs, s.pk, s.p.mass, s.p.density, s.halo, V0, np.zeros(s.p.n))
    assert isinstance(sol, ClosureSolution)
    assert sol.pressure.shape == sol.volume.shape == (s.n,) and len(sol.pressure_full) == s.p.n
    assert np.array_equal(sol.pressure_full[:s.n], sol.pressure)
    assert np.abs(sol.volume - V0).max() / V0.max() < 1e-8 and sol.stats["newton_its"] >= 1
    gc.collect()
    # the solve's arrays went with its VolumeProblem: nothing (the SNES's callbacks included) keeps it
    assert cl.problem is None and problems() == before
    again = cl.solve(s.pairs, s.pk, s.p.mass, s.p.density, s.halo, V0, sol.pressure_full)
    assert again.stats["newton_its"] <= 1 and np.allclose(again.pressure, sol.pressure, atol=1e-8 * case.physics.c ** 2)
    cl.close()


@pytest.mark.mpi
def test_2d_amg_iterations_on_two_ranks_stay_near_one_ranks(tmp_path):
    """The 2D Taylor-Green vortex at 160^2, 10 steps: the CG iterations per step on 2 ranks
    within 20 % of 1 rank's (BoomerAMG's 2D default, Falgout coarsening: 7.9 -> 9.0; HMIS,
    the default before: 7.9 -> 10.0, the 2-rank efficiency's shortfall in docs/performance.md)."""
    import re
    from parsph.benchmarks.runner import case_text
    case = tmp_path / "tg160.toml"
    case.write_text(case_text("taylor_green", 1.0 / 160))
    ksp = {}
    for ranks in (1, 2):
        r = parsph(ranks, [str(case), "--steps", "10", "--out", str(tmp_path / f"o{ranks}"), "--output-every", "100"],
                   timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
        ksp[ranks] = float(re.search(r"closure: [0-9.]+ Newton, ([0-9.]+) KSP", r.stdout).group(1))
    print(f"KSP iterations per step: {ksp}")
    assert ksp[2] <= 1.2 * ksp[1], ksp


def test_a_closure_whose_retry_fails_too_stops_with_its_diagnosis(tmp_path):
    """GAMG on the closure diverges on the first solve and on its retry with a fresh set-up:
    the run stops with the closure's message and no traceback (the retry used to apply the
    failed solve's operator after its pair data had been freed: a TypeError)."""
    r = parsph(0, ["taylor_green", "--steps", "2", "--out", str(tmp_path / "o"), "-pressure_pc_type", "gamg"])
    assert r.returncode not in (0, 1), r.stdout + r.stderr
    assert "pressure closure failed at step 0" in r.stderr and "Traceback" not in r.stdout + r.stderr, r.stderr


def test_cg_stops_on_the_true_residual_and_the_option_wins(tmp_path):
    """CG's tolerances are on the unpreconditioned residual (the volume error Newton reads, in
    which its absolute tolerance is set): the preconditioned norm carries the AMG's scaling,
    where at 10⁶ particles that tolerance lay below round-off and CG stopped with an
    indefinite PC. The true residual at the KSP's stop is within its tolerances, and
    -pressure_ksp_norm_type (here the case's options) still chooses."""
    case = lattice_case(tmp_path, n=16, disorder=0.25)
    s = Setup(case, COMM)
    V0 = target_volumes(COMM, s.p.mass[:s.n], s.p.density[:s.n], case.physics.rho0)
    for given, want in (({}, PETSc.KSP.NormType.UNPRECONDITIONED),
                        ({"ksp_norm_type": "preconditioned"}, PETSc.KSP.NormType.PRECONDITIONED)):
        cl = PressureClosure(COMM, case.physics.c, case.physics.rho0, options=given, dim=case.dimension)
        cl.solve(s.pairs, s.pk, s.p.mass, s.p.density, s.halo, V0, np.zeros(s.p.n))
        ksp = cl.snes.getKSP()
        assert ksp.getType() == "cg" and ksp.getNormType() == want
        assert ksp.getConvergedReason() > 0
        cl.close()
