"""The extrapolated wall model ([walls] model = "extrapolated"; docs/theory.md, "The
extrapolated wall model"): the extrapolation, the closure's coupled rows, and the scenes."""
import numpy as np
import pytest

from conftest import ROOT, TIGHT_CLOSURE, parsph
from parsph.core import c0
from parsph.core.extrapolation import extrapolate, extrapolation_weights
from parsph.core.kernels import get_kernel
from parsph.core.neighbours import find_pairs


def _tank(dx=0.05, n=12, layers=3):
    """A fluid block n x n on a floor and two side walls `layers` deep: (x, fluid)."""
    i = np.arange(-layers, n + layers)
    j = np.arange(-layers, n)
    X, Y = np.meshgrid((i + 0.5) * dx, (j + 0.5) * dx, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel()], 1)
    fluid = (x[:, 0] > 0) & (x[:, 0] < n * dx) & (x[:, 1] > 0)
    return x, fluid


def _weights(x, fluid, h, g):
    pairs = find_pairs(x, len(x), h)
    pk = c0.kernel_on_pairs(pairs, get_kernel("wendland_c2"), h, 2)
    wall = ~fluid
    w1, b1, first = extrapolation_weights(pairs, pk, wall, fluid, 1000.0, g)
    w2, b2, second = extrapolation_weights(pairs, pk, wall & ~first, first, 1000.0, g)
    return pairs, w1 + w2, b1 + b2, first, second


def test_a_hydrostatic_field_is_extrapolated_exactly_and_the_rows_sum_to_one():
    """Into both wall layers (the fluid's within one support, the walls behind them within
    two): p_w = rho0 g (H - y_w) to round-off for the hydrostatic fluid field; every reached
    wall row of E sums to 1 (the constant stays a null vector of the closure's coupled rows);
    the clip keeps walls above the water at 0."""
    dx, H, g = 0.05, 0.6, np.array([0.0, -9.81])
    x, fluid = _tank(dx)
    h = 3 * dx
    pairs, w, b, first, second = _weights(x, fluid, h, g)
    p = np.where(fluid, 1000.0 * 9.81 * (H - x[:, 1]), 0.0)
    wall = ~fluid
    for _ in range(2):       # the first layer from the fluid, then the one behind it from the first
        ex = extrapolate(pairs, w, b, p, clip=False)
        p = np.where(wall, ex, p)
    reached = first | second
    exact = 1000.0 * 9.81 * (H - x[:, 1])
    assert reached[wall].sum() > 0.8 * wall.sum()
    assert np.abs(ex - exact)[reached].max() < 1e-9 * exact.max()
    rows = np.bincount(pairs.a, weights=w, minlength=len(x))
    assert np.abs(rows[reached] - 1.0).max() < 1e-12 and np.all(rows[~reached] == 0.0)
    # the second layer reads only walls (no fluid within the support)
    assert not np.any(second & first)
    # a uniform field is extrapolated as itself without gravity
    pairs, w, b, _, _ = _weights(x, fluid, h, None)
    u = np.where(fluid, 7.0, 0.0)
    for _ in range(2):
        u = np.where(wall, extrapolate(pairs, w, b, u, clip=False), u)
    assert np.abs(u[reached] - 7.0).max() < 1e-12
    # clip: fluid at p = 0 over walls with lever upwards (walls above the water) -> 0, not negative
    pairs, w, b, first, second = _weights(x, fluid, h, -g)
    assert extrapolate(pairs, w, b, np.zeros(len(x)), clip=True).min() == 0.0
    assert extrapolate(pairs, w, b, np.zeros(len(x)), clip=False)[first].min() < 0.0


SCENE = """
[case]
dimension = 2
[domain]
lower = [-0.3, -0.3]
upper = [1.3, 1.5]
[particles]
spacing = 0.1
[[fluid]]
lower = [0.0, 0.0]
upper = [0.8, 0.6]
pressure = "hydrostatic"
[[wall]]
lower = [-0.3, -0.3]
upper = [1.3, 0.0]
[[wall]]
lower = [-0.3, 0.0]
upper = [0.0, 1.0]
[[wall]]
lower = [1.0, 0.0]
upper = [1.3, 1.0]
[physics]
rho0 = 1000.0
c = 20.0
gravity = [0.0, -9.81]
[free_surface]
detect = true
[walls]
model = "extrapolated"
[time]
t_end = 0.01
"""


