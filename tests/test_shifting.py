"""Particle shifting: the pair sums on known configurations, and what it does to a
straining flow (Taylor-Green)."""
import numpy as np
import pytest
from scipy.spatial import cKDTree

from parsph.core import shifting
from parsph.testing import Setup, lattice_case
from test_dynamics import run


@pytest.fixture
def comm():
    from mpi4py import MPI
    return MPI.COMM_SELF


def W_dx(s):
    return float(s.kernel.value(np.array([s.case.spacing]), s.case.support_radius, 2)[0])


def test_uniform_lattice_has_no_concentration_gradient(tmp_path, comm):
    s = Setup(lattice_case(tmp_path, n=16, disorder=0.0), comm)
    for R in (0.0, 0.2):
        g = shifting.concentration_gradient(s.pairs, s.pk, s.p.mass, s.p.density, W_dx(s), R, 4)
        assert np.abs(g).max() * s.case.spacing < 1e-12


def test_shift_moves_a_displaced_particle_back(tmp_path, comm):
    """One particle moved by 0.2 dx off its site: its shift points back towards the site."""
    s = Setup(lattice_case(tmp_path, n=16, disorder=0.0), comm)
    x = s.owned["position"].copy()
    dx = s.case.spacing
    k = 37
    offset = np.array([0.2, 0.1]) * dx
    x[k] += offset
    s.rebuild(x)
    g = shifting.concentration_gradient(s.pairs, s.pk, s.p.mass, s.p.density, W_dx(s))
    dr = shifting.displacement(g, 2.0, s.case.support_radius, 1.0, 1e-3, cap=0.1 * dx)
    assert np.dot(dr[k], offset) < -0.5 * np.linalg.norm(dr[k]) * np.linalg.norm(offset)
    assert np.linalg.norm(dr[k]) >= np.linalg.norm(dr, axis=1).max() * (1 - 1e-12)   # the largest shift


def test_displacement_is_capped():
    g = np.array([[1e9, 0.0], [1e-3, 0.0]])
    dr = shifting.displacement(g, 2.0, 0.1, 1.0, 1e-3, cap=0.01)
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
