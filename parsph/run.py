"""Assemble a run from a validated case: scene, decomposition, model, writers, simulation."""
import os
import sys
from dataclasses import dataclass

import numpy as np

from parsph.callbacks import Callback, IterationInterval
from parsph.diagnostics import Diagnostics
from parsph.guards import EnergyGuard
from parsph.io import ParticleWriter, write_run_info
from parsph import output_fields
from parsph.io.checkpoint import case_fingerprint
from parsph.models import make_model
from parsph.parallel import Distributor, allsum
from parsph.particles import KIND_FLUID
from parsph.scene import count_particles, generate_particles
from parsph.progress import Progress
from parsph.simulation import Simulation
from parsph.timestep import CFLStep, FixedStep, warn_fixed_dt
from parsph.wall_motion import WallMotion


def petsc_options(model=None):
    """The PETSc options of the run (values as strings, None for flags): the database (the
    command line's) and what the model's solvers read under their prefixes."""
    from petsc4py import PETSc
    out = PETSc.Options().getAll()
    if model is not None:
        out.update(model.solver_options())
    return out


def _on_blowup(case, comm, ckpt, sim, good):
    """Write the offending state (marked, for inspection) and a checkpoint of the last good
    one (collective); returns the lines that end the error message."""
    bad = ckpt.write(sim, path=os.path.join(case.output.directory, "blowup", f"{case.name}_{sim.step:08d}_offending.h5"),
                     extra_attrs={"offending": True})
    last = ckpt.write_state(good, sim.particles.dim) if good is not None else None
    lines = [f"offending state (for inspection, not for restart): {bad}"]
    if last:
        lines.append(f"last good state, step {good['step']} (t = {good['t']:.6g}): {last}; "
                     f"restart with --restart {last}")
    return "\n".join(lines)


def _warn_blind_probes(case, comm):
    """A warning on rank 0 for each probe deeper inside a wall block than the support radius:
    no fluid particle can come within its reach, so it reads p = 0 (dry) the whole run."""
    if comm.rank != 0:
        return
    h = case.support_radius
    for q in case.probes:
        x = np.asarray(q.position, float)
        for k, w in enumerate(b for b in case.walls.blocks if b.mesh is None):
            depth = float(np.min(np.minimum(x - np.asarray(w.lower), np.asarray(w.upper) - x)))
            if depth > h:
                print(f"warning: probe {q.name} at {list(q.position)} lies {depth:.3g} m inside wall#{k + 1}, more "
                      f"than the support radius {h:.3g} m: no fluid comes within its reach and it reads p = 0 all "
                      "the run (a wall sensor is a probe on the wall's face, docs/writing-a-case.md)",
                      file=sys.stderr, flush=True)


def _warn_low_c(case, comm, particles):
    """A warning on rank 0 when c is under 3 times the initial peak speed (collective): the
    run is stable there but its error grows as c/U falls (docs/stability.md)."""
    from parsph.parallel import allmax
    vmax = max(allmax(comm, np.sqrt((particles.velocity ** 2).sum(axis=1))), 0.0)
    if case.model.closure != "none" and vmax > case.physics.c / 3 and comm.rank == 0:
        print(f"warning: c = {case.physics.c:g} m/s is {case.physics.c / vmax:.2g} times the initial peak speed {vmax:.3g} m/s; "
              "below ~3 the error grows (Taylor-Green at 16^2, t = 0.5: velocity error 0.53 at c = 10 U, "
              "0.82 at c = U, 1.28 at c = U/2; docs/stability.md)",
              file=sys.stderr, flush=True)


def case_timestep(case, model):
    """The run's time-step rule: the case's fixed dt, or the CFL rule with the model's own
    bounds (Model.step_bounds: C1's long waves, the closure damping's, the laminar
    viscosity's, the shift's)."""
    if case.time.dt:
        return FixedStep(case.time.dt)
    return CFLStep(case.particles.spacing, case.physics.c, case.time.cfl, case.time.cfl_force, **model.step_bounds())


@dataclass
class Run:
    """An assembled run (assemble()): the Simulation and what reports on it."""

    case: object
    comm: object
    sim: Simulation
    diagnostics: Diagnostics
    probes: object = None          # parsph.io.probes.Probes or None
    writer: object = None          # the ParticleWriter, None without output
    signals: object = None         # the SignalFlag, None without output
    progress: object = None        # the Progress, None without output

    def execute(self):
        """Run to the end; the model's solvers are freed on every rank however it ends
        (collective); the signal handlers are put back."""
        try:
            self.sim.run()
        finally:
            if self.signals is not None:
                self.signals.restore()
        self.sim.model.close()          # collective: every rank frees its PETSc objects here
        return self.sim


def run_case(case, comm, n_steps=None, verbose=False, petsc_args=(), restart=None):
    """Run `case` to its t_end (or for n_steps) on `comm`, writing into case.output.directory;
    restart: a checkpoint file to continue from. Returns the Simulation."""
    run = assemble(case, comm, n_steps, verbose=verbose, petsc_args=petsc_args, restart=restart)
    sim = run.execute()
    _report(case, comm, sim, run.diagnostics, run.probes, run.writer, run.progress)
    return sim


