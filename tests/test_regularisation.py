"""The laminar term's accuracy and the candidate regularisations of issue 17 as pair sums:
the viscous operator's decay rate on lattices (eta and the trace normalisation), the
transport velocity's background acceleration and stress term, and the filtered targets."""
import numpy as np
import pytest

from parsph.core import c0, transport, viscosity
from parsph.core.kernels import get_kernel
from parsph.core.neighbours import find_pairs
from parsph.benchmarks.viscous_symbol import decay_ratio


def lattice(n, aspect=1.0, jitter=0.0, seed=0):
    """(n^2, 2) points of a square lattice of spacing 1/n on the unit square, stretched by
    `aspect` along x and compressed along y (area kept), jittered by `jitter` dx."""
    dx = 1.0 / n
    g = (np.arange(n) + 0.5) * dx - 0.5
    X, Y = np.meshgrid(g, g, indexing="ij")
    x = np.stack([X.ravel() * aspect, Y.ravel() / aspect], axis=1)
    x += jitter * dx * np.random.default_rng(seed).uniform(-1, 1, x.shape)
    return x, dx


def sums_on(x, dx, support):
    """(pairs, kernel values, mass, kernel density) of the isolated set x, support in dx."""
    h = support * dx
    pairs = find_pairs(x, len(x), h)
    pk = c0.kernel_on_pairs(pairs, get_kernel("wendland_c2"), h, 2)
    mass = np.full(len(x), dx * dx)
    return pairs, pk, mass, c0.density(pairs, pk, mass), h


def interior(x, margin):
    """Points further than `margin` from the set's bounding box (no truncated support)."""
    lo, hi = x.min(0), x.max(0)
    return np.all((x > lo + margin) & (x < hi - margin), axis=1)


def test_viscous_decay_rate_converges_with_small_eta():
    # eta = 0.01 h: the decay-rate ratio tends to 1 with resolution (second order, down to the
    # lattice-sum floor of a fixed support in dx); eta = 0.1 h: a floor of 5 % at every resolution
    r = [decay_ratio("wendland_c2", n, 4.0, 0.01) for n in (25, 50, 100)]
    assert r[0] < r[1] < r[2] < 1.0
    assert 1 - r[2] < 0.005
    assert (1 - r[0]) / (1 - r[1]) > 3.0          # ~ second order
    old = [decay_ratio("wendland_c2", n, 3.0, 0.1) for n in (50, 100, 200)]
    assert all(0.93 < v < 0.96 for v in old)      # the floor that capped Taylor-Green's error


@pytest.mark.parametrize("aspect,jitter", [(1.0, 0.0), (1.6, 0.0), (1.0, 0.15)])
def test_normalised_viscosity_keeps_the_laplacian_of_isotropic_quadratics(aspect, jitter):
    # v = (x^2 + y^2, 0): laplacian (4, 0). On the lattice both forms are within 1 %; on a
    # strained lattice (a homogeneous straining flow makes one) the plain sum loses 2 % and the
    # normalised one stays within 1 %; on a jittered set both scatter pointwise (by ~ the
    # jitter) but the normalised mean stays within 1 %
    x, dx = lattice(40, aspect, jitter)
    n = len(x)
    pairs, pk, mass, rho, h = sums_on(x, dx, 4)
    v = np.stack([(x ** 2).sum(1), np.zeros(n)], axis=1)
    nu = 1.0
    inner = interior(x, 1.1 * h)
    plain = viscosity.morris_acceleration(pairs, pk, mass, rho, v, nu, h)[inner, 0] / 4.0 - 1
    s = viscosity.trace_scale(pairs, pk, mass, rho, 2)
    normed = viscosity.morris_acceleration(pairs, pk, mass, rho, v, nu, h, scale=s)[inner, 0] / 4.0 - 1
    assert abs(normed.mean()) < 0.01
    if aspect != 1.0:
        assert abs(plain.mean()) > 2 * abs(normed.mean())


