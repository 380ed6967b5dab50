"""Hyperviscosity (docs/theory.md, "Hyperviscosity"): the pair operator's identities on a
disordered lattice (momentum kept, the energy it removes exactly -nu4 sum m |L v|^2), its
symbol on the lattice (nu4 k^4 at long waves: third order in H on the flow's scale, the
laminar stiffness squared at the shortest waves), its step bound, fluid pairs only in a walled scene, and the scene it refuses."""
import re
import numpy as np
import pytest

from parsph.case.loader import load_case
from parsph.core.viscosity import morris_acceleration, stiffness
from parsph.errors import CaseError
from parsph.terms.base import Evaluation
from parsph.terms.hyperviscosity import Hyperviscosity
from parsph.testing import Setup, lattice_case
from parsph.timestep import CFLStep, hyper_limit


@pytest.fixture
def comm():
    from mpi4py import MPI
    return MPI.COMM_SELF


def term_and_evaluation(s, B, velocity):
    case = s.case.replace(**{"physics.hyperviscosity": B})
    term = Hyperviscosity(case.physics, case.scales, s.kernel)
    s.p.velocity[:] = velocity
    ev = Evaluation(s.comm, s.pairs, s.pk, s.p, s.halo, np.ones(s.n, bool), None)
    return term, ev


def test_keeps_momentum_and_removes_exactly_its_dissipation(tmp_path, comm):
    s = Setup(lattice_case(tmp_path, n=16, disorder=0.25), comm)
    rng = np.random.default_rng(3)
    v = rng.standard_normal((s.n, 2))
    s.p.velocity[:s.n] = v
    s.halo.update(s.p.velocity)
    term, ev = term_and_evaluation(s, 0.01, s.p.velocity.copy())
    a = term.acceleration(ev)
    m = s.p.mass[:s.n]
    speed = np.sqrt((v ** 2).sum(axis=1)).max()
    nu4 = term.nu4(speed)
    assert nu4 == pytest.approx(0.01 * s.case.support_radius ** 3 * speed)
    # momentum: the pair sums are antisymmetric
    assert np.abs(m @ a).max() < 1e-12 * (m[:, None] * np.abs(a)).sum()
    # energy: sum m v.a = -nu4 sum m |L v|^2 (m L symmetric), negative
    lap = morris_acceleration(s.pairs, s.pk, s.p.mass, s.p.density, s.p.velocity, 1.0, s.case.support_radius,
                              None, s.case.physics.viscosity_eta)
    dK = float((m[:, None] * v * a).sum())
    assert dK < 0
    assert dK == pytest.approx(-nu4 * float((m[:, None] * lap ** 2).sum()), rel=1e-10)


@pytest.mark.parametrize("k", [1, 2, 4])
def test_symbol_is_nu4_k4_at_long_waves(tmp_path, comm, k):
    """On the perfect lattice a shear wave u = sin(2 pi k y) decays at nu4 sigma(k)^2 with
    sigma(k) -> (2 pi k)^2 as k dx -> 0."""
    n = 32
    s = Setup(lattice_case(tmp_path, n=n, disorder=0.0, support=3.5), comm)
    y = s.p.position[:, 1]
    kk = 2 * np.pi * k
    v = np.zeros((len(y), 2))
    v[:, 0] = np.sin(kk * y)
    term, ev = term_and_evaluation(s, 0.01, v)
    a = term.acceleration(ev)
    nu4 = term.nu4(1.0)
    rate = -(a[:, 0] @ v[:s.n, 0]) / (v[:s.n, 0] @ v[:s.n, 0])
    # sigma(k) / k^2, the Laplacian's symbol: its lattice error is a small constant (the kernel
    # sum's second moment) plus a multiple of (k dx)^2
    ratio = np.sqrt(rate / (nu4 * kk ** 4))
    assert abs(ratio - 1) < 0.01 + 0.3 * (kk / n) ** 2, ratio