def assemble(case, comm, n_steps=None, verbose=False, petsc_args=(), restart=None, output=True, callbacks=()):
    """The run of `case` on `comm`, built (collective): scene, decomposition, model, monitors
    and, with `output`, the particle writer, run.json, progress lines, checkpoints, signal
    handling and the blow-up files (without: what a study program runs, its own callbacks
    added). restart: a checkpoint file to continue from. Returns a Run."""
    from parsph.io.checkpoint import Checkpointer, read_checkpoint
    from parsph.io.space import on_rank0
    from parsph.signals import SignalFlag
    dist = Distributor(comm, case.domain.lower, case.domain.upper, case.domain.periodic)
    # the layout always comes from the initial scene, so that a restart has the same boxes
    particles = generate_particles(case, comm)
    dist.partition(particles.position)
    n_global = count_particles(case)
    state = read_checkpoint(restart, case, comm) if restart else None
    model = make_model(case, comm)
    _warn_low_c(case, comm, particles)
    warn_fixed_dt(case, comm, particles, model)
    _warn_blind_probes(case, comm)
    on_rank0(comm, lambda: os.makedirs(case.output.directory, exist_ok=True), "the output directory",
             case.output.directory)
    diag, probes, monitors = _monitors(case, comm, state, restart, figure=output)
    guard = EnergyGuard(diag, case.checks.max_energy_growth, case.physics.c, case.physics.gravity, case.domain.lower,
                        case.domain.upper, warn=case.checks.energy_warning, damped=case.closure.damping > 0)
    monitors += [Callback(guard.start, stage="start"), Callback(guard, stage="check")]
    writer = signals = on_blowup = progress = None
    if output:
        writer = _writer(case, comm, dist, n_global, model, state, n_steps, petsc_args)
        ckpt = (Checkpointer(comm, case, every=case.checkpoint.every, minutes=case.checkpoint.minutes,
                             keep=case.checkpoint.keep) if case.checkpoint.every or case.checkpoint.minutes else None)

        def checkpointer():
            return ckpt or Checkpointer(comm, case, keep=case.checkpoint.keep)
        signals = SignalFlag(comm, checkpointer)
        progress = Progress(comm, case.output.progress_every, verbose=verbose, out=sys.stdout)
        monitors += progress.callbacks()
        monitors.append(Callback(signals.check, stage="before_step"))
        if ckpt is not None:
            monitors.append(Callback(ckpt, stage="after_output"))

        def on_blowup(s, exc, good):
            return _on_blowup(case, comm, checkpointer(), s, good)
    sim = Simulation(comm, dist, particles, model, case_timestep(case, model), n_global, t_end=case.time.t_end, n_steps=n_steps,
                     integrator=case.time.integrator, writers=[writer] if writer else [], output_every=case.output.every,
                     callbacks=monitors + list(callbacks), on_blowup=on_blowup,
                     max_volume_error=case.checks.max_volume_error, outflow=_outflow(case, comm, particles),
                     motion=WallMotion.of_case(case),
                     dt_floor=1e-6 * (case.time.dt if case.time.dt else case.time.cfl * case.particles.spacing / case.physics.c))
    if writer is not None:
        writer.bind(sim, case)         # the derived output fields are computed from the run
    if state is not None:
        _restore(sim, state, restart, comm)
    return Run(case, comm, sim, diag, probes, writer, signals, progress)


def _writer(case, comm, dist, n_global, model, state, n_steps, petsc_args):
    """The particle writer of a run and its run.json (collective)."""
    from parsph.io.space import on_rank0
    out = case.output.directory
    writer = ParticleWriter(out, case.name, comm, dist, n_global, fields=output_fields.written(case),
                            resume=_kept_output_steps(case, comm, state))
    on_rank0(comm, lambda: write_run_info(os.path.join(out, "run.json"), case, comm.size, petsc_options(model),
                                          extra={"model": model.name, "n_particles": n_global, "n_steps": n_steps,
                                                 "fingerprint": case_fingerprint(case),
                                                 "petsc_command_line": list(petsc_args), "tolerances": case.tolerances,
                                                 "tolerances_set": list(case.preset),
                                                 "regularisation": case.model.regularisation}),
             "run.json", out)
    if comm.rank == 0 and case.model.regularisation == "standard":
        print(f"regularisation \"standard\" (docs/theory.md): support {case.kernel.support:g} dx, shifting "
              f"{case.shifting.coefficient:g} ({case.shifting.energy}), closure damping {case.closure.damping:g}, "
              f"cfl {case.time.cfl:g}; [model] regularisation = \"none\" for the plain model", flush=True)
    if comm.rank == 0 and case.tolerances:
        print(f"tolerances \"{case.tolerances}\": " + (", ".join(case.preset) if case.preset else
              "nothing set (the case file sets every knob of the preset)"), flush=True)
    return writer


