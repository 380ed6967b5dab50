"""The hydrostatic tank beside PySPH's `hydrostatic_tank` example, at its resolution, in one
invocation, one core each, one after another (issue 36, item 8).

    python -m parsph.benchmarks.hydrostatic_pysph --pysph PATH/bin/pysph [--bc-types 1 2 3]
           [--csv FILE] [--markdown FILE] [--replot CSV]

PySPH's example is fixed: a column H = 0.9 m deep in a tank 2 m wide, dx = 0.02 m (45 particles
deep), gravity 1 m/s² switched on over its first second, WCSPH to t = 2 s, with three wall
treatments (--bc-type 1, 2, 3). parsph runs cases/hydrostatic.toml (H = 1 m, its own tank and
gravity, at rest from the start) at the same depth resolution, H/45, walls three spacings thick,
to the same T = t sqrt(g / H). Both are measured alike: the relative RMS error of the fluid's
pressure against rho0 g (H - y) below 0.7 H (the bulk; parsph.benchmarks.hydrostatic.bulk_error)
and the largest |v| at the end. Where PySPH stops, its exit status is the row.
"""
import argparse
import textwrap
import time

import numpy as np

PYSPH_H, PYSPH_G, PYSPH_DX, PYSPH_TF = 0.9, 1.0, 0.02, 2.0
T_END = PYSPH_TF * np.sqrt(PYSPH_G / PYSPH_H)        # T = t sqrt(g / H) of PySPH's end
FLOATS = ("T", "bulk_error", "v_max", "wall_s")

# its last output file, measured as parsph's (pysph.solver.utils.load: the fluid's arrays)
_PYSPH_BULK = textwrap.dedent("""
    import glob, sys, numpy as np
    from pysph.solver.utils import load, get_files
    f = get_files(sys.argv[1])[-1]
    d = load(f)
    fl = d["arrays"]["fluid"]
    y, p = fl.get("y"), fl.get("p")
    v = np.sqrt(fl.get("u") ** 2 + fl.get("v") ** 2)
    H, g, rho0 = %r, %r, 1000.0
    exact = rho0 * g * (H - y)
    bulk = y < 0.7 * H
    err = np.sqrt(((p - exact)[bulk] ** 2).mean()) / exact[bulk].mean()
    print("RESULT", d["solver_data"]["t"], err, v.max(), len(y))
""" % (PYSPH_H, PYSPH_G))


def run_parsph():
    """cases/hydrostatic.toml at H/45, three wall layers, to T_END: a row."""
    from parsph.benchmarks.hydrostatic import run
    H, g = 1.0, 9.81
    t0 = time.perf_counter()
    rows = run("initial", T_END / np.sqrt(g / H), every=10 ** 7, spacing=H / 45, wall_layers=3)
    wall = time.perf_counter() - t0
    last = rows[-1]
    if "error" in last:
        return {"code": "parsph", "scheme": "C0, volume walls", "error": last["error"], "wall_s": wall}
    return {"code": "parsph", "scheme": "C0, volume walls", "deep": 45, "T": last["t"] * np.sqrt(g / H),
            "bulk_error": last["bulk_error"], "v_max": last["v_max"] / np.sqrt(g * H), "wall_s": wall}


def run_pysph(pysph, bc_type):
    """PySPH's hydrostatic_tank with --bc-type bc_type: a row (its exit status if it stops)."""
    from parsph.benchmarks.pysph_run import pysph_run
    row = {"code": "PySPH", "scheme": f"WCSPH, --bc-type {bc_type}"}
    with pysph_run(pysph, "hydrostatic_tank", ["--bc-type", bc_type, "--pfreq", "1000000"], "pysph-hydrostatic-") as run:
        wall = run.wall
        post = run.post(_PYSPH_BULK, run.dir)
        out = [ln.split() for ln in post.stdout.splitlines() if ln.startswith("RESULT")]
        if run.failed() or not out:
            return row | {"error": run.error()[:128], "wall_s": wall}
        t, err, vmax, n = (float(v) for v in out[0][1:])
        if t < PYSPH_TF * (1 - 1e-6):
            return row | {"error": f"exit {run.proc.returncode}: stopped at t = {t:g} s", "wall_s": wall}
        return row | {"deep": 45, "T": t * np.sqrt(PYSPH_G / PYSPH_H), "bulk_error": err,
                      "v_max": vmax / np.sqrt(PYSPH_G * PYSPH_H), "wall_s": wall}


def markdown(rows):
    from parsph.reporting import table
    return table(["code", "scheme", "particles deep", "T = t √(g/H)", "bulk pressure error", "max \\|v\\| / √(gH)",
                  "wall [s]"],
                 [[r["code"], r["scheme"], r.get("deep", ""), f"{float(r['T']):.3f}" if r.get("T") not in (None, "") else "",
                   r.get("error") or f"{100 * float(r['bulk_error']):.2f} %",
                   f"{float(r['v_max']):.2e}" if r.get("v_max") not in (None, "") else "",
                   f"{float(r['wall_s']):.0f}"] for r in rows])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pysph", default=None, help="PySPH's `pysph` command")
    ap.add_argument("--bc-types", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--csv", default=None)
    ap.add_argument("--markdown", default=None, help="write the table between the HYDROSTATIC_PYSPH markers of this file")
    ap.add_argument("--replot", default=None, metavar="CSV")
    args = ap.parse_args(argv)
    from parsph.reporting import needs_csv, publish, read_csv
    if args.replot:
        rows, csv_path = read_csv(args.replot, floats=FLOATS), None
    else:
        needs_csv(ap, args)
        if not args.pysph:
            ap.error("--pysph PATH: PySPH's command (python3 -m venv pysph-env && pysph-env/bin/pip install pysph==1.0b2)")
        rows = [run_parsph()] + [run_pysph(args.pysph, b) for b in args.bc_types]
        csv_path = args.csv
    publish(markdown(rows), rows, csv_path, args.markdown, "HYDROSTATIC_PYSPH", "parsph.benchmarks.hydrostatic_pysph",
            argv, render=f"--replot {args.replot or args.csv}" + (f" --markdown {args.markdown}" if args.markdown else ""))
    return rows


if __name__ == "__main__":
    main()