def test_shortest_wave_decays_at_the_laminar_stiffness_squared(tmp_path, comm):
    n = 16
    s = Setup(lattice_case(tmp_path, n=n, disorder=0.0, support=3.5), comm)
    x, y = s.p.position[:, 0], s.p.position[:, 1]
    v = np.zeros((len(x), 2))
    i, j = np.floor(x * n).astype(int), np.floor(y * n).astype(int)
    v[:, 0] = (-1.0) ** (i + j)      # the checkerboard, k dx = (pi, pi)
    term, ev = term_and_evaluation(s, 0.01, v)
    a = term.acceleration(ev)
    rate = -(a[:, 0] @ v[:s.n, 0]) / (v[:s.n, 0] @ v[:s.n, 0])
    dx = s.case.particles.spacing
    sigma = stiffness(s.kernel, 3.5, 2, s.case.physics.viscosity_eta) / dx ** 2
    # the checkerboard is the laminar operator's fastest mode, an eigenvector of the lattice;
    # stiffness() takes V = dx^d where the pair sums use m / rho of the summation density
    assert rate == pytest.approx(term.nu4(1.0) * sigma ** 2, rel=0.01)


def test_cfl_rule_keeps_the_bound():
    step = CFLStep(0.01, 10.0, cfl=100.0, hyper=(0.5 * 0.035 ** 3, 2.19 / 1e-4))

    class Sim:
        comm = __import__("mpi4py").MPI.COMM_SELF

        class particles:
            n_owned = 1
            velocity = np.array([[3.0, 0.0]])
            acceleration = np.zeros((1, 2))
            position = np.zeros((1, 2))
    assert step(Sim) == pytest.approx(hyper_limit(0.5 * 0.035 ** 3, 2.19 / 1e-4, 3.0))


def test_with_walls_only_fluid_pairs_weigh(tmp_path, comm):
    """In a walled scene (the tank, its fluid in random motion) the term weighs fluid pairs
    only: the fluid's momentum is kept, the energy it removes is -nu4 sum m |L_f v|^2 with L_f
    the Laplacian over fluid pairs, and the walls' velocities do not enter (free slip)."""
    from parsph.core.kinds import KIND_FLUID
    src = (__import__("pathlib").Path(__file__).parent.parent / "cases" / "hydrostatic.toml").read_text()
    f = tmp_path / "tank.toml"
    f.write_text(src.replace("[physics]", "[physics]\nhyperviscosity = 0.001", 1))
    s = Setup(load_case(f), comm)
    fluid = s.p.kind[:s.n] == KIND_FLUID
    assert 0 < fluid.sum() < s.n
    rng = np.random.default_rng(5)
    v = rng.standard_normal((s.n, 2))
    term, ev = term_and_evaluation(s, 0.001, v)
    a = term.acceleration(ev)
    m = np.where(fluid, s.p.mass[:s.n], 0.0)
    assert np.abs(m @ a).max() < 1e-12 * (m[:, None] * np.abs(a)).sum()
    mf = np.where(s.p.kind == KIND_FLUID, s.p.mass, 0.0)
    lap = morris_acceleration(s.pairs, s.pk, mf, s.p.density, s.p.velocity, 1.0, s.case.support_radius,
                              None, s.case.physics.viscosity_eta)
    nu4 = term.nu4(np.sqrt((v[fluid] ** 2).sum(axis=1)).max())
    dK = float((m[:, None] * v * a).sum())
    assert dK < 0
    assert dK == pytest.approx(-nu4 * float((m[:, None] * lap ** 2).sum()), rel=1e-10)
    # the walls' velocities are not seen by the fluid rows
    s.p.velocity[:s.n][~fluid] = 1e3
    a2 = term.acceleration(ev)
    assert np.array_equal(a2[fluid], a[fluid])


def test_free_flight_is_refused(tmp_path):
    src = (__import__("pathlib").Path(__file__).parent.parent / "cases" / "taylor_green.toml").read_text()
    f = tmp_path / "ff.toml"
    f.write_text(re.sub(r"(?m)^c = .*$", "c = 10.0\nhyperviscosity = 0.001", src, count=1)
                 + '\n[model]\nclosure = "none"\nregularisation = "none"\n')
    with pytest.raises(CaseError, match="free flight"):
        load_case(f)