def _kept_output_steps(case, comm, state):
    """The output steps a restarted run keeps in its index: those of the checkpoint's run up to
    its step that are in this --out (collective); None for a fresh run."""
    import json
    if state is None:
        return None
    out = case.output.directory
    kept = [s for s in json.loads(state[1]["output_steps"]) if s <= int(state[1]["step"])]
    # restarted into another --out: continue there with the output steps it holds (none:
    # a fresh index from the checkpoint's step on), not with files that are elsewhere
    present = None
    if comm.rank == 0:
        present = [s for s in kept if os.path.isfile(os.path.join(out, "data", f"{case.name}_{s:08d}.h5"))]
        if len(present) < len(kept):
            print(f"note: {out} holds {len(present)} of the {len(kept)} output steps the checkpoint's run wrote "
                  f"up to step {int(state[1]['step'])}; its index continues from "
                  f"{'those' if present else 'the checkpoint'} (the others stay where they were written)",
                  flush=True)
    return comm.bcast(present, root=0)


def _monitors(case, comm, state, restart, figure=True):
    """(Diagnostics, Probes or None, their callbacks) of a run; a restart resumes the
    diagnostics and probes of the checkpoint's run."""
    out = case.output.directory
    diag = Diagnostics(comm, out, figure=figure)
    if state is not None:
        # restarted into another directory: the diagnostics of the checkpoint's own run
        source = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(restart))), "diagnostics.csv")
        callbacks = [Callback(lambda sim: diag.resume(sim, source=source), stage="start")]
    else:
        callbacks = [Callback(diag.start, stage="start")]
    callbacks.append(Callback(diag))
    probes = None
    if case.probes:
        from parsph.core.kernels import get_kernel
        from parsph.io.probes import Probes
        probes = Probes(comm, out, [q.name for q in case.probes], [q.position for q in case.probes],
                        get_kernel(case.kernel.name), case.support_radius, case.domain.lower, case.domain.upper, case.domain.periodic,
                        walls=[q.walls for q in case.probes])
        callbacks += [Callback(probes.resume if state is not None else probes.start, stage="start"),
                      Callback(probes, IterationInterval(case.output.probe_every))]
    return diag, probes, callbacks


def _outflow(case, comm, particles):
    """The Outflow of a case with a side that is not periodic and `[domain] outflow =
    "remove"`, else None (collective). particles: this rank's slice of the initial scene."""
    from parsph.outflow import Outflow
    if case.domain.outflow != "remove" or all(case.domain.periodic):
        return None
    fluid = particles.kind == KIND_FLUID
    return Outflow(comm, case.domain.lower, case.domain.upper, case.domain.periodic, case.particles.spacing,
                   case.support_radius, particles.position[~fluid], allsum(comm, particles.mass[fluid]),
                   case.checks.max_outflow)


def _restore(sim, state, restart, comm):
    """Continue `sim` from a checkpoint's state, saying how exactly it will continue."""
    sim.restore(*state)
    if comm.rank == 0:
        print(f"restarted from {restart} at step {sim.step}, t = {sim.t:.6g}", flush=True)
        if not state[1].get("resumable", False) or not state[2]:
            print("note: this checkpoint was written " + ("on another number of ranks" if not state[2] else
                  "where the closure's next solve would have kept its AMG set-up (a run's last step, or "
                  "a checkpoint that waited its longest)")
                  + ": the continuation agrees with an uninterrupted run to the solver tolerance, not bitwise",
                  flush=True)


def _report(case, comm, sim, diag, probes, writer, progress):
    """The run's closing lines (the summary and where to look) and OUT/summary.json, the same
    numbers for programs (collective: the summary)."""
    summary = diag.finish(sim)
    if probes is not None:
        probes.finish()
    retries = sim.model.solver_retries
    if retries:
        summary += f"; {retries} closure solve(s) redone with a fresh AMG set-up"
    if comm.rank == 0:
        out = case.output.directory
        import json
        from parsph.io.runinfo import atomic_write_text
        record = {"case": case.name, **(progress.totals if progress is not None else {}), **diag.totals(),
                  "closure_retries": retries, "output_steps": len(writer.written)}
        atomic_write_text(os.path.join(out, "summary.json"), json.dumps(record, indent=1) + "\n")
        print(summary, flush=True)
        print(f"diagnostics: {os.path.abspath(diag.path)}" + (" and diagnostics.png" if diag.figure else ""), flush=True)
        if probes is not None:
            print(f"probes: {os.path.abspath(probes.path)}", flush=True)
        print(f"ParaView file: {os.path.abspath(writer.index.path)}  "
              f"({len(writer.written)} output steps, open it with File > Open)", flush=True)
        print(f"quick look: python -m parsph.plot {out} --field pressure --steps first,last "
              f"[--animate {os.path.join(out, 'plots', case.name + '.gif')}]", flush=True)