@pytest.mark.parametrize("jacobian", ["assembled", "matrix_free"])
def test_the_coupled_closure_jacobian_matches_finite_differences(tmp_path, jacobian):
    """The closure with extrapolated walls: its Jacobian (assembled and matrix-free) equals the
    finite differences of its residual, walls' rows and fluid rows alike; the pairs
    preconditioning matrix has the same wall rows; a wall row is 1 on its diagonal minus its
    extrapolation weights where not clipped."""
    from mpi4py import MPI
    from petsc4py import PETSc
    from parsph.case import load_case
    from parsph.models.extrapolated_walls import ExtrapolatedWalls
    from parsph.solvers.pressure import PressureClosure
    from parsph.testing import Setup
    comm = MPI.COMM_SELF
    path = tmp_path / "scene.toml"
    path.write_text(SCENE)
    case = load_case(path)
    s = Setup(case, comm)
    n, p = s.n, s.p
    fluid = p.kind[:n] == 0
    bounds = ExtrapolatedWalls(case, comm, case.support_radius)
    bounds.detect_surface(s.pairs, s.pk, p, fluid)
    bounds.begin_closure(s.pairs, s.pk, p, s.halo)
    assert np.all(p.surface[:n][~fluid] == 1.0) and 0 < (p.surface[:n][fluid] > 0).sum() < fluid.sum()
    V0 = p.mass[:n] / case.physics.rho0
    closure = PressureClosure(comm, case.physics.c, case.physics.rho0, jacobian=jacobian, pc_matrix="pairs", dim=2)
    cl = closure.problem_for(s.pairs, s.pk, p.mass, p.density, s.halo, V0, surface=p.surface[:n],
                             coupling=bounds.coupling)
    rng = np.random.default_rng(3)
    scale = case.physics.rho0 * case.physics.c ** 2
    phat = np.where(fluid, 1000.0 * 9.81 * (0.6 - p.position[:n, 1]) / scale, 0.0) + rng.normal(0, 0.003, n)
    X, F = PETSc.Vec().createSeq(n), PETSc.Vec().createSeq(n)

    def res(x):
        X.setArray(x)
        cl.residual(None, X, F)
        return F.getArray().copy()
    cl.fields(phat)
    active = cl._active.copy()
    assert 0 < (active & ~fluid).sum() < (~fluid).sum()       # some walls clipped (above the water), most not
    cl.matrices()
    J = cl.C if jacobian == "assembled" else PETSc.Mat().createPython(cl.sizes, cl.mf_ctx, comm=comm)
    J.setUp()
    dense = np.zeros((n, n))
    y = J.createVecLeft()
    for k in range(n):
        e = np.zeros(n)
        e[k] = 1.0
        X.setArray(e)
        J.mult(X, y)
        dense[:, k] = y.getArray()
    cl.fields(phat)
    eps = 1e-7
    fd = np.zeros_like(dense)
    for k in range(n):
        e = np.zeros(n)
        e[k] = eps
        fd[:, k] = (res(phat + e) - res(phat - e)) / (2 * eps)
    assert np.abs(dense - fd).max() < 1e-6 * np.abs(fd).max()
    wall = np.flatnonzero(~fluid)
    assert np.allclose(np.diag(dense)[wall], 1.0)
    assert np.allclose(dense[wall].sum(axis=1)[active[wall]], 0.0, atol=1e-12)     # rows of E sum to one
    P = np.zeros((n, n))
    rows, cols, vals = cl.P.getValuesCSR()
    for i in range(n):
        P[i, cols[rows[i]:rows[i + 1]]] = vals[rows[i]:rows[i + 1]]
    assert np.abs(P[wall] - dense[wall]).max() < 1e-12


