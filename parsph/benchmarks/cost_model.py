"""What a large 3D run needs: ranks, nodes and time per step, projected from this machine's
measurements (no runs; a table from the CSVs of docs/performance/).

    python -m parsph.benchmarks.cost_model [--out docs/performance] [--node-gib 24 --node-cores 2]
                                           [--markdown docs/performance.md]

The model, with its assumptions (each a measured input, named by its CSV):
- memory per rank = F + n b_d for n owned particles: F the fixed part (Python, PETSc, numba)
  and b_d the bytes per particle in d dimensions, fitted to memory.csv's peaks (2D: its two
  sizes give F and b_2; 3D: b_3 from its one size with the same F). Ghost rows add their
  particle arrays only (pairs are stored per owned particle): ghost/owned from
  decomposition.csv (3D, at the nearest particles per rank) times memory.csv's
  particle-row bytes;
- a node holds ranks = its cores, each at most `fill` of the node's memory / cores;
- time per step = N / (ranks x r_3 x e), r_3 the one-rank 3D particle-steps/s of
  throughput.csv and e the measured 2-rank strong-scaling efficiency of scaling.csv (the
  only one measured; larger runs also pay the halo's surface, which decomposition.csv's
  ghost/owned bounds, and AMG's iteration growth, which is not measured beyond 2 ranks).
"""
import argparse
import math
import pathlib

from parsph.reporting import read_csv, table, write_generated

ROOT = pathlib.Path(__file__).resolve().parents[2]


def fit(out):
    """The model's inputs from the CSVs in `out`: dict F (bytes), b2, b3 (bytes/particle),
    row (bytes per particle row), r3 (particle-steps/s, one rank), e (2-rank efficiency),
    ghosts [(particles per rank, ghost/owned)] in 3D."""
    mem = [r for r in read_csv(out / "memory.csv") if "error" not in r]
    peak = {}
    for r in mem:
        peak[(r["case"], int(r["N"]))] = r["peak_MB"] * 1048576.0
    two = sorted((N, b) for (c, N), b in peak.items() if not c.endswith("3d"))
    (n1, p1), (n2, p2) = two[0], two[-1]
    b2 = (p2 - p1) / (n2 - n1)
    F = p1 - b2 * n1
    n3, p3 = next((N, b) for (c, N), b in peak.items() if c.endswith("3d"))
    b3 = (p3 - F) / n3
    rows3 = [r for r in mem if r["case"].endswith("3d") and r["structure"].startswith("particles")]
    row = rows3[0]["bytes_per_particle"] if rows3 else 200.0
    tp = [r for r in read_csv(out / "throughput.csv") if r.get("tree", "current") == "current" and "rate" in r]
    r3 = next(r["rate"] for r in tp if r["case"].endswith("3d"))
    sc = read_csv(out / "scaling.csv")
    one = next(q for q in sc if q.get("kind") == "strong" and q.get("ranks") == 1)
    two_r = next(q for q in sc if q.get("kind") == "strong" and q.get("ranks") == 2)
    e = two_r["rate"] / 2 / one["rate"]
    ghosts = sorted((r["owned_mean"], r["ghost_owned_max"]) for r in read_csv(out / "decomposition.csv")
                    if int(r["dim"]) == 3)
    # b_d = per_row + per_pair x pairs per particle (support 3 dx: pi 3^2 in 2D, 4/3 pi 3^3 in 3D)
    p2, p3 = math.pi * 9.0, 4.0 / 3.0 * math.pi * 27.0
    per_pair = (b3 - b2) / (p3 - p2)
    return {"F": F, "b2": b2, "b3": b3, "row": row, "r3": r3, "e": e, "ghosts": ghosts,
            "per_pair": per_pair, "per_row": b2 - per_pair * p2}


def ghost_ratio(ghosts, per_rank):
    """ghost/owned at the measured particles per rank nearest `per_rank` (3D)."""
    return min(ghosts, key=lambda g: abs(math.log(g[0] / per_rank)))[1] if ghosts else 0.5


def plan(m, N, node_bytes, cores, fill=0.8):
    """(ranks, nodes, bytes per rank, seconds per step) for N 3D particles."""
    budget = fill * node_bytes / cores
    if budget <= m["F"]:
        raise SystemExit(f"a rank's share of a node ({budget / 2 ** 20:.0f} MiB) is below the fixed "
                         f"{m['F'] / 2 ** 20:.0f} MiB a rank needs: fewer cores per node, or more memory")
    ranks = cores
    while True:
        n = N / ranks
        need = m["F"] + n * (m["b3"] + ghost_ratio(m["ghosts"], n) * m["row"])
        if need <= budget:
            break
        ranks += cores
    return ranks, ranks // cores, need, N / (ranks * m["r3"] * m["e"])


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m parsph.benchmarks.cost_model", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "performance"))
    ap.add_argument("--node-gib", type=float, default=24.0)
    ap.add_argument("--node-cores", type=int, default=2)
    ap.add_argument("--markdown", default=None)
    args = ap.parse_args(argv)
    m = fit(pathlib.Path(args.out))
    rows = []
    for N in (1e6, 1e7, 1e8):
        ranks, nodes, need, step = plan(m, N, args.node_gib * 2 ** 30, args.node_cores)
        rows.append([f"{N:.0e}", ranks, nodes, f"{need / 2 ** 30:.1f}", f"{step:.3g}",
                     f"{step * nodes * args.node_cores / 3600:.3g}"])
    text = (f"Inputs fitted: fixed {m['F'] / 2 ** 20:.0f} MiB per rank, {m['b2']:,.0f} bytes per particle in 2D, "
            f"{m['b3']:,.0f} in 3D (+ {m['row']:.0f} per ghost row), {m['r3']:.3g} 3D particle-steps/s on one rank, "
            f"2-rank efficiency {m['e']:.2f}; as a rule for any support: {m['per_row']:,.0f} bytes per "
            f"particle + {m['per_pair']:,.0f} per pair within the support (parsph/preflight.py's fit check); nodes of {args.node_gib:g} GiB and {args.node_cores} cores, 80 % of "
            "the memory used.\n\n" +
            table(["3D particles", "ranks", "nodes", "GiB per rank", "s per step", "core-hours per 1,000 steps"],
                  [r[:5] + [f"{float(r[4]) * int(r[1]) * 1000 / 3600:.3g}"] for r in rows]))
    print(text)
    if args.markdown:
        import sys
        write_generated(args.markdown, "COST_MODEL", text, "python -m parsph.benchmarks.cost_model " +
                        " ".join(argv if argv is not None else sys.argv[1:]))


if __name__ == "__main__":
    main()
