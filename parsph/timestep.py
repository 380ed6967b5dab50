"""Time-step rules (called by the Simulation before every step, collectively): a fixed dt or
the CFL rule, and the stability bounds the CFL rule keeps (the closure damping's, particle
shifting's)."""
import numpy as np

from parsph.parallel import allmax, allmin


class FixedStep:
    """dt fixed by the case (s)."""

    def __init__(self, dt):
        self.dt = float(dt)

    def __call__(self, sim):
        return self.dt


class CFLStep:
    """dt = min(cfl dx / (c + |v|max) x min(1, h / L), cfl_force sqrt(dx / |a|max)), collective.

    dx: particle spacing (m); c: sound speed (m/s). The first bound is the acoustic CFL
    condition, the second keeps the displacement by the acceleration within a fraction of
    dx per step. long_wave_h: the support radius h (m) of the C1 closure, whose long waves
    are stiffer than C0's by L/h (L: the particles' largest extent, m; its closure Jacobian
    goes as k^4, not k^2: docs/theory.md, "Stiffness of the C1 closure"); None for C0.
    max_dt: an upper bound (s) whatever the CFL number (the closure damping's, damping_limit;
    the laminar viscosity's, core/viscosity.step_limit).
    shift: (A l, H, stiffness) of particle shifting (m, m, -), whose diffusion dr = -A l |v|max dt
    grad C is explicit: shift_limit (docs/theory.md, "Shift length"); None: off.
    """

    def __init__(self, dx, c, cfl=0.25, cfl_force=0.25, long_wave_h=None, max_dt=None, shift=None):
        self.dx, self.c, self.cfl, self.cfl_force = float(dx), float(c), float(cfl), float(cfl_force)
        self.long_wave_h = long_wave_h
        self.max_dt = max_dt
        self.shift = shift

    def __call__(self, sim):
        p, n = sim.particles, sim.particles.n_owned
        vmax = max(allmax(sim.comm, np.sqrt((p.velocity[:n] ** 2).sum(axis=1))), 0.0)
        amax = allmax(sim.comm, np.sqrt((p.acceleration[:n] ** 2).sum(axis=1)))
        dt = self.cfl * self.dx / (self.c + vmax)
        if self.long_wave_h:
            dt *= min(1.0, self.long_wave_h / extent(sim.comm, p.position[:n], self.dx))
        if amax > 0:
            dt = min(dt, self.cfl_force * np.sqrt(self.dx / amax))
        if self.max_dt:
            dt = min(dt, self.max_dt)
        if self.shift and vmax > 0:
            A_l, H, stiffness = self.shift
            dt = min(dt, shift_limit(A_l, H, vmax, stiffness))
        return dt


def damping_limit(h, c, beta, safety=0.9):
    """The largest stable leapfrog step (s) with the closure damping tau = beta h / c: the
    closure's fast band (omega ~ 4 c / h, measured) stays stable while (1 + 2 tau/dt)(omega dt)^2
    < 4, i.e. dt < (h / c)(sqrt(beta^2 + 1/4) - beta); `safety` below that (docs/theory.md,
    "Closure damping"). h: support radius (m), c (m/s)."""
    return safety * (h / c) * (np.sqrt(beta * beta + 0.25) - beta)


SHIFT_SAFETY = 0.9


def shift_limit(A_l, H, vmax, stiffness, safety=SHIFT_SAFETY):
    """The largest step (s) for which particle shifting's explicit diffusion, D = A l |v|max
    (m^2/s) over a support radius H (m), stays stable: D dt lambda_max < 2 with lambda_max =
    stiffness / H^2 (parsph.core.shifting.stiffness), `safety` below that."""
    return safety * 2.0 * H * H / (stiffness * A_l * vmax)


def extent(comm, x, dx):
    """Largest extent of the particles x (n, d) over all ranks along any axis, plus dx (m)."""
    return float(np.max(allmax(comm, x, axis=0) - allmin(comm, x, axis=0))) + dx
