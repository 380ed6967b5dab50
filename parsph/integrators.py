"""The time integrators: one step of the Simulation `sim` (its particles, model,
decomposition and evaluation), kick-drift-kick leapfrog or the implicit midpoint rule."""
import numpy as np

from parsph.core.kinds import KIND_WALL
from parsph.errors import BlowUp
from parsph.parallel import allmax
from parsph.profiling import phase


def mobile_rows(p, motion=None):
    """(n_owned, 1) 1.0 for particles the integrator moves (fluid, and walls translating at
    their velocity), 0.0 for fixed and sliding walls, which stay in place, and for walls that
    a prescribed motion (parsph.wall_motion) carries instead."""
    mobile = p.kind[:p.n_owned] != KIND_WALL
    if motion is not None:
        mobile &= ~motion.rows(p)
    return mobile.astype(float)[:, None]


def leapfrog(sim, dt):
    """Kick-drift-kick (velocity Verlet): symplectic, second order, one evaluation.

    With particle shifting the drift adds the model's shift dr (from the previous
    evaluation) and carries the velocity along it, v += (grad v) dr; with the transport
    velocity it moves by dt (v + dt/2 a_b) and leaves v alone; either step is no longer
    symplectic (docs/theory.md). Each kick advances the energy budget (parsph.budget).
    """
    p, n = sim.particles, sim.particles.n_owned
    with phase("integrate"):
        sim.budget.kick(0.5 * dt)
        p.velocity[:n] += 0.5 * dt * p.acceleration[:n]
        # shifting, transport velocity
        mobile = mobile_rows(p, sim.motion)
        sim.budget.drifted(sim.comm, sim.model.regularise_drift(p, dt, mobile))
        p.position[:n] += dt * p.velocity[:n] * mobile
        if sim.motion is not None:
            sim.motion.move(p, sim.t, sim.t + dt)
    sim.redistribute()
    sim.evaluate(sim.step + 1, dt, t=sim.t + dt)
    p = sim.particles
    n = p.n_owned
    with phase("integrate"):
        sim.budget.kick(0.5 * dt)
        p.velocity[:n] += 0.5 * dt * p.acceleration[:n]


def midpoint(sim, dt):
    """Implicit midpoint: v_m = v0 + dt/2 a(x0 + dt/2 v_m), x1 = x0 + dt v_m, v1 = 2 v_m - v0.

    Symplectic and symmetric; the midpoint velocity is found by fixed-point iteration
    (each iteration one evaluation, closure included), without migration: ghosts are
    rebuilt from the moved owned particles, and particles migrate once at the end.
    """
    p, n = sim.particles, sim.particles.n_owned
    x0, v0 = p.position[:n].copy(), p.velocity[:n].copy()
    mobile = mobile_rows(p, sim.motion)
    vm = v0 + 0.5 * dt * p.acceleration[:n]
    for it in range(1, sim.midpoint_max_it + 1):
        p = sim.particles
        p.position[:n] = x0 + 0.5 * dt * vm * mobile
        p.velocity[:n] = vm
        if sim.motion is not None:
            sim.motion.move(p, sim.t, sim.t + 0.5 * dt)
        sim.redistribute(migrate=False)
        sim.evaluate(sim.step + 1, t=sim.t + 0.5 * dt)
        p = sim.particles
        vm_new = v0 + 0.5 * dt * p.acceleration[:n]
        change = allmax(sim.comm, np.abs(vm_new - vm).ravel())
        scale = allmax(sim.comm, np.abs(vm_new).ravel())
        vm = vm_new
        if change <= sim.midpoint_tol * max(scale, 1e-300):
            break
    else:
        raise BlowUp(f"implicit midpoint did not converge at step {sim.step + 1} in "
                          f"{sim.midpoint_max_it} iterations (change {change:.2e}); reduce dt")
    sim.inner_iterations = it
    sim.budget.midpoint(dt)
    p.position[:n] = x0 + dt * vm * mobile
    p.velocity[:n] = 2 * vm - v0
    if sim.motion is not None:
        sim.motion.move(p, sim.t, sim.t + dt)
    sim.redistribute()
    sim.evaluate(sim.step + 1, t=sim.t + dt)


INTEGRATORS = {"leapfrog": leapfrog, "midpoint": midpoint}
