"""Solve the closure on a disordered periodic lattice and save the results gathered by id.

Usage: mpirun -n N python check_closure.py OUT.npz [--n 24] [--dim 2] [--disorder 0.2]
       [--jacobian assembled|matrix_free] [PETSc options...]
"""
import argparse
import pathlib
import sys
import tempfile

import petsc4py

ap = argparse.ArgumentParser()
ap.add_argument("out")
ap.add_argument("--n", type=int, default=24)
ap.add_argument("--dim", type=int, default=2)
ap.add_argument("--disorder", type=float, default=0.2)
ap.add_argument("--jacobian", default="assembled")
args, petsc_args = ap.parse_known_args()
petsc4py.init([sys.argv[0]] + petsc_args)

import time  # noqa: E402

import numpy as np  # noqa: E402
from mpi4py import MPI  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from parsph.testing import Setup, lattice_case  # noqa: E402
from parsph.models.c0 import c0_fields, target_volumes  # noqa: E402
from parsph.solvers.pressure import PressureClosure  # noqa: E402


def main():
    comm = MPI.COMM_WORLD
    # every rank writes (and reads) its own copy of the case file
    case = lattice_case(pathlib.Path(tempfile.mkdtemp()), n=args.n, dim=args.dim, disorder=args.disorder,
                        support=3.0 if args.dim == 2 else 2.6)
    s = Setup(case, comm)
    n = s.n
    V0 = target_volumes(comm, s.p.mass[:n], s.p.density[:n], case.physics.rho0)
    cl = PressureClosure(comm, case.physics.c, case.physics.rho0, jacobian=args.jacobian, dim=args.dim)
    t0 = time.perf_counter()
    sol = cl.solve(s.pairs, s.pk, s.p.mass, s.p.density, s.halo, V0, np.zeros(s.p.n))
    p, V = sol.pressure, sol.volume
    t_solve = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
    pf = np.zeros(s.p.n)
    pf[:n] = p
    s.halo.update(pf)
    F = c0_fields(comm, s.pairs, s.pk, s.p.mass, s.p.density, pf, s.halo, case.physics.c)
    local = {"id": s.p.id[:n], "p": p, "rho": s.p.density[:n], "V": V, "V0": V0, "force": F["force"]}
    gathered = {k: comm.gather(v, root=0) for k, v in local.items()}
    if comm.rank == 0:
        data = {k: np.concatenate(v) for k, v in gathered.items()}
        order = np.argsort(data["id"])
        data = {k: v[order] for k, v in data.items()}
        data.update(newton=cl.last["newton_its"], ksp=cl.last["ksp_its"], history=np.array(cl.last["history"]),
                    max_volume_error=cl.last["max_volume_error"], ranks=comm.size, solve_seconds=t_solve,
                    pc_matrix=cl.pc_matrix, jacobian=cl.jacobian)
        np.savez(args.out, **data)
        print(f"OK N={len(order)} ranks={comm.size} newton={cl.last['newton_its']} ksp={cl.last['ksp_its']} "
              f"history={['%.2e' % h for h in cl.last['history']]} solve={t_solve:.2f}s")


if __name__ == "__main__":
    from parsph.parallel.failure import run_collectively
    sys.exit(run_collectively(MPI.COMM_WORLD, main))   # any failure aborts every rank
