"""The closure's own knobs at 10^5 particles, 3D and 2D, one invocation: what each buys in
memory and costs in iterations and time (none changes what Newton converges to).

    python -m parsph.benchmarks.closure_knobs [--steps 20] [--csv docs/performance/closure_knobs.csv]
                                              [--markdown docs/performance.md] [--replot]

- -pressure_warm_start extrapolate (default) / last: Newton starts from the last two
  solutions extrapolated in time, or from the last one (parsph.models.warm_start);
- -pressure_pc_drop t: the pairs preconditioner keeps the pairs with w_ab >= t sqrt(D_a D_b)
  (D the row sums; the dropped weights stay on the diagonal) and BoomerAMG builds its
  hierarchy on that: P and the hierarchy shrink, the Krylov iterations grow;
- -pressure_pc_newton_rebuild 1: P and its AMG set-up rebuilt at every Newton iteration of
  a fresh solve, instead of the warm start's serving the whole solve;
- -pressure_pc_type jacobi: no AMG at all (more CG iterations, each a matrix-free product).
The 3D Taylor-Green vortex (46^3) and the 2D one (316^2), one rank.
"""
import argparse
import pathlib

from parsph.benchmarks.runner import case_text, flat, run
from parsph.reporting import publish, read_csv, table

ROOT = pathlib.Path(__file__).resolve().parents[2]
CASES = (("taylor_green_3d", 1.0 / 46, "3D"), ("taylor_green", 1.0 / 316, "2D"))
VARIANTS = (("defaults", []),
            ("-pressure_warm_start last", ["-pressure_warm_start", "last"]),
            ("-pressure_pc_drop 0.001", ["-pressure_pc_drop", "0.001"]),
            ("-pressure_pc_drop 0.003", ["-pressure_pc_drop", "0.003"]),
            ("-pressure_pc_newton_rebuild 1", ["-pressure_pc_newton_rebuild", "1"]),
            ("-pressure_pc_type jacobi", ["-pressure_pc_type", "jacobi"]))


def measure(steps):
    """One run per (case, variant): rows with rate, Newton / KSP per step, peak MB, phases."""
    rows = []
    for base, spacing, label in CASES:
        for name, args in VARIANTS:
            res = run(case_text(base, spacing), steps=steps, args=args)
            rows.append(flat(res, case=label, variant=name))
            print(f"  {label} {name}: {res.get('rate', res.get('error'))} particle-steps/s, "
                  f"{res.get('newton', '')} Newton, {res.get('ksp', '')} KSP, {res.get('peak_mb', '')} MB", flush=True)
    return rows


def make_table(rows):
    """Variant, rate (ratio to the defaults), Newton, KSP, closure and PCSetUp seconds per
    evaluation, peak bytes/particle."""
    body = []
    for r in rows:
        if "rate" not in r:
            body.append([r["case"], r["variant"], "failed"] + [""] * 6)
            continue
        base = next((b for b in rows if b["case"] == r["case"] and b["variant"] == "defaults" and "rate" in b), r)
        body.append([r["case"], r["variant"], f"{r['rate']:.3g}", f"{r['rate'] / base['rate']:.2f}",
                     f"{r['newton']:.2f}", f"{r['ksp']:.1f}", f"{r.get('phase_closure', 0):.3f}",
                     f"{r.get('phase_PCSetUp', 0):.3f}", f"{r['peak_mb'] * 2 ** 20 / r['N']:,.0f}"])
    return table(["case", "variant", "particle-steps/s", "rate / defaults", "Newton", "KSP",
                  "closure s", "PCSetUp s", "peak bytes/particle"], body)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--csv", default=str(ROOT / "docs" / "performance" / "closure_knobs.csv"))
    ap.add_argument("--markdown", default=None, help="write the table between the CLOSURE_KNOBS markers of this file")
    ap.add_argument("--replot", action="store_true", help="no runs: the table from --csv")
    args = ap.parse_args(argv)
    rows = read_csv(pathlib.Path(args.csv)) if args.replot else measure(args.steps)
    publish(make_table(rows), None if args.replot else rows, None if args.replot else args.csv, args.markdown,
            "CLOSURE_KNOBS", "parsph.benchmarks.closure_knobs", argv,
            render=f"--replot --csv {_rel(args.csv)} --markdown {args.markdown}")


def _rel(path):
    p = pathlib.Path(path).resolve()
    return str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else str(path)


if __name__ == "__main__":
    main()
