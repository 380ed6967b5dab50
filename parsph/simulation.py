"""Model -> Simulation -> output writers and callbacks (after Oceananigans).

The Simulation owns the time loop: it advances the particles with an integrator
(parsph.integrators), keeps the decomposition current (migration, halo, the Verlet skin),
and calls output writers and callbacks on their schedules.
"""
import math
from dataclasses import replace

import numpy as np

from parsph.budget import EnergyBudget
from parsph.parallel import allmax, allsum
from parsph.particles import KIND_FLUID, Particles
from parsph.integrators import INTEGRATORS
from parsph.profiling import phase
from parsph.timestep import FixedStep
from parsph.callbacks import STAGES, Callback, IterationInterval


class Simulation:
    """Advance `particles` with `model` to t_end (or for n_steps).

    timestep: callable sim -> dt (FixedStep, CFLStep); integrator: "leapfrog"
    (kick-drift-kick, symplectic) or "midpoint" (implicit midpoint rule, fixed-point
    iterations to midpoint_tol); writers: objects with write(particles, step, t), called
    every output_every steps and at the first and last step; callbacks: Callbacks with a
    schedule and a stage, or plain callables f(sim) called after every step
    (parsph.callbacks); on_blowup(sim, exc, last_good_snapshot): the text a BlowUp ends with;
    outflow: a parsph.outflow.Outflow, which removes the fluid particles that leave through
    open sides at each migration, or None (every exit a blow-up); motion: a
    parsph.wall_motion.WallMotion, which carries the walls moved by a prescription, or None.
    """

    def __init__(self, comm, distributor, particles, model, timestep, n_global, t_end=None, n_steps=None,
                 integrator="leapfrog", writers=(), output_every=10, callbacks=(), midpoint_tol=1e-10,
                 midpoint_max_it=30, on_blowup=None, max_volume_error=1e-6, dt_floor=0.0, outflow=None,
                 motion=None):
        if t_end is None and n_steps is None:
            raise ValueError("give t_end or n_steps")
        self.comm, self.dist, self.particles, self.model = comm, distributor, particles, model
        self.timestep = timestep if callable(timestep) else FixedStep(timestep)
        self.n_global, self.t_end, self.n_steps = int(n_global), t_end, n_steps
        self.integrator = integrator
        if integrator not in INTEGRATORS:
            raise ValueError(f"unknown integrator {integrator!r}")
        self.midpoint_tol, self.midpoint_max_it = midpoint_tol, midpoint_max_it
        self.writers, self.output_schedule = list(writers), IterationInterval(int(output_every))
        self.callbacks = {stage: [] for stage in STAGES}
        for cb in callbacks:
            self.add_callback(cb)
        self.step, self.t, self.dt = 0, 0.0, 0.0
        self.halo = None
        self._layout_ids = None           # the owned ids of the last layout (rows_epoch)
        self.inner_iterations = 0
        self.on_blowup = on_blowup          # f(sim, exc, last_good_snapshot) -> text appended to the message
        self.max_volume_error = max_volume_error
        self.dt_floor = dt_floor            # s; a step below it stops the run (run.py: 1e-6 of cfl dx / c)
        self._restored = False        # restore() was called: run() continues, re-evaluates nothing
        # Verlet skin: owned positions when the ghosts were last built (a checkpoint carries
        # them, so that a restart rebuilds the same ghosts); _rebuild forces the next
        # redistribution to build them anew
        self._x_built, self._rebuild, self.rebuilds = None, True, 0
        self._x_restored, self._carried = None, {}
        self.halo_traffic = np.zeros(2)   # halo updates and bytes sent, of the halos before this one
        # sum over this rank's wraps of m (x before - x after) of fluid particles along periodic
        # axes (kg m): what a body force's potential -sum m b.x lost to the wraps
        self._wrapped = np.zeros(particles.dim)
        self.budget = EnergyBudget()      # each term's work on the fluid (parsph.budget)
        self.outflow, self.motion = outflow, motion
        if outflow is not None:
            # columns from step 0: the removed particles' own energy, what the cut did to the rest
            self.budget.work.update(outflow=0.0, outflow_cut=0.0)

    def add_callback(self, callback, schedule=None, stage=None):
        """Call `callback` (a Callback, or a callable f(sim) with `schedule` and `stage`,
        default every step after its checks; parsph.callbacks)."""
        if not isinstance(callback, Callback):
            callback = Callback(callback)
        if schedule is not None or stage is not None:
            callback = replace(callback, schedule=schedule or callback.schedule, stage=stage or callback.stage)
        self.callbacks[callback.stage].append(callback)

    def _call(self, stage):
        for cb in self.callbacks[stage]:
            cb(self)

    # -- decomposition ----------------------------------------------------------------
    def redistribute(self, migrate=True):
        """Migrate owned particles to their boxes (optional) and rebuild the ghosts; or,
        while the model's Verlet skin allows it, keep the owners and the ghost list and
        only refresh the ghost rows from their owners."""
        with phase("redistribute"):
            if migrate and self.outflow is not None:
                self._remove_outflow()
            if self._ghosts_still_valid():
                self._refresh_ghosts()
            else:
                if self.halo is not None:
                    self.halo_traffic += (self.halo.updates, self.halo.bytes_sent)
                self._redistribute_now(migrate)
                self.model.rebuilt(self.particles, self.halo)
                self._x_built = self.particles.position[:self.particles.n_owned].copy()
                self._rebuild = False
                self.rebuilds += 1

    def _remove_outflow(self):
        """Remove the fluid particles that left through open sides (collective); the ghosts
        are then built anew, and the budget books the energy they took (parsph.outflow)."""
        kept, count = self.outflow.remove(self.particles, self.model.body_force)
        if count:
            self.particles, self._rebuild = kept, True
            self.budget.work["outflow"] = -self.outflow.energy

    def _ghosts_still_valid(self):
        """True (on every rank) if no particle has moved half the skin since the ghosts and
        the model's candidate pairs were found: every pair now closer than the support was
        then closer than support + skin. Collective unless the answer is no everywhere."""
        skin = self.model.skin
        if skin <= 0 or self.halo is None or self._rebuild:      # the same on every rank
            return False
        n = self.particles.n_owned
        moved = allmax(self.comm, np.sqrt(((self.particles.position[:n] - self._x_built) ** 2).sum(axis=1)))
        return 2.0 * moved < skin

    # the ghost rows a step reads before the model recomputes them: id, kind and mass never
    # change; density is recomputed and sent by the model; acceleration, volume, target and
    # surface are only ever read on owned rows
    GHOST_REFRESH = ("position", "velocity", "pressure")

    def _refresh_ghosts(self):
        """The ghost rows that change between rebuilds, from their owners."""
        for k in self.GHOST_REFRESH:
            self.halo.update(getattr(self.particles, k), shift=(k == "position"))

    def _redistribute_now(self, migrate):
        p, old, before = self.particles, self.halo, self._layout_ids
        owned = self._migrate(p.owned()) if migrate else {k: v.copy() for k, v in p.owned().items()}
        n_own = len(owned["id"])
        if self.model.ghost_width > 0:
            owned, self.halo = self.dist.with_ghosts(owned, self.model.ghost_width)
            if old is not None and before is not None:
                # every rank owns the rows of the last layout (no migration, no removal): they
                # keep their epoch (the closure's AMG set-up carries over the new ghost layout)
                same = n_own == len(before) and bool(np.array_equal(owned["id"][:n_own], before))
                if not self.comm.allreduce(int(not same)):
                    self.halo.rows_epoch = old.rows_epoch
        self._layout_ids = np.array(owned["id"][:n_own])
        self.particles = Particles.from_dict(p.dim, owned, n_owned=n_own)

    def _migrate(self, data):
        """Distributor.migrate, tallying what the wraps take from a body force's potential
        (only where one acts along a periodic axis: the potential is exact elsewhere)."""
        b = self.model.body_force
        if b is not None and np.any(np.asarray(b)[self.dist.periodic] != 0):
            fluid = data["kind"] == KIND_FLUID
            x = data["position"][fluid]
            self._wrapped += (data["mass"][fluid, None] * (x - self.dist.wrap(x))).sum(axis=0)
        return self.dist.migrate(data)

    def evaluate(self, step, dt=None, t=None):
        """The model at the particles' positions, which are those of time t (default self.t)."""
        self.model.evaluate(self.particles, self.halo, step, dt=dt, t=self.t if t is None else t)
        self.budget.evaluated(self.model.diagnostics)

    def _write(self):
        with phase("output"):
            for w in self.writers:
                w.write(self.particles, self.step, self.t)

    def done(self):
        if self.n_steps is not None:
            return self.step >= self.n_steps
        return self.t >= self.t_end * (1 - 1e-12)

    def expected_steps(self):
        """Steps of the whole run (an estimate when dt adapts); local, no communication."""
        if self.n_steps is not None:
            return self.n_steps
        return self.step + int(math.ceil((self.t_end - self.t) / max(self.dt, 1e-300) - 1e-9))

    def restore(self, rows, meta, same_layout):
        """Continue from a checkpoint (parsph.io.checkpoint.read_checkpoint): this rank's
        owned rows, the run's time, step and dt, and the model's carried state. With the
        same layout the rows are used as they are, in their order, and nothing is
        re-evaluated (the accelerations and pressures are those of the interrupted run); the
        ghosts and the candidate pairs are rebuilt from the positions at the interrupted
        run's last rebuild (`x_built`), so the continuation is bitwise identical to a run
        that was never interrupted. Otherwise the rows migrate to their owners."""
        extra = [k for k in rows if k not in Particles.ARRAYS and k != "x_built"]
        data = {k: rows[k] for k in Particles.ARRAYS + tuple(extra)}
        if not same_layout:
            data = self._migrate(data)
        n = len(data["id"])
        self.particles = Particles.from_dict(self.particles.dim, data, n_owned=n)
        self._carried = {k: data[k] for k in extra}
        self._x_restored = np.array(rows["x_built"]) if same_layout and "x_built" in rows else None
        self.step, self.t, self.dt = int(meta["step"]), float(meta["t"]), float(meta["dt"])
        # the checkpoint holds the sum over every rank (none before it was kept): rank 0 carries it on
        import json
        self._wrapped = np.zeros(self.particles.dim)
        if self.comm.rank == 0 and meta.get("wrapped"):
            self._wrapped[:] = json.loads(meta["wrapped"])
        self.budget.restore(json.loads(meta["budget"]) if meta.get("budget") else None)
        if self.outflow is not None and meta.get("outflow"):
            self.outflow.restore(json.loads(meta["outflow"]))
            self.budget.work.setdefault("outflow", -self.outflow.energy)
        self._restored = True

    def _rebuild_as_interrupted(self):
        """After restore(): the ghosts and candidate pairs exactly as the interrupted run
        had them (built from the positions of its last rebuild), then refreshed to now; or,
        without those positions (another layout), built anew at the next step."""
        p, n = self.particles, self.particles.n_owned
        if self._x_restored is None:
            # positions already wrapped: migrating again would re-round them (not bitwise)
            self.redistribute(migrate=False)
            self._rebuild = True
            self.model.restore_carried_state(self._carried, self.dt)
            return
        x_now = p.position[:n].copy()
        p.position[:n] = self._x_restored
        with phase("redistribute"):
            self._redistribute_now(migrate=False)
            self.model.rebuilt(self.particles, self.halo)
            self.particles.position[:n] = x_now
            if self.halo is not None:
                self._refresh_ghosts()
        self._x_built, self._rebuild = self._x_restored.copy(), False
        self.rebuilds += 1
        self.model.restore_carried_state(self._carried, self.dt, self.halo)

    def run(self):
        """Run to the end (from a restored checkpoint if restore() was called); returns self."""
        if self._restored:
            self._rebuild_as_interrupted()
        else:
            self.redistribute()
            self.evaluate(self.step)
            self._check_initial_state()
            self.dt = self.timestep(self)       # collective: every rank, before any rank-0 branch
        self._call("start")
        if not self._restored:
            self._write()
        while not self.done():
            self._call("before_step")          # collective (signals: a checkpoint, then Interrupted)
            self._protected_step()
            self._call("after_step")
            if self.output_schedule(self):
                self._write()
            self._call("after_output")
        self._call("end")
        return self

    def _protected_step(self):
        """One step and its checks; a BlowUp gets the run's on_blowup text (the offending and
        the last good state written) appended."""
        from parsph.errors import BlowUp
        good = self.snapshot() if self.on_blowup is not None else None
        try:
            dt = self.timestep(self)
            if not np.isfinite(dt) or dt <= self.dt_floor:
                raise BlowUp(f"time step collapsed to {dt:.3e} s (floor {self.dt_floor:.3e} s) at step "
                             f"{self.step}, t = {self.t:.6g}")
            if self.n_steps is None and self.t + dt > self.t_end:
                dt = self.t_end - self.t
            self.dt = dt
            self.advance(dt)
            self.check_state()
        except BlowUp as exc:
            if self.on_blowup is None:
                raise
            raise BlowUp(f"{exc}\n{self.on_blowup(self, exc, good)}") from None

    def advance(self, dt=None):
        """One step of the integrator."""
        dt = self.timestep(self) if dt is None else dt
        self.dt = dt
        INTEGRATORS[self.integrator](self, dt)
        self.step += 1
        self.t += dt

    def _check_initial_state(self):
        """Step 0 passes the state checks of every step (an unconverged initial closure is no
        state to run from, nor a good one to keep): a BlowUp here names step 0 and writes the
        offending state; there is no earlier good state."""
        from parsph.errors import BlowUp
        try:
            self._state_checks()
        except BlowUp as exc:
            if self.on_blowup is None:
                raise
            raise BlowUp(f"{exc} (the initial state: there is no earlier good state)\n"
                         f"{self.on_blowup(self, exc, None)}") from None

    def check_state(self):
        """The state checks (_state_checks), then the `check` callbacks (the energy guard)."""
        self._state_checks()
        self._call("check")

    def _state_checks(self):
        """Stop every rank with a diagnosis (BlowUp, collective) if any owned particle has a
        non-finite position, velocity, acceleration or pressure, if a fluid particle left
        the domain along a non-periodic axis, or if the closure's volume error exceeds
        max_volume_error (or is not a number); runs before the step's output, so NaN is never
        written."""
        from parsph.errors import BlowUp
        p, n = self.particles, self.particles.n_owned
        bad = ~(np.isfinite(p.position[:n]).all(1) & np.isfinite(p.velocity[:n]).all(1)
                & np.isfinite(p.acceleration[:n]).all(1) & np.isfinite(p.pressure[:n]))
        lo, hi, per = self.dist.lower, self.dist.upper, self.dist.periodic
        if self.outflow is not None:       # open sides excused (parsph.outflow)
            out = ~bad & self.outflow.escaped(p.position[:n], p.kind[:n])
        else:
            out = ~bad & np.any(((p.position[:n] < lo) | (p.position[:n] > hi)) & ~per, axis=1)
        counts = self.comm.allreduce(np.array([int(bad.sum()), int(out.sum())]))
        verr = float(self.model.diagnostics.get("max_volume_error", 0.0))
        for what, mask, count in (("non-finite state", bad, counts[0]), ("left the domain", out, counts[1])):
            if count:
                where = self.comm.allgather([(int(i), [float(c) for c in x]) for i, x in
                                             zip(p.id[:n][mask][:5], p.position[:n][mask][:5])])
                first = sorted(w for part in where for w in part)[:5]
                txt = ", ".join(f"id {i} at ({', '.join(f'{c:.4g}' for c in x)})" for i, x in first)
                hint = ("reduce dt or raise the resolution" if what == "non-finite state" else
                        f"the domain is [{', '.join(f'{a:g}' for a in lo)}] - [{', '.join(f'{a:g}' for a in hi)}]; "
                        + ("through a side that walls cover: the particles went through the wall (reduce dt, "
                           "thicken the wall)" if self.outflow is not None else
                           "enlarge it or close the scene with walls ([domain] outflow = \"stop\": no side is open)"))
                raise BlowUp(f"blow-up at step {self.step}, t = {self.t:.6g}: {count} particle(s) {what} "
                             f"({txt}); {hint}")
        if not verr <= self.max_volume_error:        # NaN included
            raise BlowUp(f"blow-up at step {self.step}, t = {self.t:.6g}: closure volume error "
                         f"max |V - V0|/V0 = {verr:.3e} above [checks] max_volume_error = {self.max_volume_error:g}")

    # -- state kept for diagnosis and interruption -------------------------------------
    def snapshot(self):
        """Copies of what a checkpoint holds, at this step (owned rows, this rank): the
        particle arrays, the model's carried state, the owned positions at the last
        neighbour rebuild (what the Verlet skin and the ghost list were built from) and
        whether the model's next evaluation depends on nothing else (`resumable`)."""
        p, n = self.particles, self.particles.n_owned
        rows = {k: getattr(p, k)[:n].copy() for k in Particles.ARRAYS}
        rows.update(self.model.carried_state(n))
        if self._x_built is not None and len(self._x_built) == n:
            rows["x_built"] = self._x_built.copy()
        return {"rows": rows, "step": self.step, "t": self.t, "dt": self.dt, "resumable": bool(self.model.resumable(self.step + 1)),
                "output_steps": [list(w.written) for w in self.writers], "wrapped": self._wrapped.copy(),
                "budget": self.budget.state(), "outflow": self.outflow.state() if self.outflow is not None else None}

    def wrapped_shift(self):
        """(d,) kg m: sum over every wrap so far of m (x before - x after), fluid particles,
        all ranks (collective)."""
        out = np.empty_like(self._wrapped)
        self.comm.Allreduce(self._wrapped, out)
        return out

    def total(self, name):
        """Sum over all ranks of an owned per-particle quantity (collective)."""
        return allsum(self.comm, getattr(self.particles, name)[:self.particles.n_owned])
