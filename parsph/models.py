"""Models that give the particles their accelerations.

A model has `name`, `ghost_width` (m; 0 when it needs no neighbours) and
`evaluate(particles, halo, step)`, which fills the owned rows of acceleration (and of
density, volume and pressure where it computes them). Halo updates happen in the model's
driver before any kernel is called, never inside a kernel.
"""
import numpy as np


class FreeFlight:
    """No forces: particles move with constant velocity. The C0 information-theoretic
    model replaces it as the default (issue 3); it stays as a test of the machinery."""

    name = "free_flight"
    ghost_width = 0.0

    def evaluate(self, particles, halo, step):
        particles.acceleration[:particles.n_owned] = 0.0
        return {}


def make_model(case):
    return FreeFlight()
