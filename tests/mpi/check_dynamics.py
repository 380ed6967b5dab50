"""Run the C0 dynamics on a lattice and save the final state gathered by id.

Usage: mpirun -n N python check_dynamics.py OUT.npz [--n 16] [--steps 50] [--dt 1e-3]
       [--c 10] [--field taylor_green|zero] [--disorder 0] [--integrator leapfrog|midpoint]
       [--shifting A] [--damping BETA]
"""
import argparse
import pathlib
import sys
import tempfile

import petsc4py

ap = argparse.ArgumentParser()
ap.add_argument("out")
ap.add_argument("--n", type=int, default=16)
ap.add_argument("--steps", type=int, default=50)
ap.add_argument("--dt", type=float, default=1e-3)
ap.add_argument("--c", type=float, default=10.0)
ap.add_argument("--field", default="taylor_green")
ap.add_argument("--disorder", type=float, default=0.0)
ap.add_argument("--integrator", default="leapfrog")
ap.add_argument("--shifting", type=float, default=0.0)
ap.add_argument("--damping", type=float, default=0.0)
args, petsc_args = ap.parse_known_args()
petsc4py.init([sys.argv[0]] + petsc_args)

import numpy as np  # noqa: E402
from mpi4py import MPI  # noqa: E402

from parsph.callbacks import Callback  # noqa: E402
from parsph.case.loader import load_case  # noqa: E402
from parsph.diagnostics import Diagnostics  # noqa: E402
from parsph.models import make_model  # noqa: E402
from parsph.parallel import Distributor  # noqa: E402
from parsph.scene import count_particles, generate_particles  # noqa: E402
from parsph.simulation import Simulation  # noqa: E402
from parsph.timestep import FixedStep  # noqa: E402

CASE = """
[case]
dimension = 2
[domain]
lower = [-0.5, -0.5]
upper = [0.5, 0.5]
periodic = [true, true]
[particles]
spacing = {dx}
[[fluid]]
lower = [-0.5, -0.5]
upper = [0.5, 0.5]
velocity = "{field}"
disorder = {disorder}
[physics]
c = {c}
hyperviscosity = 0.0
[time]
dt = {dt}
t_end = 1.0
integrator = "{integrator}"
[shifting]
coefficient = {shifting}
[closure]
damping = {damping}
"""


def main():
    comm = MPI.COMM_WORLD
    d = pathlib.Path(tempfile.mkdtemp())
    (d / "case.toml").write_text(CASE.format(dx=1.0 / args.n, field=args.field, disorder=args.disorder,
                                             c=args.c, dt=args.dt, integrator=args.integrator,
                                             shifting=args.shifting, damping=args.damping))
    case = load_case(d / "case.toml")
    dist = Distributor(comm, case.domain.lower, case.domain.upper, case.domain.periodic)
    p = generate_particles(case, comm)
    dist.partition(p.position)
    model = make_model(case, comm)
    diag = Diagnostics(comm, d, figure=False)
    first = {}

    def record_owners(sim):
        first["ids"] = set(sim.particles.id[:sim.particles.n_owned].tolist())

    sim = Simulation(comm, dist, p, model, FixedStep(case.time.dt), count_particles(case), n_steps=args.steps,
                     integrator=case.time.integrator,
                     callbacks=[diag, Callback(diag.start, stage="start"), Callback(record_owners, stage="start")])
    sim.run()
    q = sim.particles
    n = q.n_owned
    local = {"id": q.id[:n], "x": q.position[:n], "v": q.velocity[:n], "p": q.pressure[:n], "a": q.acceleration[:n]}
    g = {k: comm.gather(v, root=0) for k, v in local.items()}
    # ranks whose owned set changed during the run: particles migrated
    changed = comm.allreduce(int(set(q.id[:n].tolist()) != first["ids"]))
    rows = diag.rows
    if comm.rank == 0:
        data = {k: np.concatenate(v) for k, v in g.items()}
        o = np.argsort(data["id"])
        data = {k: v[o] for k, v in data.items()}
        for key in ("t", "kinetic", "potential", "total", "px", "py", "newton", "ksp"):
            data["h_" + key] = np.array([r[key] for r in rows], dtype=float)
        data["ranks_with_changed_ownership"] = changed
        data["inner_iterations"] = sim.inner_iterations
        np.savez(args.out, **data)
        print(f"OK ranks={comm.size} steps={args.steps} dE={np.abs(data['h_total'] - data['h_total'][0]).max():.3e}"
              f" changed={changed}")


if __name__ == "__main__":
    from parsph.parallel.failure import run_collectively
    sys.exit(run_collectively(MPI.COMM_WORLD, main))   # any failure aborts every rank
