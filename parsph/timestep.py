"""Time-step rules (called by the Simulation before every step, collectively): a fixed dt or
the CFL rule; the stability bounds the CFL rule keeps (the closure damping's, particle
shifting's, C1's long waves; the laminar viscosity's is core/viscosity.step_limit); and the
warnings for a fixed dt above any of them. The one home of every time-step bound."""
import sys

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
    max_dt: an upper bound (s) whatever the CFL number (the laminar viscosity's,
    core/viscosity.step_limit); live_max_dt: a callable giving one that may fall during the
    run (the closure damping's, damping_limit at the band it has seen), the same on every rank.
    shift: (A l, H, stiffness) of particle shifting (m, m, -), whose diffusion dr = -A l |v|max dt
    grad C is explicit: shift_limit (docs/theory.md, "The shift's length, and its step bound"); None: off.
    hyper: (B H^3 (m^3), sigma_max (1/m^2)) of the hyperviscosity, explicit too: hyper_limit; None: off.
    """

    def __init__(self, dx, c, cfl=0.25, cfl_force=0.25, long_wave_h=None, max_dt=None, shift=None, hyper=None,
                 live_max_dt=None):
        self.dx, self.c, self.cfl, self.cfl_force = float(dx), float(c), float(cfl), float(cfl_force)
        self.long_wave_h = long_wave_h
        self.max_dt = max_dt
        self.live_max_dt = live_max_dt
        self.shift = shift
        self.hyper = hyper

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
        if self.live_max_dt is not None:
            dt = min(dt, self.live_max_dt())
        if self.shift and vmax > 0:
            A_l, H, stiffness = self.shift
            dt = min(dt, shift_limit(A_l, H, vmax, stiffness))
        if self.hyper and vmax > 0:
            dt = min(dt, hyper_limit(*self.hyper, vmax))
        return dt


# the closure's fast band: omega h / c, measured (docs/theory.md, "Closure damping")
FAST_BAND = 4.0
# the leapfrog's frequency error on the fast band the bounded scenes' rule allows:
# omega_num dt = 2 arcsin(omega dt / 2), within 10 % of omega dt while omega dt <= 4/3
FAST_BAND_OMEGA_DT = 4.0 / 3.0


def bounded_cfl(support):
    """The default acoustic CFL number (dt = cfl dx / (c + |v|max)) of a scene with walls or
    a free surface and no regularisation of its own: the step at which the leapfrog
    resolves the closure's fast band, omega = FAST_BAND c / h, with omega dt =
    FAST_BAND_OMEGA_DT (the stability bound is omega dt = 2); support: h / dx. In dx / c
    units dt = (4/3) / 4 h / c = support / 3 (docs/theory.md, "The step of a bounded scene")."""
    return FAST_BAND_OMEGA_DT / FAST_BAND * float(support)


def damping_limit(h, c, beta, safety=0.9, band=FAST_BAND):
    """The largest stable leapfrog step (s) with the closure damping tau = beta h / c: the
    closure's fast band (omega = band c / h; FAST_BAND, measured, unless the run has seen
    more: parsph.terms.damping) stays stable while (1 + 2 tau/dt)(omega dt)^2 < 4, i.e.
    dt < (h / c)(sqrt(beta^2 + 4 / band^2) - beta); `safety` below that (docs/theory.md,
    "Closure damping"). h: support radius (m), c (m/s)."""
    return safety * (h / c) * (np.sqrt(beta * beta + 4.0 / (band * band)) - beta)


SHIFT_SAFETY = 0.9


def shift_limit(A_l, H, vmax, stiffness, safety=SHIFT_SAFETY):
    """The largest step (s) for which particle shifting's explicit diffusion, D = A l |v|max
    (m^2/s) over a support radius H (m), stays stable: D dt lambda_max < 2 with lambda_max =
    stiffness / H^2 (parsph.core.shifting.stiffness), `safety` below that."""
    return safety * 2.0 * H * H / (stiffness * A_l * vmax)


def hyper_limit(BH3, sigma_max, vmax, safety=SHIFT_SAFETY):
    """The largest step (s) at which the hyperviscosity's fastest lattice mode, decaying at
    lambda = nu4 sigma_max^2 (nu4 = B H^3 |v|max, m^4/s), stays monotone under the kick-drift-kick
    ((1 - dt lambda / 2)^2 per step: dt lambda < 2), `safety` below that."""
    return safety * 2.0 / (BH3 * vmax * sigma_max * sigma_max)


def extent(comm, x, dx):
    """Largest extent of the particles x (n, d) over all ranks along any axis, plus dx (m)."""
    return float(np.max(allmax(comm, x, axis=0) - allmin(comm, x, axis=0))) + dx


C1_LIMIT = 0.6      # the C1 closure's measured leapfrog limit, in h^2 / (c L) (docs/theory.md)


def c1_limit(h, c, L):
    """The C1 closure's measured leapfrog limit (s): its long waves' stiffness grows as L / h
    (h support radius, c sound speed, L the particles' extent; docs/theory.md, "Stiffness of
    the C1 closure"). The CFL rule keeps its step below by the factor h / L."""
    return C1_LIMIT * h * h / (c * L)


def warn_fixed_dt(case, comm, particles, model):
    """Every bound of the model a case's fixed dt exceeds, a warning each on rank 0: the
    closure damping's, the laminar viscosity's, the shift's, the hyperviscosity's and C1's
    (collective). The CFL rule keeps below all of them; a fixed dt is the user's."""
    if not case.time.dt:
        return
    _damping_dt(case, comm)
    _viscous_dt(case, comm)
    _shift_dt(case, comm, particles, model)
    _hyper_dt(case, comm, particles, model)
    _c1_dt(case, comm, particles)


def _damping_dt(case, comm):
    """A warning on rank 0 when a fixed dt exceeds the closure damping's stability bound."""
    if not (case.time.dt and case.closure.damping > 0):
        return
    limit = damping_limit(case.support_radius, case.physics.c, case.closure.damping, safety=1.0)
    if case.time.dt > limit and comm.rank == 0:
        print(f"warning: dt = {case.time.dt:g} s is above the closure damping's stability limit ~(h/c)(sqrt(b^2 + 1/4) - b) "
              f"= {limit:.3g} s (h = {case.support_radius:g} m, c = {case.physics.c:g} m/s, b = {case.closure.damping:g}): "
              "the closure's fast band grows and the pressure is lost; use a smaller dt or leave it out to use "
              "the CFL rule, which keeps below it (docs/theory.md, \"Closure damping\")", file=sys.stderr, flush=True)


def _viscous_dt(case, comm):
    """A warning on rank 0 when a fixed dt exceeds the laminar term's monotone limit 2 /
    lambda_max (twice the bound the CFL rule keeps: docs/theory.md, "The viscous step bound")."""
    if not (case.time.dt and case.physics.viscosity > 0 and case.model.closure != "none"):
        return
    from parsph.core.kernels import get_kernel
    from parsph.core.viscosity import step_limit
    limit = 2.0 * step_limit(case.physics.viscosity, case.particles.spacing, get_kernel(case.kernel.name), case.kernel.support, case.dimension,
                             case.physics.viscosity_eta)
    if case.time.dt > limit and comm.rank == 0:
        print(f"warning: dt = {case.time.dt:g} s is above the laminar viscosity's limit 2 dx^2 / (nu s) = {limit:.3g} s "
              f"(nu = {case.physics.viscosity:g} m^2/s, dx = {case.particles.spacing:g} m): the shortest waves' decay overshoots, and "
              "beyond twice that it grows; use a smaller dt or leave it out to use the CFL rule, which keeps below "
              "half of it (docs/theory.md, \"The viscous step bound\")", file=sys.stderr, flush=True)


def _initial_speed_limit(case, comm, particles, model, key, limit_of):
    """(limit (s), |v|max (m/s), the bound's parameters) of the model's speed-dependent bound
    `key` (Model.step_bounds) at the initial peak speed, or None without a fixed dt or that
    bound (collective). limit_of(parameters, vmax): the limit at safety 1."""
    bounds = model.step_bounds()
    if not (case.time.dt and key in bounds):
        return None
    vmax = max(allmax(comm, np.sqrt((particles.velocity ** 2).sum(axis=1))), 0.0)
    return (limit_of(bounds[key], vmax) if vmax > 0 else np.inf), vmax, bounds[key]


def _shift_dt(case, comm, particles, model):
    """A warning on rank 0 when a fixed dt exceeds particle shifting's diffusion bound at the
    initial peak speed (collective; docs/theory.md, "The shift's length, and its step bound")."""
    got = _initial_speed_limit(case, comm, particles, model, "shift",
                               lambda b, v: shift_limit(b[0], b[1], v, b[2], safety=1.0))
    if got is None:
        return
    limit, vmax, (A_l, H, stiff) = got
    if case.time.dt > limit and comm.rank == 0:
        print(f"warning: dt = {case.time.dt:g} s is above particle shifting's diffusion limit 2 H^2/(lambda A l |v|max) = "
              f"{limit:.3g} s (A l = {A_l:g} m, H = {case.support_radius:g} m, "
              f"|v|max = {vmax:.3g} m/s): the shift can amplify the disorder it should remove; use a smaller dt, "
              "a smaller shifting.coefficient, or the CFL rule, which keeps below it", file=sys.stderr, flush=True)


def _hyper_dt(case, comm, particles, model):
    """A warning on rank 0 when a fixed dt exceeds the hyperviscosity's monotone limit at the
    initial peak speed (collective; docs/theory.md, "Hyperviscosity")."""
    got = _initial_speed_limit(case, comm, particles, model, "hyper",
                               lambda b, v: hyper_limit(*b, v, safety=1.0))
    if got is None:
        return
    limit, vmax, _ = got
    if case.time.dt > limit and comm.rank == 0:
        print(f"warning: dt = {case.time.dt:g} s is above the hyperviscosity's limit 2/(nu4 sigma_max^2) = {limit:.3g} s "
              f"(nu4 = B H^3 |v|max, B = {case.physics.hyperviscosity:g}, |v|max = {vmax:.3g} m/s): the shortest waves' "
              "decay overshoots; use a smaller dt or the CFL rule, which keeps below it", file=sys.stderr, flush=True)


def _c1_dt(case, comm, particles):
    """A warning on rank 0 when a fixed dt exceeds the C1 closure's measured leapfrog limit
    0.6 h^2 / (c L) (collective; docs/theory.md, "Stiffness of the C1 closure")."""
    if case.model.closure != "C1" or not case.time.dt:
        return
    L = extent(comm, particles.position, case.particles.spacing)
    limit = c1_limit(case.support_radius, case.physics.c, L)
    if case.time.dt > limit and comm.rank == 0:
        print(f"warning: dt = {case.time.dt:g} s is above the C1 closure's stability limit ~0.6 h^2/(c L) = {limit:.3g} s "
              f"(h = {case.support_radius:g} m, L = {L:g} m: its long waves are stiff); expect an energy stop, "
              "or leave dt out to use the CFL rule (docs/theory.md)", file=sys.stderr, flush=True)
