"""Model -> Simulation -> output writers and callbacks (after Oceananigans).

The Simulation owns the time loop: it advances the particles with a symplectic
kick-drift-kick leapfrog, keeps the decomposition current (migration, halo), and calls
output writers and callbacks on their schedules.
"""
import math
import time
from dataclasses import dataclass, field

import numpy as np

from parsph.parallel import allsum
from parsph.particles import Particles


def steps_for(t_end, dt):
    """Number of steps of size dt that reach t_end (the last step may end slightly past)."""
    return max(1, int(math.ceil(t_end / dt - 1e-9)))


def solver_text(model):
    """'  newton=3 ksp=21 dV=5.1e-12' from a model's closure diagnostics ('' without a closure)."""
    d = getattr(model, "diagnostics", None) or {}
    if "newton_its" not in d:
        return ""
    return f"  newton={d['newton_its']} ksp={d['ksp_its']} dV/V={d['max_volume_error']:.2e}"


@dataclass
class Progress:
    """Rank 0 prints a line every `every` steps; with verbose, every rank reports its load."""

    comm: object
    every: int
    n_steps: int
    verbose: bool = False
    out: object = None
    _t0: float = field(default=0.0, init=False)

    def _print(self, msg):
        print(msg, file=self.out, flush=True)

    def start(self, sim):
        self._t0 = time.perf_counter()
        if self.comm.rank == 0 and solver_text(sim.model):
            self._print(f"step {0:>7d}/{self.n_steps}  t=0 (initial closure){solver_text(sim.model)}")
        if self.verbose:
            p = sim.particles
            msgs = self.comm.gather(f"  rank {self.comm.rank}: {p.n_owned} owned particles", root=0)
            if self.comm.rank == 0:
                self._print("\n".join(msgs))

    def __call__(self, sim):
        if sim.step % self.every and sim.step != self.n_steps:
            return
        wall = time.perf_counter() - self._t0
        rate = sim.n_global * sim.step / wall if wall > 0 else float("nan")
        eta = wall / sim.step * (self.n_steps - sim.step) if sim.step else float("nan")
        if self.comm.rank == 0:
            self._print(f"step {sim.step:>7d}/{self.n_steps}  t={sim.t:.6g}  dt={sim.dt:.4g}  "
                        f"wall={wall:.2f}s  {rate:.3g} particle-steps/s  ETA {eta:.1f}s{solver_text(sim.model)}")

    def summary(self, sim):
        wall = time.perf_counter() - self._t0
        rate = sim.n_global * sim.step / wall if wall > 0 and sim.step else 0.0
        if self.comm.rank == 0:
            self._print(f"done: {sim.step} steps to t={sim.t:.6g}, {sim.n_global} particles on "
                        f"{self.comm.size} rank(s), {wall:.2f}s wall, {rate:.3g} particle-steps/s "
                        f"({rate / self.comm.size:.3g} per rank)")


class Simulation:
    """Advance `particles` with `model` for n_steps of dt.

    writers: objects with write(particles, step, t), called every output_every steps and
    at the first and last step; callbacks: callables f(sim) called after every step.
    """

    def __init__(self, comm, distributor, particles, model, dt, n_steps, n_global,
                 writers=(), output_every=10, callbacks=(), progress=None):
        self.comm, self.dist, self.particles, self.model = comm, distributor, particles, model
        self.dt, self.n_steps, self.n_global = float(dt), int(n_steps), int(n_global)
        self.writers, self.output_every = list(writers), int(output_every)
        self.callbacks, self.progress = list(callbacks), progress
        self.step, self.t = 0, 0.0
        self.halo = None

    # -- decomposition ----------------------------------------------------------------
    def _redistribute(self):
        """Migrate owned particles to their boxes and rebuild the ghosts the model needs."""
        p = self.particles
        owned = self.dist.migrate(p.owned())
        n_own = len(owned["id"])
        if self.model.ghost_width > 0:
            self.halo = self.dist.build_halo(owned["position"], self.model.ghost_width)
            owned = self.dist.add_ghosts(owned, self.halo)
        self.particles = Particles.from_dict(p.dim, owned, n_owned=n_own)

    def _evaluate(self, step):
        return self.model.evaluate(self.particles, self.halo, step)

    def _write(self):
        for w in self.writers:
            w.write(self.particles, self.step, self.t)

    def run(self):
        """Run to n_steps; returns self."""
        self._redistribute()
        self._evaluate(self.step)
        if self.progress:
            self.progress.start(self)
        self._write()
        while self.step < self.n_steps:
            self.advance()
            for cb in self.callbacks:
                cb(self)
            if self.progress:
                self.progress(self)
            if self.step % self.output_every == 0 or self.step == self.n_steps:
                self._write()
        if self.progress:
            self.progress.summary(self)
        return self

    def advance(self):
        """One kick-drift-kick leapfrog step (symplectic, second order)."""
        p, n, dt = self.particles, self.particles.n_owned, self.dt
        p.velocity[:n] += 0.5 * dt * p.acceleration[:n]
        p.position[:n] += dt * p.velocity[:n]
        self._redistribute()
        self._evaluate(self.step + 1)
        p = self.particles
        n = p.n_owned
        p.velocity[:n] += 0.5 * dt * p.acceleration[:n]
        self.step += 1
        self.t = self.step * dt

    def total(self, name):
        """Sum over all ranks of an owned per-particle quantity (collective)."""
        return allsum(self.comm, getattr(self.particles, name)[:self.particles.n_owned])