def test_extrapolated_walls_run_equal_on_1_and_2_ranks_and_never_pull(tmp_path):
    """The small tank above with its column set moving: 40 steps on 1 and 2 ranks give the same
    particles; wall pressures are never negative (the clip); Newton converges in a few iterations every step (the
    clip makes the wall rows piecewise linear)."""
    from conftest import last_state
    text = SCENE.replace("t_end = 0.01", "t_end = 1.0").replace('pressure = "hydrostatic"', 'pressure = "hydrostatic"\nvelocity = [0.5, 0.0]')
    path = tmp_path / "scene.toml"
    path.write_text(text)
    runs = []
    for n in (1, 2):
        out = tmp_path / f"r{n}"
        r = parsph(n, [str(path), "--steps", "40", "--out", str(out), "--output-every", "40", *TIGHT_CLOSURE], timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
        runs.append(last_state(out, ("position", "pressure", "kind")))
        diag = np.genfromtxt(out / "diagnostics.csv", delimiter=",", names=True)
        assert diag["newton"].max() <= 5
    a, b = runs
    assert np.abs(a["position"] - b["position"]).max() < 1e-10
    assert np.abs(a["pressure"] - b["pressure"]).max() < 1e-6 * np.abs(a["pressure"]).max()
    wall = a["kind"] != 0
    assert a["pressure"][wall].min() >= -1e-3 and a["pressure"][wall].max() > 0.0


def test_the_walls_power_closes_the_budget_of_the_tank(tmp_path):
    """cases/hydrostatic.toml with extrapolated walls, 0.1 s: the walls' power sum (V0_w - V_w)
    dp_w/dt (diagnostics' work_walls, the model's departure from the Lagrangian's energy) is
    what E - E0 misses beside the artificial viscosity's work: the budget stays below a
    twentieth of the largest |work_walls|, which itself is no round-off."""
    text = (ROOT / "cases" / "hydrostatic.toml").read_text() + '\n[walls]\nmodel = "extrapolated"\n'
    path = tmp_path / "tank.toml"
    path.write_text(text)
    out = tmp_path / "tank"
    r = parsph(1, [str(path), "--t-end", "0.1", "--out", str(out), "--output-every", "1000"], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    g = np.genfromtxt(out / "diagnostics.csv", delimiter=",", names=True)
    walls = np.abs(g["work_walls"]).max()
    print("max |work_walls|", walls, "max |budget|", np.abs(g["budget"]).max())
    assert walls > 1e-3 and np.abs(g["budget"]).max() < 0.05 * walls


def test_a_restart_continues_the_extrapolated_walls_bitwise(tmp_path):
    """The small moving tank: 30 steps straight through, and restarted from a checkpoint
    written on the way, end in the same particles byte for byte, and with the same walls'
    work and budget (their power reads the last evaluation's wall pressures and volumes,
    which the particles, and so the checkpoint, carry)."""
    import csv
    from conftest import last_state
    text = SCENE.replace("t_end = 0.01", "t_end = 1.0").replace('pressure = "hydrostatic"', 'pressure = "hydrostatic"\nvelocity = [0.5, 0.0]')
    path = tmp_path / "scene.toml"
    path.write_text(text)
    for name, extra in (("a", []), ("b", ["--checkpoint-every", "7"])):
        r = parsph(0, [str(path), "--steps", "30", "--out", str(tmp_path / name), "--output-every", "30"] + extra)
        assert r.returncode == 0, r.stdout + r.stderr
    ck = sorted((tmp_path / "b" / "checkpoints").glob("*.h5"))[0]
    r = parsph(0, [str(path), "--steps", "30", "--restart", str(ck), "--out", str(tmp_path / "c"), "--output-every", "30"])
    assert r.returncode == 0, r.stdout + r.stderr
    keys = ("position", "velocity", "pressure")
    a, c = last_state(tmp_path / "a", keys), last_state(tmp_path / "c", keys)
    assert all(np.array_equal(a[k], c[k]) for k in keys)
    last = [list(csv.DictReader(open(tmp_path / d / "diagnostics.csv")))[-1] for d in ("a", "c")]
    assert last[0]["work_walls"] == last[1]["work_walls"] and float(last[0]["work_walls"]) != 0.0
    assert last[0]["budget"] == last[1]["budget"]
