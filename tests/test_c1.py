"""The C1 shape functions and forces (issue 9) on a disordered periodic lattice with random
pressures, and their boundary detection on a free block."""
import numpy as np
import pytest
from mpi4py import MPI

from parsph.core import c0, c1
from parsph.testing import Setup, lattice_case

COMM = MPI.COMM_SELF


def c1_fields(s, p_owned, density="kernel"):
    """Every C1 quantity at given owned pressures, ghost rows filled as a model would;
    density: a [model] c1_density choice."""
    n, pairs, c = s.n, s.pairs, s.case.physics.c
    p = np.zeros(s.p.n)
    p[:n] = p_owned
    s.halo.update(p)

    full = s.halo.extend       # owned rows -> owned + ghost rows

    rho = s.p.density
    if density != "kernel":
        lam0, logZ0, _ = c1.zero_pressure(pairs, s.pk, s.case.support_radius)
        lam0, logZ0 = full(lam0), full(logZ0)
        if density == "partition":
            rho = full(s.p.mass[:n] * np.exp(logZ0[:n]) / s.pk.hd)
    lam_o, logZ_o, bounded, its = c1.solve_lambda(pairs, s.pk, p, rho, c, s.case.support_radius)
    lam, logZ = full(lam_o), full(logZ_o)
    phi_at = c1.shape_at(pairs, s.pk, p, rho, logZ, c, lam)
    pbar = full(c0.smooth(pairs, phi_at, p))
    U = c0.potential_terms(pairs, s.pk, s.p.mass, rho, logZ, c)
    if density == "partition":
        f = c1.forces_partition(pairs, s.pk, s.p.mass, rho, p, logZ, pbar, c, lam, logZ0, lam0)
    else:
        f = c1.forces(pairs, s.pk, s.p.mass, rho, p, logZ, pbar, c, lam)
    if density == "offset":
        zero = np.zeros(s.p.n)
        f = f - c1.forces(pairs, s.pk, s.p.mass, rho, zero, logZ0, zero, c, lam0)
        U = U - c0.potential_terms(pairs, s.pk, s.p.mass, rho, logZ0, c)
    return dict(p=p, lam=lam, logZ=logZ, bounded=bounded, its=its, phi_at=phi_at, force=f, U=U, rho=rho)


@pytest.fixture(params=[("wendland_c2", 2), ("wendland_c4", 2), ("wendland_c2", 3)], ids=lambda v: f"{v[0]}-{v[1]}d")
def setup(request, tmp_path):
    kernel, dim = request.param
    case = lattice_case(tmp_path, n=12 if dim == 2 else 6, dim=dim, disorder=0.25, kernel=kernel,
                        support=3.0 if dim == 2 else 2.6)
    s = Setup(case, COMM)
    p = np.random.default_rng(3).normal(0, 0.2, s.n) * case.physics.rho0 * case.physics.c ** 2
    return s, p


def test_first_moment_and_partition_of_unity(setup):
    """sum_i phi_i(r_j) r_i = r_j to 1e-10 h and sum_i phi_i(r_j) = 1 at every bulk point."""
    s, p = setup
    F = c1_fields(s, p)
    assert not F["bounded"].any() and F["its"] < 20
    x = s.p.position
    moment = np.stack([np.bincount(s.pairs.a, weights=F["phi_at"] * x[s.pairs.b, k], minlength=s.n)
                       for k in range(s.case.dimension)], axis=1)
    assert np.abs(moment - x[:s.n]).max() < 1e-10 * s.case.support_radius
    assert np.abs(np.bincount(s.pairs.a, weights=F["phi_at"], minlength=s.n) - 1).max() < 1e-13


def test_linear_fields_are_reproduced_exactly(setup):
    s, p = setup
    F = c1_fields(s, p)
    x = s.p.position
    f = 3.0 + x @ np.array([2.0, -5.0, 0.5][:s.case.dimension])
    assert np.abs(c0.smooth(s.pairs, F["phi_at"], f) - f[:s.n]).max() < 1e-10 * np.abs(f).max()
    # C0 does not: the same field smoothed with the C0 shape functions is off by O(h) somewhere
    logZ = np.zeros(s.p.n)
    logZ[:s.n] = c0.log_partition(s.pairs, s.pk, F["p"], s.p.density, s.case.physics.c)
    s.halo.update(logZ)
    phi0 = c0.shape_at(s.pairs, s.pk, F["p"], s.p.density, logZ, s.case.physics.c)
    assert np.abs(c0.smooth(s.pairs, phi0, f) - f[:s.n]).max() > 1e-3 * np.abs(f).max()


