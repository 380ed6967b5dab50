"""Kernels: unit integral, zero mean gradient, derivative against finite differences, compact support."""
import numpy as np
import pytest

from parsph.core.kernels import KERNELS


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("dim", [2, 3])
def test_integral_is_one(name, dim):
    k, h = KERNELS[name], 0.37
    # radial quadrature: int W dV = S_d int_0^h W(r) r^(d-1) dr
    r = np.linspace(0, h, 200001)
    area = {2: 2 * np.pi, 3: 4 * np.pi}[dim]
    integral = area * np.trapz(k.value(r, h, dim) * r ** (dim - 1), r)
    assert integral == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("dim", [2, 3])
def test_gradient_integrates_to_zero_on_a_lattice(name, dim):
    # a Cartesian midpoint rule about an off-centre point: sum grad W dV ~ 0, sum W dV ~ 1
    k, h, n = KERNELS[name], 1.0, 60 if dim == 2 else 40
    g = (np.arange(-n, n) + 0.5) / n * h + 0.013
    X = np.stack(np.meshgrid(*([g] * dim), indexing="ij"), -1).reshape(-1, dim)
    r = np.linalg.norm(X, axis=1)
    grad = (k.derivative(r, h, dim) / np.where(r > 0, r, 1))[:, None] * X
    dV = (h / n) ** dim
    assert np.abs(grad.sum(0) * dV).max() < 1e-6
    assert (k.value(r, h, dim).sum() * dV) == pytest.approx(1.0, abs=1e-4)


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("dim", [2, 3])
def test_derivative_matches_finite_differences(name, dim):
    k, h = KERNELS[name], 0.5
    r = np.linspace(0.01, 0.49, 97)
    eps = 1e-6
    fd = (k.value(r + eps, h, dim) - k.value(r - eps, h, dim)) / (2 * eps)
    assert np.allclose(k.derivative(r, h, dim), fd, rtol=1e-7, atol=1e-7 * np.abs(fd).max())


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_compact_support_and_positive_inside(name):
    k, h = KERNELS[name], 2.0
    assert np.all(k.value(np.array([2.0, 2.5, 10.0]), h, 2) == 0)
    assert np.all(k.derivative(np.array([2.0, 3.0]), h, 3) == 0)
    assert np.all(k.value(np.linspace(0, 1.999, 50), h, 2) > 0)
    assert k.derivative(np.array([0.0]), h, 2)[0] == 0   # smooth at the origin
