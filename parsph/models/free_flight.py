"""FreeFlight: no forces; particles keep their velocity (closure = "none" in a case).

Kept as a check of the machinery (migration, output) against an exact answer: x = x0 + v t.
"""


class FreeFlight:
    name = "none"
    ghost_width = 0.0
    skin = 0.0
    diagnostics = {}

    def evaluate(self, particles, halo, step, dt=None):
        particles.acceleration[:particles.n_owned] = 0.0

    def resumable(self, step):
        return True

    def carried_state(self, n_owned):
        return {}

    def restore_carried_state(self, data, dt, halo=None):
        pass

    def rebuilt(self, particles, halo):
        pass
