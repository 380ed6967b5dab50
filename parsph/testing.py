"""A periodic (optionally disordered) lattice on owned + ghost rows, for tests and benchmarks."""
import numpy as np

from parsph.case.loader import load_case
from parsph.core import c0
from parsph.core.kernels import get_kernel
from parsph.core.neighbours import find_pairs
from parsph.parallel import Distributor
from parsph.particles import Particles
from parsph.scene import generate_particles

CASE_TEMPLATE = """
[case]
dimension = {dim}
[domain]
lower = {lower}
upper = {upper}
periodic = {periodic}
[particles]
spacing = {dx}
[[fluid]]
lower = {lower}
upper = {upper}
disorder = {disorder}
seed = 7
[physics]
c = {c}
[kernel]
name = "{kernel}"
support = {support}
[time]
dt = 0.001
t_end = 0.01
"""


def lattice_case(tmp_path, n=16, dim=2, disorder=0.2, c=10.0, kernel="wendland_c2", support=3.0):
    L = 1.0
    text = CASE_TEMPLATE.format(dim=dim, lower=[0.0] * dim, upper=[L] * dim, periodic=str([True] * dim).lower(),
                                dx=L / n, disorder=disorder, c=c, kernel=kernel, support=support)
    p = tmp_path / "lattice.toml"
    p.write_text(text)
    return load_case(p)


class Setup:
    """Particles of a case on comm with ghosts, pairs and kernel values; `rebuild(x)` moves them."""

    def __init__(self, case, comm):
        self.case, self.comm = case, comm
        self.kernel = get_kernel(case.kernel.name)
        self.dist = Distributor(comm, case.domain.lower, case.domain.upper, case.domain.periodic)
        p = generate_particles(case, comm)
        self.dist.partition(p.position)
        self.owned = self.dist.migrate(p.owned())
        self.rebuild(self.owned["position"])

    def rebuild(self, x_owned):
        case = self.case
        owned = dict(self.owned, position=np.array(x_owned))
        n = len(owned["id"])
        data, self.halo = self.dist.with_ghosts(owned, case.support_radius)
        self.p = Particles.from_dict(case.dimension, data, n_owned=n)
        self.pairs = find_pairs(self.p.position, n, case.support_radius)
        self.pk = c0.kernel_on_pairs(self.pairs, self.kernel, case.support_radius, case.dimension)
        self.p.density[:n] = c0.density(self.pairs, self.pk, self.p.mass)
        self.halo.update(self.p.density)
        return self

    @property
    def n(self):
        return self.p.n_owned
