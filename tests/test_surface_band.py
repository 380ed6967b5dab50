"""The free surface's band in the Lagrangian ([free_surface] band = "conservative"; docs/theory.md,
"The band's energy"): its force is minus the gradient of the band's energy at fixed pressures,
it keeps momentum, a layer sliding over a floor keeps its energy without any dissipation, and
the result does not depend on the number of ranks."""
import numpy as np
import pytest

from parsph.core import c0
from parsph.core.kernels import KERNELS
from parsph.core.neighbours import find_pairs
from parsph.core.surface_band import back_sum, band_force, band_weight


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_the_band_force_is_minus_the_gradient_of_its_energy(name):
    """F = -grad sum_i c_i div r_i at fixed c (div r through the kernel and the density), by
    central differences on a disordered 8 x 6 cloud with c on some rows only; sum F = 0."""
    kern, dx, dim = KERNELS[name], 0.1, 2
    h = 3 * dx
    rng = np.random.default_rng(1)
    x = np.mgrid[0:8, 0:6].reshape(2, -1).T * dx
    x = x + rng.uniform(-0.2, 0.2, x.shape) * dx
    n = len(x)
    m = np.full(n, 1000 * dx * dx)
    c = np.where(rng.uniform(size=n) < 0.4, rng.uniform(0.5, 2.0, n), 0.0)

    def energy(y):
        pairs = find_pairs(y, n, h)
        pk = c0.kernel_on_pairs(pairs, kern, h, dim)
        rho = c0.density(pairs, pk, m)
        return float((c * c0.divergence_of_position(pairs, pk, m, rho)).sum()), pairs, rho

    _, pairs, rho = energy(x)
    F = band_force(pairs, kern, h, dim, m, rho, c, back_sum(pairs, kern, h, dim, c))
    fd, eps = np.zeros_like(x), 1e-7
    for i in range(n):
        for k in range(dim):
            e = np.zeros_like(x)
            e[i, k] = eps
            fd[i, k] = -(energy(x + e)[0] - energy(x - e)[0]) / (2 * eps)
    assert np.abs(F - fd).max() < 1e-6 * np.abs(fd).max()
    assert np.abs(F.sum(axis=0)).max() < 1e-12 * np.abs(F).max()


def test_the_smooth_weight_and_its_slope():
    """The smoothstep weight: 1 on the surface, 0 in the bulk, 1/2 at the threshold, its slope
    the derivative of the weight (central differences) and 0 at both edges."""
    d = np.linspace(1.0, 2.0, 201)
    s, slope = band_weight(d, 1.5, 0.4, smooth=True)
    assert s[0] == 1.0 and s[-1] == 0.0 and abs(band_weight(np.array([1.5]), 1.5, 0.4, True)[0][0] - 0.5) < 1e-15
    eps = 1e-7
    fd = (band_weight(d + eps, 1.5, 0.4, True)[0] - band_weight(d - eps, 1.5, 0.4, True)[0]) / (2 * eps)
    inside = np.abs(d - 1.5) < 0.2 - 1e-6
    assert np.abs(slope - fd)[inside].max() < 1e-6
    assert np.abs(band_weight(np.array([1.3, 1.7]), 1.5, 0.4, True)[1]).max() < 1e-12


def test_a_sliding_layer_without_dissipation_keeps_its_energy():
    """The sliding layer (parsph.benchmarks.sliding_layer, D/4, no artificial viscosity, 0.5 s):
    with the band's energy in the Lagrangian nothing is put in outside it (no work_free_surface)
    and E = E_k + U stays within 1e-3 of the energy that moves, both ways (the budget: no term
    does work here); the kinetic energy neither grows nor collapses."""
    from parsph.benchmarks.sliding_layer import run
    row = run(4, "volume", "free", knobs={"artificial_viscosity": 0.0, "band": "conservative"}, t_end=0.5)
    assert "error" not in row, row
    assert row["surface_work"] == 0.0, row
    assert row["budget_max"] < 1e-3, row
    assert 0.7 < row["ek_ratio"] < 1.05, row


def test_the_band_is_equal_on_1_and_2_ranks():
    """30 steps of the sliding layer with the conservative band on 1 and 2 ranks: the same
    particles (the band's force reads ghosts' c and D through two halo exchanges)."""
    from conftest import last_state

    from parsph.benchmarks.sliding_layer import case
    from parsph.studies.harness import launch
    states = []
    for ranks in (1, 2):
        with launch(case(4, "volume", "free", {"band": "conservative"}, t_end=1.0), ranks=ranks,
                    args=("--steps", "30", "--output-every", "30")) as r:
            assert r.ok, r.failure()
            states.append(last_state(r.out, ("position", "pressure")))
    a, b = states
    assert np.abs(a["position"] - b["position"]).max() < 1e-10
    assert np.abs(a["pressure"] - b["pressure"]).max() < 1e-6 * np.abs(a["pressure"]).max()
