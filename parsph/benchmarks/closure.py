"""Cost of the pressure closure's solver choices, on a disordered periodic lattice.

    mpirun -n 2 python -m parsph.benchmarks.closure --n 128 [--disorder 0.2] [--repeat 3]

For each variant (Jacobian mode, preconditioning matrix, AMG settings) it solves the
closure from p = 0 and prints Newton and KSP iterations and the wall time of the solve
(best of --repeat), with the set-up of the matrices included. Variants are PETSc options;
each run starts from a clean options database.
"""
import argparse
import sys
import tempfile
import pathlib
import time

VARIANTS = [
    ("assembled, full PC", ["-pressure_jacobian", "assembled"]),
    ("assembled, pairs PC", ["-pressure_jacobian", "assembled", "-pressure_pc_matrix", "pairs"]),
    ("matrix-free, pairs PC (default)", ["-pressure_jacobian", "matrix_free"]),
    ("matrix-free, full PC", ["-pressure_jacobian", "matrix_free", "-pressure_pc_matrix", "full"]),
    ("FD operator (snes_mf_operator), full PC", ["-pressure_jacobian", "assembled", "-pressure_snes_mf_operator"]),
    ("FD operator, pairs PC", ["-pressure_jacobian", "assembled", "-pressure_pc_matrix", "pairs",
                               "-pressure_snes_mf_operator"]),
    ("assembled, full PC, HMIS + ext+i", ["-pressure_jacobian", "assembled",
                                          "-pressure_pc_hypre_boomeramg_coarsen_type", "HMIS",
                                          "-pressure_pc_hypre_boomeramg_interp_type", "ext+i"]),
    ("matrix-free, pairs PC, HMIS + ext+i", ["-pressure_pc_hypre_boomeramg_coarsen_type", "HMIS",
                                             "-pressure_pc_hypre_boomeramg_interp_type", "ext+i"]),
    ("matrix-free, pairs PC, GAMG", ["-pressure_pc_type", "gamg"]),
    ("matrix-free, pairs PC, Jacobi", ["-pressure_pc_type", "jacobi"]),
]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=128, help="particles per side (N = n^d)")
    ap.add_argument("--dim", type=int, default=2)
    ap.add_argument("--disorder", type=float, default=0.2)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args(argv)
    import petsc4py
    petsc4py.init([sys.argv[0]])
    import numpy as np
    from mpi4py import MPI
    from petsc4py import PETSc
    from parsph.models.c0 import target_volumes
    from parsph.solvers.pressure import PressureClosure
    from parsph.testing import Setup, lattice_case

    comm = MPI.COMM_WORLD
    case = lattice_case(pathlib.Path(tempfile.mkdtemp()), n=args.n, dim=args.dim, disorder=args.disorder,
                        support=3.0 if args.dim == 2 else 2.6)
    s = Setup(case, comm)
    V0 = target_volumes(comm, s.p.mass[:s.n], s.p.density[:s.n], case.rho0)
    N = comm.allreduce(s.n)
    n_pairs = comm.allreduce(len(s.pairs))
    if comm.rank == 0:
        print(f"closure benchmark: N = {N} particles ({args.dim}D, disorder {args.disorder} dx, "
              f"{case.kernel}, support {case.support} dx), {comm.size} rank(s), pairs/particle "
              f"{n_pairs / N:.1f}")
        print(f"{'variant':<42} {'Newton':>6} {'KSP':>5} {'solve [s]':>10} {'max dV/V':>10}")
    for name, opts in VARIANTS:
        db = PETSc.Options()
        for k in list(db.getAll()):
            db.delValue(k)
        for i, o in enumerate(opts):
            if o.startswith("-"):
                val = opts[i + 1] if i + 1 < len(opts) and not opts[i + 1].startswith("-") else None
                db.setValue(o[1:], val)
        best = np.inf
        for _ in range(args.repeat):
            cl = PressureClosure(comm, case.c, case.rho0)
            comm.Barrier()
            t0 = time.perf_counter()
            try:
                cl.solve(s.pairs, s.pk, s.p.mass, s.p.density, s.halo, V0, np.zeros(s.p.n))
                ok = True
            except Exception as exc:   # a failing variant is a result, not a crash
                ok, err = False, str(exc).split(":")[1][:40]
            best = min(best, comm.allreduce(time.perf_counter() - t0, op=MPI.MAX))
        if comm.rank == 0:
            if ok:
                d = cl.last
                print(f"{name:<42} {d['newton_its']:>6} {d['ksp_its']:>5} {best:>10.3f} {d['max_volume_error']:>10.1e}")
            else:
                print(f"{name:<42} {'failed':>6} {err}")


if __name__ == "__main__":
    main()
