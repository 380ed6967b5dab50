"""The C0 model's identities on a disordered periodic lattice with random pressures."""
import numpy as np
import pytest
from mpi4py import MPI

from parsph.models.c0 import c0_fields
from parsph.testing import Setup, lattice_case

COMM = MPI.COMM_SELF


def fields(s, p_owned):
    p = np.zeros(s.p.n)
    p[:s.n] = p_owned
    s.halo.update(p)
    return c0_fields(COMM, s.pairs, s.pk, s.p.mass, s.p.density, p, s.halo, s.case.physics.c), p


@pytest.fixture(params=[("wendland_c2", 2), ("wendland_c4", 2), ("wendland_c6", 2), ("wendland_c2", 3)],
                ids=lambda v: f"{v[0]}-{v[1]}d")
def setup(request, tmp_path):
    kernel, dim = request.param
    case = lattice_case(tmp_path, n=12 if dim == 2 else 6, dim=dim, disorder=0.25, kernel=kernel,
                        support=3.0 if dim == 2 else 2.6)
    s = Setup(case, COMM)
    rng = np.random.default_rng(3)
    p = rng.normal(0, 0.2, s.n) * case.physics.rho0 * case.physics.c ** 2
    return s, p


def test_partition_of_unity(setup):
    s, p = setup
    F, _ = fields(s, p)
    total = np.bincount(s.pairs.a, weights=F["phi_at"], minlength=s.n)
    assert np.abs(total - 1).max() < 1e-13


def test_total_volume_is_sum_m_over_rho(setup):
    s, p = setup
    F, _ = fields(s, p)
    want = (s.p.mass[:s.n] / s.p.density[:s.n]).sum()
    assert F["V"].sum() == pytest.approx(want, rel=1e-13)
    F0, _ = fields(s, np.zeros(s.n))
    assert F0["V"].sum() == pytest.approx(want, rel=1e-13)


def test_forces_are_minus_gradient_of_potential(setup):
    """Central differences of U at fixed p; U summed per particle to avoid cancellation."""
    s, p = setup
    F, _ = fields(s, p)
    x0 = s.owned["position"].copy()
    from parsph.core import c0

    def U_terms(x):
        s.rebuild(x)
        G, pf = fields(s, p)
        return c0.potential_terms(s.pairs, s.pk, s.p.mass, s.p.density, G["logZ"], s.case.physics.c)

    eps = 1e-4 * s.case.particles.spacing
    worst = 0.0
    for k in (0, 7, s.n // 2):
        for a in range(s.case.dimension):
            xp, xm = x0.copy(), x0.copy()
            xp[k, a] += eps
            xm[k, a] -= eps
            fd = -(U_terms(xp) - U_terms(xm)).sum() / (2 * eps)
            scale = np.abs(F["force"]).max()
            worst = max(worst, abs(fd - F["force"][k, a]) / scale)
    s.rebuild(x0)
    assert worst <= 1e-6, worst


def test_momentum_forces_sum_to_zero(setup):
    s, p = setup
    F, _ = fields(s, p)
    f = F["force"]
    assert np.abs(f.sum(0)).max() < 1e-12 * np.abs(f).sum()


def test_forces_vanish_at_zero_pressure(setup):
    s, _ = setup
    F, _ = fields(s, np.zeros(s.n))
    scale = s.case.physics.c ** 2 * s.p.mass[0] ** 2 / s.p.density[0] / s.case.support_radius
    assert np.abs(F["force"]).max() < 1e-12 * scale


def test_constant_pressure_shift_leaves_phi_and_V(setup):
    s, p = setup
    F, _ = fields(s, p)
    G, _ = fields(s, p + 12.345 * s.case.physics.rho0 * s.case.physics.c ** 2)
    assert np.abs(G["phi_at"] - F["phi_at"]).max() < 1e-12
    assert np.abs(G["V"] - F["V"]).max() < 1e-12 * F["V"].max()


@pytest.mark.parametrize("level", [700.0, -700.0, 350.0])
def test_no_overflow_at_extreme_pressures(setup, level):
    s, _ = setup
    rng = np.random.default_rng(5)
    p = rng.choice([-1.0, 1.0], s.n) * level * s.p.density[:s.n] * s.case.physics.c ** 2
    F, _ = fields(s, p)
    for k, v in F.items():
        assert np.all(np.isfinite(v)), k
    total = np.bincount(s.pairs.a, weights=F["phi_at"], minlength=s.n)
    assert np.abs(total - 1).max() < 1e-12
