"""Wall slip of the viscous terms ([walls] slip; docs/theory.md, "Free slip with a normal
damping"): with free_damped the artificial viscosity's fluid-wall pairs act on the
wall-normal approach only, so a slide along a wall feels no friction, an approach is braked,
and the term only takes energy out of the fluid's motion relative to the walls."""
import pathlib

import numpy as np
import pytest

from parsph.case.loader import load_case
from parsph.core.kinds import KIND_FLUID
from parsph.core.viscosity import monaghan_acceleration, wall_normal_viscosity
from parsph.terms.base import Evaluation
from parsph.terms.viscosity import Artificial
from parsph.testing import Setup

ROOT = pathlib.Path(__file__).parent.parent


@pytest.fixture
def tank(tmp_path):
    from mpi4py import MPI
    f = tmp_path / "tank.toml"
    f.write_text((ROOT / "cases" / "hydrostatic.toml").read_text() + '\n[walls]\nslip = "free_damped"\n')
    return Setup(load_case(f), MPI.COMM_SELF)


def normal_term(s, v):
    s.p.velocity[:] = 0.0
    s.p.velocity[:s.n] = v
    s.halo.update(s.p.velocity)
    ph = s.case.physics
    return wall_normal_viscosity(s.pairs, s.pk, s.p.kind, s.p.mass, s.p.density, s.p.velocity,
                                 ph.artificial_viscosity, s.case.scales.c, s.case.support_radius)


def floor_rows(s):
    """Owned fluid rows whose wall neighbours are all floor particles (away from the sides)."""
    x, y = s.p.position[:s.n, 0], s.p.position[:s.n, 1]
    fluid = s.p.kind[:s.n] == KIND_FLUID
    xf = x[fluid]
    h = s.case.support_radius
    return fluid & (x > xf.min() + 2 * h) & (x < xf.max() - 2 * h) & (y < y[fluid].min() + h)


def test_a_slide_along_the_floor_feels_nothing_an_approach_is_braked(tank):
    s = tank
    rows = floor_rows(s)
    assert rows.sum() > 10
    slide = np.zeros((s.n, 2))
    slide[:, 0] = 1.0
    a = normal_term(s, np.where(rows[:, None], slide, 0.0))
    assert np.abs(a[rows]).max() < 1e-12 * s.case.scales.c
    down = np.zeros((s.n, 2))
    down[:, 1] = -1.0
    a = normal_term(s, np.where(rows[:, None], down, 0.0))
    assert (a[rows, 1] > 0).all()                     # pushed back, along the normal only
    assert np.abs(a[rows, 0]).max() < 1e-9 * np.abs(a[rows, 1]).max()
    up = -down
    a = normal_term(s, np.where(rows[:, None], up, 0.0))
    assert np.abs(a[rows]).max() == 0.0               # receding: nothing


def test_it_only_dissipates(tank):
    s = tank
    fluid = s.p.kind[:s.n] == KIND_FLUID
    rng = np.random.default_rng(7)
    v = np.where(fluid[:, None], rng.standard_normal((s.n, 2)), 0.0)
    a = normal_term(s, v)
    m = s.p.mass[:s.n]
    power = float((m[:, None] * v * a)[fluid].sum())
    assert power < 0
    assert np.abs(a[~fluid]).max() == 0.0
    # each row's own share is <= 0: the pair powers are -(...)(v.n)^2
    assert ((m[:, None] * v * a).sum(axis=1)[fluid] <= 1e-15 * abs(power)).all()


def test_the_term_is_free_slip_plus_the_normal_part(tank):
    s = tank
    fluid = s.p.kind[:s.n] == KIND_FLUID
    v = np.where(fluid[:, None], np.random.default_rng(2).standard_normal((s.n, 2)), 0.0)
    normal = normal_term(s, v)
    from parsph.models.boundaries import Boundaries
    walls = Boundaries(s.case, s.comm, s.case.support_radius)
    assert walls.free_slip and walls.normal_damping
    term = Artificial(s.case.physics, s.case.scales)
    ev = Evaluation(s.comm, s.pairs, s.pk, s.p, s.halo, fluid, walls)
    a = term.acceleration(ev)
    mf = np.where(s.p.kind == KIND_FLUID, s.p.mass, 0.0)
    free = monaghan_acceleration(s.pairs, s.pk, mf, s.p.density, s.p.velocity, s.case.physics.artificial_viscosity,
                                 s.case.scales.c, s.case.support_radius)
    assert np.allclose(a, free + normal, rtol=1e-13, atol=1e-13 * np.abs(a).max())
