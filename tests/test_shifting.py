"""Particle shifting: the pair sums on known configurations, and what it does to a
straining flow (Taylor-Green)."""
import numpy as np
import pytest
from scipy.spatial import cKDTree

from parsph.core import shifting
from parsph.core.kernels import get_kernel
from parsph.testing import Setup, lattice_case
from test_dynamics import run


@pytest.fixture
def comm():
    from mpi4py import MPI
    return MPI.COMM_SELF


def W_dx(s):
    return float(s.kernel.value(np.array([s.case.particles.spacing]), s.case.support_radius, 2)[0])


def test_uniform_lattice_has_no_concentration_gradient(tmp_path, comm):
    s = Setup(lattice_case(tmp_path, n=16, disorder=0.0), comm)
    for R in (0.0, 0.2):
        g = shifting.concentration_gradient(s.pairs, s.pk, s.p.mass, s.p.density, W_dx(s), R, 4)
        assert np.abs(g).max() * s.case.particles.spacing < 1e-12


def test_shift_moves_a_displaced_particle_back(tmp_path, comm):
    """One particle moved by 0.2 dx off its site: its shift points back towards the site."""
    s = Setup(lattice_case(tmp_path, n=16, disorder=0.0), comm)
    x = s.owned["position"].copy()
    dx = s.case.particles.spacing
    k = 37
    offset = np.array([0.2, 0.1]) * dx
    x[k] += offset
    s.rebuild(x)
    g = shifting.concentration_gradient(s.pairs, s.pk, s.p.mass, s.p.density, W_dx(s))
    dr = shifting.displacement(g, 2.0 * s.case.support_radius * 1.0, 1e-3, cap=0.1 * dx)
    assert np.dot(dr[k], offset) < -0.5 * np.linalg.norm(dr[k]) * np.linalg.norm(offset)
    assert np.linalg.norm(dr[k]) >= np.linalg.norm(dr, axis=1).max() * (1 - 1e-12)   # the largest shift


def test_displacement_is_capped():
    g = np.array([[1e9, 0.0], [1e-3, 0.0]])
    dr = shifting.displacement(g, 2.0 * 0.1 * 1.0, 1e-3, cap=0.01)
    assert np.isclose(np.linalg.norm(dr[0]), 0.01)
    assert np.isclose(dr[1, 0], -2.0 * 0.1 * 1e-3 * 1e-3)


def test_velocity_gradient_of_a_linear_field(tmp_path, comm):
    """v = G x (ghosts at their periodic images, so the field is linear in the local frame)."""
    s = Setup(lattice_case(tmp_path, n=16, disorder=0.0), comm)
    G = np.array([[0.3, -1.2], [0.7, -0.3]])
    v = s.p.position @ G.T
    grad = shifting.velocity_gradient(s.pairs, s.pk, s.p.mass, s.p.density, v)
    err = np.abs(grad - G[None]).max() / np.abs(G).max()
    print("relative error of the kernel velocity gradient on the lattice", err)
    assert err < 1e-2


def _min_neighbour_distance(x):
    x = (x + 0.5) % 1.0
    d, _ = cKDTree(x, boxsize=1.0).query(x, k=2)
    return d[:, 1].min()


def test_shifting_keeps_taylor_green_particles_apart(tmp_path):
    """Taylor-Green 16^2 to t = 0.3: the flow strains the lattice 6.6-fold at the
    saddles; without shifting particles close up into chains, with it they keep a
    larger minimum distance and the velocity error is smaller."""
    out = {}
    for A in (0.0, 2.0):
        d = run(tmp_path, 1, f"tg{A}", "--n", 16, "--steps", 300, "--dt", 1e-3, "--shifting", A)
        x, v = d["x"], d["v"]
        X, Y = 2 * np.pi * x[:, 0], 2 * np.pi * x[:, 1]
        ve = np.stack([np.sin(X) * np.cos(Y), -np.cos(X) * np.sin(Y)], 1)
        out[A] = (_min_neighbour_distance(x) * 16, np.sqrt(((v - ve) ** 2).sum() / (ve ** 2).sum()))
    print("min neighbour distance / dx, velocity error:", out)
    assert out[2.0][0] > 1.1 * out[0.0][0]
    assert out[2.0][1] < out[0.0][1]


def test_shift_length_sets_the_diffusivity_and_the_step_bound():
    """dr = -A H U dt grad C with H the support radius (the model's own length), and the CFL
    rule keeps D dt lambda_max below 2: the step it allows is SHIFT_SAFETY 2 H^2 / (lambda A H U)."""
    from types import SimpleNamespace
    from parsph.terms.shifting import Shifting
    from parsph.run import case_timestep
    from parsph.timestep import SHIFT_SAFETY, shift_limit
    g = np.array([[1.0, 0.0]])
    assert np.isclose(shifting.displacement(g, 2.0 * 0.07 * 1.0, 1e-3, cap=1.0)[0, 0], -2.0 * 0.07 * 1e-3)
    from parsph.case.case import Scales, ShiftingSettings
    case = SimpleNamespace(time=SimpleNamespace(dt=None, cfl=100.0, cfl_force=0.25),
                           particles=SimpleNamespace(spacing=0.02), physics=SimpleNamespace(c=3.5))
    term = Shifting(ShiftingSettings(coefficient=2.0, tensile=0.0, exponent=4),
                    Scales(dimension=2, dx=0.02, H=0.07, support=3.5, rho0=1.0, c=3.5), get_kernel("wendland_c2"))
    model = SimpleNamespace(step_bounds=lambda: {"shift": term.step_bound()})
    rule = case_timestep(case, model)
    A_l, H, lam = rule.shift
    assert (A_l, H) == (2.0 * 0.07, 0.07) and 7.2 < lam < 7.7
    assert np.isclose(shift_limit(A_l, H, 1.0, lam), SHIFT_SAFETY * 2 * H * H / (lam * A_l))
    assert case_timestep(case, SimpleNamespace(step_bounds=dict)).shift is None


