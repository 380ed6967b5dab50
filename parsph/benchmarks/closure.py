"""Cost of the pressure closure's solver choices, on a disordered periodic lattice.

    mpirun -n 2 python -m parsph.benchmarks.closure --n 256 [--dim 2] [--disorder 0.2] [--repeat 2]
           [--csv FILE (rows appended)]
    python -m parsph.benchmarks.closure --replot CSV [--markdown FILE]

For each variant (Jacobian mode, preconditioning matrix, AMG settings) it solves the
closure from p = 0 and prints Newton and KSP iterations and the wall time of the solve
(best of --repeat), with the set-up of the matrices included. Variants are PETSc options
on top of the closure's defaults; each run starts from a clean options database. Rows are
appended to --csv, so runs on 1 and 2 ranks and in 2D and 3D make one CSV, and --replot
draws the table (CLOSURE markers of --markdown) with a column pair per (dim, ranks).
"""
import argparse
import os
import sys
import tempfile
import pathlib
import time

VARIANTS = [
    ("matrix-free, pairs PC (default: BoomerAMG, ext+i, agg_nl 1; Falgout coarsening in 2D, HMIS in 3D)", []),
    ("matrix-free, pairs PC, HMIS coarsening in 2D too", ["-pressure_pc_hypre_boomeramg_coarsen_type", "HMIS"]),
    ("assembled, full PC", ["-pressure_jacobian", "assembled"]),
    ("assembled, pairs PC", ["-pressure_jacobian", "assembled", "-pressure_pc_matrix", "pairs"]),
    ("matrix-free, full PC", ["-pressure_jacobian", "matrix_free", "-pressure_pc_matrix", "full"]),
    ("FD operator (snes_mf_operator), full PC", ["-pressure_jacobian", "assembled", "-pressure_snes_mf_operator"]),
    ("FD operator, pairs PC", ["-pressure_jacobian", "assembled", "-pressure_pc_matrix", "pairs",
                               "-pressure_snes_mf_operator"]),
    ("matrix-free, pairs PC, BoomerAMG Falgout + classical, no aggressive",
     ["-pressure_pc_hypre_boomeramg_coarsen_type", "Falgout", "-pressure_pc_hypre_boomeramg_interp_type", "classical",
      "-pressure_pc_hypre_boomeramg_agg_nl", "0"]),
    ("matrix-free, pairs PC, GAMG", ["-pressure_pc_type", "gamg"]),
    ("matrix-free, pairs PC, Jacobi", ["-pressure_pc_type", "jacobi"]),
]


def markdown(rows):
    """One row per variant, KSP iterations and seconds per (dim, N, ranks) configuration."""
    from parsph.reporting import table
    configs = []
    for r in rows:
        c = (int(r["dim"]), int(r["N"]), int(r["ranks"]))
        if c not in configs:
            configs.append(c)
    header = ["variant"] + [h for d, N, P in configs for h in (f"{d}D N = {N:,}, {P} rank(s): KSP", "[s]")]
    body = []
    for name, _ in VARIANTS:
        line = [name]
        for c in configs:
            r = next((r for r in rows if r["variant"] == name and (int(r["dim"]), int(r["N"]), int(r["ranks"])) == c), None)
            if r is None:
                line += ["", ""]
            elif r.get("error"):
                line += ["fails", str(r["error"])[:40]]
            else:
                line += [str(int(r["ksp"])), f"{float(r['seconds']):.2f}"]
        body.append(line)
    pairs = ", ".join(f"{d}D {float(next(r['pairs_per_particle'] for r in rows if int(r['dim']) == d)):.1f}"
                      for d in sorted({c[0] for c in configs}))
    return table(header, body) + f"\n\nPairs per particle: {pairs}."


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=128, help="particles per side (N = n^d)")
    ap.add_argument("--dim", type=int, default=2)
    ap.add_argument("--disorder", type=float, default=0.2)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--csv", default=None, help="append the rows to this CSV")
    ap.add_argument("--replot", default=None, metavar="CSV", help="no runs: the table of an earlier --csv")
    ap.add_argument("--markdown", default=None, help="with --replot: write the table between the CLOSURE markers")
    args = ap.parse_args(argv)
    if args.replot:
        from parsph.reporting import publish, read_csv
        rows = read_csv(args.replot)
        publish(markdown(rows), rows, None, args.markdown, "CLOSURE", "parsph.benchmarks.closure", argv)
        return rows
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
    V0 = target_volumes(comm, s.p.mass[:s.n], s.p.density[:s.n], case.physics.rho0)
    N = comm.allreduce(s.n)
    n_pairs = comm.allreduce(len(s.pairs))
    if comm.rank == 0:
        print(f"closure benchmark: N = {N} particles ({args.dim}D, disorder {args.disorder} dx, "
              f"{case.kernel.name}, support {case.kernel.support} dx), {comm.size} rank(s), pairs/particle "
              f"{n_pairs / N:.1f}")
        print(f"{'variant':<42} {'Newton':>6} {'KSP':>5} {'solve [s]':>10} {'max dV/V':>10}")
    rows = []
    for name, opts in VARIANTS:
        # the variant's options go to its closure (parsph.solvers.options), not into the database
        given = {}
        for i, o in enumerate(opts):
            if o.startswith("-"):
                val = opts[i + 1] if i + 1 < len(opts) and not opts[i + 1].startswith("-") else None
                given[o[1:][len("pressure_"):]] = val
        best = np.inf
        for _ in range(args.repeat):
            cl = PressureClosure(comm, case.physics.c, case.physics.rho0, options=given, dim=case.dimension)
            comm.Barrier()
            t0 = time.perf_counter()
            try:
                cl.solve(s.pairs, s.pk, s.p.mass, s.p.density, s.halo, V0, np.zeros(s.p.n))
                ok = True
            except Exception as exc:   # a failing variant is a result, not a crash
                ok, err = False, str(exc).split(":")[-1].strip()[:60]
            best = min(best, comm.allreduce(time.perf_counter() - t0, op=MPI.MAX))
            cl.close()
        row = {"dim": args.dim, "N": N, "ranks": comm.size, "pairs_per_particle": n_pairs / N, "variant": name}
        if ok:
            d = cl.last
            row |= {"newton": d["newton_its"], "ksp": d["ksp_its"], "seconds": best,
                    "max_volume_error": d["max_volume_error"]}
        else:
            row["error"] = err
        rows.append(row)
        if comm.rank == 0:
            if ok:
                print(f"{name:<42} {d['newton_its']:>6} {d['ksp_its']:>5} {best:>10.3f} {d['max_volume_error']:>10.1e}")
            else:
                print(f"{name:<42} {'failed':>6} {err}")
    if args.csv and comm.rank == 0:
        from parsph.reporting import read_csv, write_csv
        old = read_csv(args.csv) if os.path.exists(args.csv) else []
        write_csv(args.csv, old + rows)
    return rows


if __name__ == "__main__":
    main()
