"""Wall treatments as pair sums: the repulsion is the gradient of its potential, vanishes
at r0, and the no-slip wall velocity mirrors a shear flow across the wall face."""
import numpy as np
import pytest

from parsph.core import boundary, c0
from parsph.core.kernels import get_kernel
from parsph.core.neighbours import find_pairs
from parsph.core.viscosity import no_slip_wall_velocity


def _scene(dx=0.1, n=8, layers=3):
    """Fluid on y > 0, walls on y < 0, cell-centred lattice; kind (n,) 0 fluid, 1 wall."""
    g = (np.arange(n) + 0.5) * dx
    ys = (np.arange(-layers, n) + 0.5) * dx
    X, Y = np.meshgrid(g, ys, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel()], 1)
    kind = (x[:, 1] < 0).astype(np.int32)
    return x, kind


def test_repulsion_is_minus_gradient_of_its_energy():
    dx, D, r0 = 0.1, 3.0, 0.075
    x, kind = _scene(dx)
    i = np.flatnonzero((kind == 0) & (np.abs(x[:, 1] - 0.05) < 1e-9))[3]
    x[i, 1] = 0.012        # pushed towards the wall, inside r0 of two wall particles
    x[i, 0] += 0.013
    m = np.ones(len(x))

    def energy(xx):
        return boundary.repulsion_energy(find_pairs(xx, len(xx), 0.3), kind, m, D, r0)
    a = boundary.repulsion(find_pairs(x, len(x), 0.3), kind, D, r0)[i]
    assert a[1] > 0                      # away from the wall
    eps = 1e-7
    for k in range(2):
        xp, xm = x.copy(), x.copy()
        xp[i, k] += eps
        xm[i, k] -= eps
        assert np.isclose(-(energy(xp) - energy(xm)) / (2 * eps), a[k], rtol=1e-6, atol=1e-9)


def test_repulsion_absent_at_rest():
    x, kind = _scene()
    pairs = find_pairs(x, len(x), 0.3)
    assert np.all(boundary.repulsion(pairs, kind, 1.0, 0.075) == 0.0)
    assert boundary.repulsion_energy(pairs, kind, np.ones(len(x)), 1.0, 0.075) == 0.0
    d = boundary.closest_wall_distance(pairs, kind)
    assert np.isclose(d[kind == 0].min(), 0.1)


def test_no_slip_wall_velocity_mirrors_a_shear_flow():
    """u = y in the fluid over a wall at rest: a wall particle at depth y_w < 0 carries
    about 2 * 0 - (kernel average of u above it), and that average is the mirror value for
    the first layer (to the kernel's one-sided bias)."""
    dx = 0.1
    x, kind = _scene(dx, n=12)
    v = np.zeros_like(x)
    v[kind == 0, 0] = x[kind == 0, 1]
    pairs = find_pairs(x, len(x), 3 * dx)
    pk = c0.kernel_on_pairs(pairs, get_kernel("wendland_c2"), 3 * dx, 2)
    vw = no_slip_wall_velocity(pairs, pk, kind, v)
    assert np.array_equal(vw[kind == 0], v[kind == 0])
    first = (kind == 1) & np.isclose(x[:, 1], -0.05) & (x[:, 0] > 0.3) & (x[:, 0] < 0.9)
    assert np.all(vw[first, 0] < 0) and np.allclose(vw[first, 1], 0.0)
    # the fluid's kernel average seen from y = -dx/2 lies between the first and third layers
    assert np.all((-vw[first, 0] > 0.05) & (-vw[first, 0] < 0.25))


def test_free_slip_walls_take_no_viscous_stress():
    """Fluid sliding at u over a wall at rest, with an approaching component: with the
    default (no slip) the artificial and the laminar viscosity brake the first fluid layers;
    with [walls] slip = "free" (the walls' masses zero in the viscous pair sums) the fluid
    moving uniformly feels no viscous force at all, and the fluid-fluid pairs are unchanged."""
    from parsph.core.viscosity import monaghan_acceleration, morris_acceleration
    dx = 0.1
    x, kind = _scene(dx, n=10)
    fluid = kind == 0
    v = np.zeros_like(x)
    v[fluid] = [1.0, -0.2]
    m = np.full(len(x), 1000.0 * dx * dx)
    pairs = find_pairs(x, len(x), 3 * dx)
    pk = c0.kernel_on_pairs(pairs, get_kernel("wendland_c2"), 3 * dx, 2)
    rho = c0.density(pairs, pk, m)
    free = np.where(fluid, m, 0.0)
    for term in (lambda mass: monaghan_acceleration(pairs, pk, mass, rho, v, 0.1, 30.0, 3 * dx),
                 lambda mass: morris_acceleration(pairs, pk, mass, rho, v, 1e-3, 3 * dx)):
        braked, slipping = term(m)[fluid], term(free)[fluid]
        assert np.abs(braked[:, 0]).max() > 0.0 and braked[:, 0].min() < 0.0
        assert np.abs(slipping).max() < 1e-12 * np.abs(braked).max()


def test_the_boundary_model_gives_the_viscous_terms_the_masses_of_its_slip(tmp_path):
    """[walls] slip = "free" zeroes the walls' masses the viscous terms read; the default keeps
    them; a slip key without walls is refused."""
    from conftest import ROOT
    from mpi4py import MPI
    from parsph.case import load_case
    from parsph.errors import CaseError
    from parsph.models.boundaries import Boundaries
    from types import SimpleNamespace
    text = (ROOT / "cases" / "hydrostatic.toml").read_text()
    for slip, expect in (("no_slip", 1.0), ("free", 0.0)):
        path = tmp_path / f"{slip}.toml"
        path.write_text(text + f'\n[walls]\nslip = "{slip}"\n')
        case = load_case(path)
        b = Boundaries(case, MPI.COMM_SELF, case.support_radius)
        p = SimpleNamespace(kind=np.array([0, 1], np.int32), mass=np.array([2.0, 3.0]))
        assert list(b.viscous_mass(p)) == [2.0, 3.0 * expect]
    path = tmp_path / "none.toml"
    path.write_text((ROOT / "cases" / "taylor_green.toml").read_text() + '\n[walls]\nslip = "free"\n')
    with pytest.raises(CaseError, match="walls.slip"):
        load_case(path)