@pytest.mark.parametrize("density", ["kernel", "partition", "offset"])
def test_forces_are_minus_gradient_of_potential(setup, density):
    """Central differences of U at fixed p, lam (and lam0) re-optimised at every perturbed
    position (the envelope theorem makes that the derivative at fixed lam); U summed per
    particle; for every density choice."""
    s, p = setup
    F = c1_fields(s, p, density)
    x0 = s.owned["position"].copy()

    def U(x):
        s.rebuild(x)
        return c1_fields(s, p, density)["U"]

    eps = 1e-4 * s.case.particles.spacing
    scale = np.abs(F["force"]).max()
    worst = 0.0
    for k in (0, 7, s.n // 2):
        for a in range(s.case.dimension):
            xp, xm = x0.copy(), x0.copy()
            xp[k, a] += eps
            xm[k, a] -= eps
            fd = -(U(xp) - U(xm)).sum() / (2 * eps)
            worst = max(worst, abs(fd - F["force"][k, a]) / scale)
    s.rebuild(x0)
    assert worst <= 1e-6, worst


def test_momentum_is_conserved_and_the_spring_term_sums_to_zero(setup):
    s, p = setup
    for density in ("partition", "offset"):
        f = c1_fields(s, p, density)["force"]
        assert np.abs(f.sum(0)).max() < 1e-11 * np.abs(f).sum()
    F = c1_fields(s, p)
    f = F["force"]
    assert np.abs(f.sum(0)).max() < 1e-11 * np.abs(f).sum()
    n, c2 = s.n, s.case.physics.c ** 2
    lam, logZ = F["lam"], F["logZ"]
    phi_of = c1.shape_of(s.pairs, s.pk, F["p"], s.p.density, logZ, s.case.physics.c, lam)
    mb = s.p.mass[s.pairs.b]
    f4 = c2 * (c0.group_sum(s.pairs, (mb * phi_of)[:, None] * lam[s.pairs.b]) - s.p.mass[:n, None] * lam[:n])
    assert np.abs(f4).max() > 0 and np.abs(f4.sum(0)).max() < 1e-11 * np.abs(f4).sum()


def test_forces_do_not_vanish_at_zero_pressure_where_lambda_does_not(setup):
    """The open question of issue 9: with rho_j = m_j sum_i W_ij, p = 0 leaves forces where the
    lattice is disordered (lam != 0); C0's vanish there identically."""
    s, _ = setup
    F = c1_fields(s, np.zeros(s.n))
    assert np.abs(F["lam"][:s.n]).max() * s.case.support_radius > 1e-3
    scale = s.case.physics.c ** 2 * s.p.mass[0] ** 2 / s.p.density[0] / s.case.support_radius
    assert np.abs(F["force"]).max() > 1e-3 * scale
    # the partition density (rho = m Z0) and the offset potential remove them: to round-off
    for density in ("partition", "offset"):
        assert np.abs(c1_fields(s, np.zeros(s.n), density)["force"]).max() < 1e-12 * scale, density


BLOCK = """
[case]
dimension = 2
[domain]
lower = [0.0, 0.0]
upper = [3.0, 3.0]
[particles]
spacing = 0.1
[[fluid]]
lower = [1.0, 1.0]
upper = [2.0, 2.0]
[physics]
c = 10.0
[model]
regularisation = "none"
[time]
dt = 0.001
t_end = 0.01
"""


def test_boundary_detection_by_lambda(tmp_path):
    """On a free 10 x 10 block, the points whose minimum of log Z recedes past the cap are
    exactly those on the outer ring (corners and edges); the bulk converges. The normal
    estimate lam/|lam| points outwards (lam concentrates phi on the point itself, away from
    its inner neighbours)."""
    from parsph.case.loader import load_case
    path = tmp_path / "block.toml"
    path.write_text(BLOCK)
    s = Setup(load_case(path), COMM)
    F = c1_fields(s, np.zeros(s.n))
    x = s.owned["position"]
    ring = (np.abs(x - 1.5) > 0.4).any(axis=1)
    assert np.array_equal(F["bounded"], ring)
    lam = F["lam"][:s.n]
    outward = (x - 1.5)[ring]
    assert np.all((lam[ring] * outward).sum(1) > 0)


def _c1_run(tmp_path, ranks, steps=10, density="kernel", extra="", stderr=False):
    """Taylor-Green 16^2 with the C1 closure; extra: lines for [time]. Returns the last
    state and the diagnostics rows (or, with stderr, the run's stderr)."""
    from conftest import ROOT, last_state, parsph
    text = (ROOT / "cases" / "taylor_green.toml").read_text().replace("spacing = 0.03125", "spacing = 0.0625")
    case = tmp_path / "taylor_green_c1.toml"
    case.write_text(text.replace("[time]", "[time]\n" + extra) + f'\n[model]\nclosure = "C1"\nc1_density = "{density}"\n')
    out = tmp_path / f"{density}{ranks}"
    r = parsph(ranks, [str(case), "--out", str(out), "--steps", str(steps), "--output-every", str(steps)], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    if stderr:
        return r.stderr
    import csv
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    return last_state(out), rows


@pytest.mark.mpi
def test_c1_model_runs_conserves_momentum_and_is_rank_invariant(tmp_path):
    """Taylor-Green 16^2 with the C1 closure: the closure converges every step, momentum is
    kept to round-off, the energy error stays small, and 1 and 3 ranks agree to the closure
    tolerance (2 ranks: the density choices' test)."""
    a, rows = _c1_run(tmp_path, 1)
    P = np.array([[float(r["px"]), float(r["py"])] for r in rows])
    E = np.array([float(r["total"]) for r in rows])
    assert np.abs(P - P[0]).max() < 1e-12
    assert np.abs(E - E[0]).max() < 1e-4 * float(rows[0]["kinetic"])
    for ranks in (3,):
        b, _ = _c1_run(tmp_path, ranks)
        assert np.abs(a["position"] - b["position"]).max() < 1e-10
        assert np.abs(a["velocity"] - b["velocity"]).max() < 1e-7
        assert np.abs(a["pressure"] - b["pressure"]).max() < 1e-5 * 100.0     # rho c^2 = 100 Pa


@pytest.mark.mpi
@pytest.mark.parametrize("density", ["partition", "offset"])
def test_c1_density_choices_run_conserve_and_are_rank_invariant(tmp_path, density):
    a, rows = _c1_run(tmp_path, 1, density=density)
    P = np.array([[float(r["px"]), float(r["py"])] for r in rows])
    E = np.array([float(r["total"]) for r in rows])
    assert np.abs(P - P[0]).max() < 1e-12
    assert np.abs(E - E[0]).max() < 1e-4 * float(rows[0]["kinetic"])
    b, _ = _c1_run(tmp_path, 2, density=density)
    assert np.abs(a["position"] - b["position"]).max() < 1e-10
    assert np.abs(a["pressure"] - b["pressure"]).max() < 1e-5 * 100.0


def test_c1_closure_is_a_bilaplacian_for_long_waves():
    """C0's Jacobian goes as k^2 for long waves, C1's as k^4 (lam cancels linear pressure
    tilts): the source of C1's long-wave stiffness (docs/theory.md)."""
    from parsph.benchmarks.stiffness import long_wave_response
    J = long_wave_response(32, 3.0, ks=(1, 2))
    assert 3.5 < J["C0"][1] / J["C0"][0] < 4.5
    assert 13.0 < J["C1"][1] / J["C1"][0] < 17.0


def test_c1_cfl_rule_keeps_32x32_stable_where_the_plain_rule_blew_up(tmp_path):
    """Taylor-Green 32^2 at CFL 0.5 stopped at step 4 (energy) before the h/L factor; with it,
    dt = 0.5 dx/(c + |v|) h/L and the energy error stays small over 30 steps."""
    import csv
    from conftest import ROOT, parsph
    text = (ROOT / "cases" / "taylor_green.toml").read_text()
    case = tmp_path / "tg32_c1.toml"
    case.write_text(text.replace("[time]", "[time]\ncfl = 0.5") + '\n[model]\nclosure = "C1"\n')
    out = tmp_path / "out"
    r = parsph(1, [str(case), "--out", str(out), "--steps", "30", "--output-every", "30"], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    dx, c, h, L = 1 / 32, 10.0, 3 / 32, 1.0
    dt = float(rows[1]["dt"])
    assert 0.5 * dx / (c + 1.0) * h / L * 0.99 < dt < 0.5 * dx / c * h / L * 1.0001
    E = np.array([float(r["total"]) for r in rows])
    assert np.abs(E - E[0]).max() < 1e-5 * float(rows[0]["kinetic"])


def test_fixed_dt_above_the_c1_limit_is_warned(tmp_path):
    err = _c1_run(tmp_path, 1, steps=1, extra="dt = 0.004", stderr=True)
    assert "C1 closure's stability limit" in err and "0.6 h^2/(c L)" in err


def test_exact_c1_jacobian_matches_finite_differences(tmp_path):
    """J = D - Q^T Q - R^T R (matrix-free) equals central differences of the C1 residual
    (V(p) - V0)/Vbar with lam re-solved at every p; symmetric, zero row sums. C0's form
    alone (R left out) misses by the dlam/dp term."""
    from petsc4py import PETSc
    from parsph.models.c0 import target_volumes
    from parsph.models.c1 import C1Shapes
    from parsph.solvers.pressure import PressureClosure
    case = lattice_case(tmp_path, n=10, disorder=0.25)
    s = Setup(case, COMM)
    V0 = target_volumes(COMM, s.p.mass[:s.n], s.p.density[:s.n], case.physics.rho0)
    shapes = C1Shapes(case.support_radius, case.dimension, exact_jacobian=True)
    closure = PressureClosure(COMM, case.physics.c, case.physics.rho0, jacobian="matrix_free", shapes=shapes, dim=case.dimension)
    cl = closure.problem_for(s.pairs, s.pk, s.p.mass, s.p.density, s.halo, V0)     # one solve's VolumeProblem
    cl.nullspace = PETSc.NullSpace().create(constant=True, comm=COMM)
    phat = np.random.default_rng(1).normal(0, 0.3, s.n)
    cl.fields(phat)
    cl.matrices()
    J = PETSc.Mat().createPython(cl.sizes, cl.mf_ctx, comm=COMM)
    J.setUp()

    def dense_of(mat):
        out = np.zeros((s.n, s.n))
        x, y = mat.createVecRight(), mat.createVecLeft()
        for k in range(s.n):
            e = np.zeros(s.n)
            e[k] = 1
            x.setArray(e)
            mat.mult(x, y)
            out[:, k] = y.getArray()
        return out
    dense = dense_of(J)
    eps = 1e-6
    fd = np.zeros_like(dense)
    for k in range(s.n):
        e = np.zeros(s.n)
        e[k] = eps
        fd[:, k] = ((cl.volumes(phat + e) - V0) - (cl.volumes(phat - e) - V0)) / (2 * eps * cl.Vbar)
    assert np.abs(dense - fd).max() < 1e-6 * np.abs(fd).max()
    assert np.abs(dense - dense.T).max() < 1e-13 * np.abs(dense).max()
    assert np.abs(dense.sum(axis=1)).max() < 1e-12 * np.abs(dense).max()
    cl.fields(phat)
    cl.matrices()
    cl.mf_ctx.R = None                                   # C0's form with the C1 shape functions
    assert np.abs(dense_of(J) - fd).max() > 1e-2 * np.abs(fd).max()


def test_bad_c1_jacobian_option_stops_before_any_output(tmp_path):
    from conftest import ROOT, parsph
    text = (ROOT / "cases" / "taylor_green.toml").read_text() + '\n[model]\nclosure = "C1"\n'
    case = tmp_path / "c1.toml"
    case.write_text(text)
    r = parsph(0, [str(case), "--out", str(tmp_path / "o"), "--steps", "1", "-pressure_c1_jacobian", "newton"])
    assert r.returncode == 2 and "-pressure_c1_jacobian newton: allowed: exact" in r.stderr
    assert not (tmp_path / "o").exists()


def test_c1_boundary_detection_beats_c0_on_initial_scenes():
    """Against the outer layer of the initial drop and dam-break column: |lam| h >= 2 flags it
    exactly; C0's div r criterion misses part of it (measured, parsph.benchmarks.boundary)."""
    from parsph.benchmarks.boundary import measure
    for name in ("elliptic_drop", "dam_break_2d"):
        rows = {r["method"]: r for r in measure(name, thresholds=(2.0,))}
        c1row, c0row = rows["C1 |lam| h >= 2"], next(r for k, r in rows.items() if k.startswith("C0"))
        assert c1row["precision"] == 1.0 and c1row["recall"] == 1.0
        assert c0row["precision"] == 1.0 and c0row["recall"] < 1.0


def test_lambda_threshold_flags_the_outer_ring_of_a_block(tmp_path):
    from parsph.case.loader import load_case
    path = tmp_path / "block.toml"
    path.write_text(BLOCK)
    s = Setup(load_case(path), COMM)
    F = c1_fields(s, np.zeros(s.n))
    flag, normal = c1.boundary(F["lam"][:s.n], s.case.support_radius)
    x = s.owned["position"]
    ring = (np.abs(x - 1.5) > 0.4).any(axis=1)
    assert np.array_equal(flag, ring)
    assert np.allclose(np.linalg.norm(normal[ring], axis=1), 1.0) and np.all((normal[ring] * (x - 1.5)[ring]).sum(1) > 0)


@pytest.mark.mpi
def test_c1_3d_equal_on_1_and_3_ranks(tmp_path):
    """Taylor-Green 3D, 10^3 particles, C1 (partition density), 3 steps: 3 ranks agree with 1."""
    from conftest import ROOT, TIGHT_CLOSURE, last_state, parsph
    text = (ROOT / "cases" / "taylor_green_3d.toml").read_text()
    case = tmp_path / "tg3d_c1.toml"
    case.write_text(text.replace("spacing = 0.021739130434782608", "spacing = 0.1") + '\n[model]\nclosure = "C1"\n')
    state = []
    for ranks in (1, 3):
        out = tmp_path / f"r{ranks}"
        r = parsph(ranks, [str(case), "--out", str(out), "--steps", "3", "--output-every", "3", *TIGHT_CLOSURE], timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
        state.append(last_state(out))
    assert np.abs(state[0]["position"] - state[1]["position"]).max() < 1e-12
    assert np.abs(state[0]["velocity"] - state[1]["velocity"]).max() < 1e-8
    assert np.abs(state[0]["pressure"] - state[1]["pressure"]).max() < 1e-6 * 100.0


def test_assembled_c1_jacobian_is_exact(tmp_path):
    """-pressure_jacobian assembled with C1: D - Q^T Q - R^T R assembled (R^T R was missing,
    and Newton then converged linearly, by 0.83 per iteration); quadratic now: the same
    pressures as matrix-free, within 4 Newton iterations per step (-pressure_snes_max_it 4)."""
    from conftest import ROOT, last_state, parsph
    text = (ROOT / "cases" / "taylor_green.toml").read_text().replace("spacing = 0.03125", "spacing = 0.0625")
    case = tmp_path / "tg_c1.toml"
    case.write_text(text + '\n[model]\nclosure = "C1"\n')
    p = []
    for mode in ("matrix_free", "assembled"):
        out = tmp_path / mode
        r = parsph(1, [str(case), "--out", str(out), "--steps", "5", "--output-every", "5",
                       "-pressure_jacobian", mode, "-pressure_snes_max_it", "4"], timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
        p.append(last_state(out, ("pressure",))["pressure"])
    assert np.abs(p[0] - p[1]).max() < 1e-6 * 100.0


def test_c1_closure_failure_names_the_points_lambda_sees_as_boundaries(tmp_path):
    """Disorder 0.5 dx with a 2 dx support: the C1 closure fails at step 0, and the
    diagnosis says how many particles lambda treats as boundary points and what to do."""
    from conftest import ROOT, parsph
    text = (ROOT / "cases" / "taylor_green.toml").read_text().replace("spacing = 0.03125", "spacing = 0.0625")
    text = text.replace("[exact]", "[kernel]\nsupport = 2.0\n\n[exact]").replace("[[fluid]]", "[[fluid]]\ndisorder = 0.5")
    case = tmp_path / "tg_c1_disordered.toml"
    case.write_text(text + '\n[model]\nclosure = "C1"\n')
    r = parsph(1, [str(case), "--out", str(tmp_path / "out"), "--steps", "5"], timeout=300)
    assert r.returncode != 0
    assert "pressure closure failed at step 0" in r.stderr
    assert "|lambda| h >= 2" in r.stderr and "use a larger [kernel] support" in r.stderr


def test_c1_restart_is_bitwise(tmp_path):
    """A C1 run restarted from its step-10 checkpoint ends bitwise where the uninterrupted
    run does (the lam warm starts are not checkpointed: every lam is solved to tolerance
    from the same state)."""
    import shutil
    from conftest import ROOT, last_state, parsph
    text = (ROOT / "cases" / "taylor_green.toml").read_text().replace("spacing = 0.03125", "spacing = 0.0625")
    case = tmp_path / "tg_c1.toml"
    case.write_text(text + '\n[model]\nclosure = "C1"\n')
    a, b = tmp_path / "a", tmp_path / "b"
    r = parsph(1, [str(case), "--out", str(a), "--steps", "20", "--checkpoint-every", "10", "--output-every", "20"])
    assert r.returncode == 0, r.stdout + r.stderr
    shutil.copytree(a, b)
    ckpt = next(p for p in (b / "checkpoints").glob("*.h5") if p.name.endswith("00000010.h5"))
    r = parsph(1, [str(case), "--out", str(b), "--steps", "20", "--restart", str(ckpt), "--output-every", "20"])
    assert r.returncode == 0, r.stdout + r.stderr
    states = [last_state(a), last_state(b)]
    for k in states[0]:
        assert np.array_equal(states[0][k], states[1][k]), k