def test_normalised_viscosity_conserves_momentum_and_dissipates():
    x, dx = lattice(24, 1.0, 0.3, seed=3)
    n = len(x)
    pairs, pk, mass, rho, h = sums_on(x, dx, 3)
    v = np.random.default_rng(1).standard_normal((n, 2))
    s = viscosity.trace_scale(pairs, pk, mass, rho, 2)
    a = viscosity.morris_acceleration(pairs, pk, mass, rho, v, 0.01, h, scale=s)
    assert np.abs((mass[:, None] * a).sum(0)).max() < 1e-14 * np.abs(mass[:, None] * a).sum()
    assert (mass[:, None] * a * v).sum() < 0          # dE_k/dt < 0


def test_transport_background_is_the_gauge_force_and_vanishes_on_a_lattice():
    x, dx = lattice(20)
    n = len(x)
    pairs, pk, mass, rho, h = sums_on(x, dx, 3)
    inner = interior(x, 1.1 * h)
    assert np.abs(transport.background_acceleration(pairs, pk, mass, rho, 100.0)[inner]).max() < 1e-9
    # on a jittered set, a_b is exactly the model's force f3 at the uniform pressure p_b
    x, dx = lattice(20, jitter=0.2)
    pairs, pk, mass, rho, h = sums_on(x, dx, 3)
    pb = 100.0
    zero = np.zeros(n)
    f = c0.forces(pairs, pk, mass, rho, zero, np.log(rho * pk.hd / mass), np.full(n, pb), 10.0)   # log Z at p = 0
    ab = transport.background_acceleration(pairs, pk, mass, rho, pb)
    assert np.abs(ab - f / mass[:, None]).max() <= 1e-10 * np.abs(ab).max()
    # momentum: the pair sums are antisymmetric (an isolated set: every pair seen from both ends)
    assert np.abs((mass[:, None] * ab).sum(0)).max() < 1e-12 * np.abs(mass[:, None] * ab).sum()
    vel = np.random.default_rng(2).standard_normal((n, 2))
    dv = 1e-3 * np.random.default_rng(3).standard_normal((n, 2))
    st = transport.stress_acceleration(pairs, pk, mass, rho, vel, dv)
    assert np.abs((mass[:, None] * st).sum(0)).max() < 1e-12 * np.abs(mass[:, None] * st).sum()


@pytest.mark.mpi
@pytest.mark.parametrize("variant", ["shipped", "transport_filtered"])
def test_regularised_runs_equal_on_1_and_3_ranks(tmp_path, variant):
    """taylor_green_re100 as shipped (the standard regularisation: shifting with its conserving
    take-back, the closure damping; normalised viscosity, disorder), and with the transport
    velocity instead (the plain model and the transport term) and filtered targets added (one
    run holds both carried states): 30 steps at 16^2 give the same state on 1 and 3 ranks (to
    the solver's tolerance)."""
    from conftest import ROOT, TIGHT_CLOSURE, last_state, parsph
    text = (ROOT / "cases" / "taylor_green_re100.toml").read_text().replace("spacing = 0.03125", "spacing = 0.0625")
    if variant == "transport_filtered":
        text += "\n[transport]\nbackground = 1.0\n[closure]\nfilter = 2\n"
    case = tmp_path / f"{variant}.toml"
    case.write_text(text)
    states = {}
    ranks = (1, 3)          # 2 ranks: tests/test_dynamics.py's layouts
    for n in ranks:
        out = tmp_path / f"r{n}"
        r = parsph(n, [str(case), "--steps", "30", "--out", str(out), "--output-every", "30", *TIGHT_CLOSURE], timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
        states[n] = last_state(out)
    for n in ranks[1:]:
        a, b = states[1], states[n]
        dx = (a["position"] - b["position"] + 0.5) % 1.0 - 0.5
        assert np.abs(dx).max() < 1e-9
        assert np.abs(a["velocity"] - b["velocity"]).max() < 1e-8
        assert np.abs(a["pressure"] - b["pressure"]).max() < 1e-7 * np.abs(a["pressure"]).max()
