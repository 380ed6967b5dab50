"""`Particles`: the explicit state of one rank's particles, owned first, ghosts after."""
import dataclasses
from dataclasses import dataclass

import numpy as np

from parsph.core.kinds import KIND_FLUID, KIND_MOVING_WALL, KIND_WALL  # noqa: F401 (re-exported)


@dataclass
class Particles:
    """Particle state on one rank. Rows [0, n_owned) are owned, the rest are ghosts.

    id: (n,) int64 persistent global id; kind: (n,) int32 (0 fluid, 1 wall, 2 moving wall); mass: (n,) kg;
    position, velocity, acceleration: (n, d) in m, m/s, m/s^2; pressure: (n,) Pa;
    density: (n,) kg/m^d; volume: (n,) m^d; target: (n,) the closure's target volume V0
    where it is a property of the particle (walls: set at the first evaluation), NaN
    otherwise; surface: (n,) weight of the free-surface condition p = 0, in [0, 1]
    (1 on the surface, 0 in the bulk).
    """

    dim: int
    n_owned: int
    id: np.ndarray
    kind: np.ndarray
    mass: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    pressure: np.ndarray
    density: np.ndarray
    volume: np.ndarray
    target: np.ndarray
    surface: np.ndarray

    ARRAYS = ("id", "kind", "mass", "position", "velocity", "acceleration", "pressure", "density", "volume",
              "target", "surface")

    @property
    def n(self):
        """Owned + ghost count."""
        return len(self.id)

    def owned(self):
        """Dict of the owned rows of every array (views)."""
        return {k: getattr(self, k)[:self.n_owned] for k in self.ARRAYS}

    @classmethod
    def from_dict(cls, dim, data, n_owned=None):
        n = len(data["id"])
        return cls(dim=dim, n_owned=n if n_owned is None else n_owned,
                   **{k: np.ascontiguousarray(data[k]) for k in cls.ARRAYS})

    @classmethod
    def empty(cls, dim):
        z = np.zeros(0)
        return cls(dim, 0, np.zeros(0, np.int64), np.zeros(0, np.int32), z.copy(), np.zeros((0, dim)),
                   np.zeros((0, dim)), np.zeros((0, dim)), z.copy(), z.copy(), z.copy(), z.copy(),
                   z.copy())

    def replace(self, **changes):
        return dataclasses.replace(self, **changes)