@pytest.mark.parametrize("kernel,support,dim", [("wendland_c2", 3.5, 2), ("wendland_c4", 4.0, 2), ("wendland_c2", 3.0, 3)])
def test_shift_stiffness_is_the_lattice_operators_largest_eigenvalue(tmp_path, comm, kernel, support, dim):
    """The symbol behind the step bound against the operator itself: power iteration of
    grad C under small displacements of the lattice (summation density recomputed)."""
    s = Setup(lattice_case(tmp_path, n=24 if dim == 2 else 10, dim=dim, disorder=0.0, support=support,
                           kernel=kernel), comm)
    x0, dx, H = s.owned["position"].copy(), s.case.particles.spacing, s.case.support_radius
    W = float(s.kernel.value(np.array([dx]), H, dim)[0])
    d = np.random.default_rng(1).standard_normal(x0.shape)
    for _ in range(40 if dim == 2 else 25):
        d /= np.linalg.norm(d)
        amp = 1e-5 * dx * np.sqrt(len(d))
        s.rebuild(x0 + amp * d)
        g = shifting.concentration_gradient(s.pairs, s.pk, s.p.mass, s.p.density, W) / amp
        lam, d = (g * d).sum() * H * H, g
    assert abs(lam / shifting.stiffness(s.kernel, support, dim) - 1) < 0.04


def test_model_step_bounds_of_the_shipped_case():
    """The CFL rule gets its bounds from the model (Model.step_bounds): the shipped viscous
    Taylor-Green case's closure damping (a bound that may fall during the run), the laminar term's, shift and
    hyperviscosity, and C1's long waves on top of C0's."""
    import pathlib
    from mpi4py import MPI
    from parsph.case.loader import load_case
    from parsph.models import make_model
    from parsph.timestep import damping_limit
    case = load_case(pathlib.Path(__file__).resolve().parents[1] / "cases" / "taylor_green_re100.toml")
    model = make_model(case, MPI.COMM_SELF)
    b = model.step_bounds()
    assert set(b) == {"max_dt", "live_max_dt", "shift", "hyper"}
    assert b["hyper"][0] == case.physics.hyperviscosity * case.support_radius ** 3   # B H^3 of nu4 = B H^3 |v|max
    # the damping's bound, at the band it assumes until the run sees a faster one
    assert b["live_max_dt"]() == damping_limit(case.support_radius, case.physics.c, case.closure.damping)
    from parsph.core.kernels import get_kernel
    from parsph.core.viscosity import step_limit
    viscous = step_limit(case.physics.viscosity, case.particles.spacing, get_kernel(case.kernel.name), case.kernel.support, 2, case.physics.viscosity_eta)
    assert b["max_dt"] == viscous
    length = case.support_radius        # the shift's length is the support radius
    assert b["shift"][:2] == (case.shifting.coefficient * length, case.support_radius)
    model.close()
    c1 = make_model(case.replace(**{"model.closure": "C1", "model.c1_density": "kernel", "closure.damping": 0.0, "closure.filter": 0}), MPI.COMM_SELF)
    bounds = c1.step_bounds()
    assert set(bounds) == {"shift", "long_wave_h", "max_dt", "hyper"} and bounds["long_wave_h"] == case.support_radius
    assert bounds["max_dt"] == viscous          # without the damping, the laminar term's bound
    c1.close()


def test_fixed_dt_above_the_shift_bound_warns(tmp_path):
    """A fixed dt beyond the model's shift bound (Model.step_bounds) is run, with a warning
    naming the limit; the shipped case's CFL rule stays below it and does not warn."""
    import pathlib
    from conftest import parsph
    root = pathlib.Path(__file__).resolve().parents[1]
    text = (root / "cases" / "taylor_green_re100.toml").read_text()
    (tmp_path / "big.toml").write_text(text.replace("[time]\n", "[time]\ndt = 0.5\n", 1))
    r = parsph(1, [str(tmp_path / "big.toml"), "--steps", "0", "--out", str(tmp_path / "o1")])
    assert r.returncode == 0, r.stderr
    assert "above particle shifting's diffusion limit" in r.stderr
    assert "above the hyperviscosity's limit" in r.stderr
    r = parsph(1, [str(root / "cases" / "taylor_green_re100.toml"), "--steps", "0", "--out", str(tmp_path / "o2")])
    assert r.returncode == 0 and "diffusion limit" not in r.stderr and "hyperviscosity's limit" not in r.stderr
