"""FreeFlight: no forces; particles keep their velocity (closure = "none" in a case).

Kept as a check of the machinery (migration, output) against an exact answer: x = x0 + v t.
"""

from parsph.models.base import Model


class FreeFlight(Model):
    name = "none"

    def evaluate(self, particles, halo, step, dt=None, t=None):
        particles.acceleration[:particles.n_owned] = 0.0
