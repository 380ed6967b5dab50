"""Assemble a run from a validated case: scene, decomposition, model, writers, simulation."""
import os
import sys

from parsph.diagnostics import Diagnostics
from parsph.io import ParticleWriter, write_run_info
from parsph.models import make_model
from parsph.parallel import Distributor
from parsph.scene import count_particles, generate_particles
from parsph.simulation import CFLStep, FixedStep, Progress, Simulation


def petsc_options():
    """The PETSc options database as a dict (values as strings, None for flags)."""
    from petsc4py import PETSc
    return PETSc.Options().getAll()


def run_case(case, comm, n_steps=None, verbose=False, petsc_args=()):
    """Run `case` to its t_end (or for n_steps) on `comm`, writing into case.output_directory.
    Returns the Simulation."""
    out = case.output_directory
    dist = Distributor(comm, case.lower, case.upper, case.periodic)
    particles = generate_particles(case, comm)
    dist.partition(particles.position)
    n_global = count_particles(case)
    model = make_model(case, comm)
    writer = ParticleWriter(out, case.name, comm, dist, n_global,
                            extra=("surface",) if case.free_surface else ())
    if comm.rank == 0:
        write_run_info(os.path.join(out, "run.json"), case, comm.size, petsc_options(),
                       extra={"model": model.name, "n_particles": n_global, "n_steps": n_steps,
                              "petsc_command_line": list(petsc_args)})
    progress = Progress(comm, case.progress_every, verbose=verbose, out=sys.stdout)
    timestep = FixedStep(case.dt) if case.dt else CFLStep(case.spacing, case.c, case.cfl, case.cfl_force)
    diag = Diagnostics(comm, out)
    sim = Simulation(comm, dist, particles, model, timestep, n_global, t_end=case.t_end, n_steps=n_steps,
                     integrator=case.integrator, writers=[writer], output_every=case.output_every,
                     callbacks=[diag], progress=progress, on_start=[diag.start])
    sim.run()
    if hasattr(model, "close"):
        model.close()          # collective: every rank frees its PETSc objects here
    summary = diag.finish(sim)
    if comm.rank == 0:
        print(summary, flush=True)
        print(f"diagnostics: {os.path.abspath(diag.path)} and diagnostics.png", flush=True)
        print(f"ParaView file: {os.path.abspath(writer.index.path)}  "
              f"({len(writer.written)} output steps, open it with File > Open)", flush=True)
    return sim
