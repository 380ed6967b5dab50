"""Smoothing kernels as pure functions of distance.

Each kernel W(r; h, d) has compact support radius h (in length units: W = 0 for r >= h)
and is normalised so that its integral over R^d is 1. `value(r, h, dim)` returns W
(1/m^d) and `derivative(r, h, dim)` returns dW/dr (1/m^(d+1)); r is an array of
distances (m). The gradient with respect to r_i of W(|r_i - r_j|) is
derivative(r) * (r_i - r_j) / r.
"""
from dataclasses import dataclass
from typing import Callable, Dict

import numpy as np


@dataclass(frozen=True)
class Kernel:
    """A radial kernel: shape f(q) and f'(q) on q = r/h in [0, 1), normalisation per dimension."""

    name: str
    shape: Callable
    dshape: Callable
    norm: Dict[int, float]   # sigma_d with W = sigma_d / h^d * f(q)
    order: int = 0           # Wendland order: selects the fused compiled loop (0: none)
    qdshape: Callable = None  # d/dq (q f'(q)): the slope of r W'(r) (the surface band's force)

    def value(self, r, h, dim):
        q = np.asarray(r, dtype=float) / h
        inside = q < 1.0
        qq = np.where(inside, q, 1.0)
        return np.where(inside, self.norm[dim] / h ** dim * self.shape(qq), 0.0)

    def derivative(self, r, h, dim):
        q = np.asarray(r, dtype=float) / h
        inside = q < 1.0
        qq = np.where(inside, q, 1.0)
        return np.where(inside, self.norm[dim] / h ** (dim + 1) * self.dshape(qq), 0.0)


WENDLAND_C2 = Kernel(
    "wendland_c2",
    lambda q: (1 - q) ** 4 * (1 + 4 * q),
    lambda q: -20 * q * (1 - q) ** 3,
    {2: 7 / np.pi, 3: 21 / (2 * np.pi)},
    2,
    lambda q: -20 * q * (1 - q) ** 2 * (2 - 5 * q),
)

WENDLAND_C4 = Kernel(
    "wendland_c4",
    lambda q: (1 - q) ** 6 * (1 + 6 * q + 35 / 3 * q * q),
    lambda q: -56 / 3 * q * (1 + 5 * q) * (1 - q) ** 5,
    {2: 9 / np.pi, 3: 495 / (32 * np.pi)},
    4,
    lambda q: -56 / 3 * q * (1 - q) ** 4 * (2 + 8 * q - 40 * q * q),
)

WENDLAND_C6 = Kernel(
    "wendland_c6",
    lambda q: (1 - q) ** 8 * (1 + 8 * q + 25 * q * q + 32 * q ** 3),
    lambda q: -22 * q * (1 + 7 * q + 16 * q * q) * (1 - q) ** 7,
    {2: 78 / (7 * np.pi), 3: 1365 / (64 * np.pi)},
    6,
    lambda q: -22 * q * (1 - q) ** 6 * (2 + 12 * q - 6 * q * q - 176 * q ** 3),
)

KERNELS = {k.name: k for k in (WENDLAND_C2, WENDLAND_C4, WENDLAND_C6)}


def get_kernel(name):
    """The kernel registered under `name` (the name a case file uses)."""
    return KERNELS[name]
