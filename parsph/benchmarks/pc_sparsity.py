"""The sparser preconditioner: what dropping weak pairs from the closure's AMG operator
(-pressure_pc_drop) buys in memory and costs in Krylov iterations and time.

    python -m parsph.benchmarks.pc_sparsity [--steps 20] [--drops 0 0.001 0.003]
                                            [--csv docs/performance/pc_drop.csv]
                                            [--markdown docs/performance.md] [--replot]

The pairs preconditioner P is the graph Laplacian of the closure's Jacobian on the pair
stencil (one support); -pressure_pc_drop t keeps the pairs with w_ab >= t sqrt(D_a D_b)
(D the row sums; the dropped weights stay on the diagonal) and BoomerAMG builds its
hierarchy on that. The operator the Krylov solver inverts is unchanged, so the solution and
the volume error are the same to the solver's tolerance; what changes is P's size, hypre's
hierarchy and the iterations. Each drop on the 3D Taylor-Green vortex (46^3) and the 2D one
(316^2), one rank, one invocation.
"""
import argparse
import pathlib

from parsph.benchmarks.performance import case_text, flat, run
from parsph.benchmarks.report import publish, read_csv, table

ROOT = pathlib.Path(__file__).resolve().parents[2]
CASES = (("taylor_green_3d", 1.0 / 46, "3D"), ("taylor_green", 1.0 / 316, "2D"))


def measure(drops, steps):
    """One run per (case, drop): rows with rate, Newton / KSP per step, peak MB, phases."""
    rows = []
    for base, spacing, label in CASES:
        for drop in drops:
            res = run(case_text(base, spacing), steps=steps, args=["-pressure_pc_drop", repr(drop)])
            rows.append(flat(res, case=label, drop=drop))
            print(f"  {label} drop {drop}: {res.get('rate', res.get('error'))} particle-steps/s, "
                  f"{res.get('ksp', '')} KSP, {res.get('peak_mb', '')} MB", flush=True)
    return rows


def make_table(rows):
    """Drop, rate (ratio to no drop), KSP, closure and PCSetUp seconds, peak bytes/particle."""
    body = []
    for r in rows:
        if "rate" not in r:
            body.append([r["case"], r["drop"], "failed"] + [""] * 6)
            continue
        base = next((b for b in rows if b["case"] == r["case"] and float(b["drop"]) == 0.0 and "rate" in b), r)
        body.append([r["case"], f"{float(r['drop']):g}", f"{r['rate']:.3g}", f"{r['rate'] / base['rate']:.2f}",
                     f"{r['newton']:.2f}", f"{r['ksp']:.1f}", f"{r.get('phase_closure', 0):.3f}",
                     f"{r.get('phase_PCSetUp', 0):.3f}", f"{r['peak_mb'] * 2 ** 20 / r['N']:,.0f}"])
    return table(["case", "-pressure_pc_drop", "particle-steps/s", "rate / no drop", "Newton", "KSP",
                  "closure s", "PCSetUp s", "peak bytes/particle"], body)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--drops", type=float, nargs="+", default=[0.0, 0.001, 0.003])
    ap.add_argument("--csv", default=str(ROOT / "docs" / "performance" / "pc_drop.csv"))
    ap.add_argument("--markdown", default=None, help="write the table between the PC_DROP markers of this file")
    ap.add_argument("--replot", action="store_true", help="no runs: the table from --csv")
    args = ap.parse_args(argv)
    rows = read_csv(pathlib.Path(args.csv)) if args.replot else measure(args.drops, args.steps)
    publish(make_table(rows), None if args.replot else rows, None if args.replot else args.csv, args.markdown,
            "PC_DROP", "parsph.benchmarks.pc_sparsity", argv)


if __name__ == "__main__":
    main()
