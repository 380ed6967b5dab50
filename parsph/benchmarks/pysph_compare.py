"""parsph side by side with PySPH on PySPH's Taylor-Green example (Re = 100, U = 1, L = 1,
c = 10 U, periodic unit square, to t = 2): the same particle count, final time and error
measure, in one invocation on this machine, every run on one core, one after another.

    python -m parsph.benchmarks.pysph_compare --pysph /path/to/venv/bin/pysph [--nx 25 50 100]
           [--schemes edac,sisph] [--variants shipped,shipped_cfl05] [--csv FILE] [--png FILE]
           [--markdown FILE]

PySPH is not a dependency of parsph: install it in a separate environment
(`python3 -m venv pysph-env && pysph-env/bin/pip install pysph==1.0b2 matplotlib`). Its runs
are `pysph run taylor_green --nx NX --scheme S --tf 2` (its default time step: EDAC
0.25 h / (c + U), SISPH 0.25 h / U, h = dx; quintic spline); its time is its own "Run took"
(the time stepping, without the first-use compilation of its kernels) and its error the L1
its post-processing writes to results.npz: mean | |v| - |v_exact| | / mean |v_exact|, and
its pressure error p_l1 = mean |p - p_exact| / max |p_exact| (EDAC's p less its average).
parsph's runs are cases/taylor_green_re100.toml at spacing 1/NX through parsph.studies.study with
the knobs of parsph.benchmarks.convergence's CANDIDATES (`--variants`); its time is the time
loop's ("done: ... s wall", without the ~2 s start-up), its error the same formula
(parsph.studies.study.errors_of, speed_L1 and pressure_L1, p less its mean). The last output step of
each is what is compared.
"""
import argparse
import os
import pathlib
import re

import numpy as np


# PySPH's example divides by nu: its inviscid run is this Reynolds number (nu = 1e-12 U L)
INVISCID_RE = 1e12


def run_pysph(pysph, nx, scheme="edac", t_end=2.0, reynolds=100.0):
    """One PySPH run: a dict with code, scheme, N, dt, steps, wall_s, speed_L1 (reynolds: its
    U L / nu, inf: inviscid)."""
    from parsph.benchmarks.pysph_run import pysph_run
    args = ["--nx", nx, "--scheme", scheme, "--tf", t_end, "--pfreq", "100000"] + \
        (["--re", repr(min(float(reynolds), INVISCID_RE))] if reynolds != 100.0 else [])
    with pysph_run(pysph, "taylor_green", args, "pysph-tg-") as run:
        res = os.path.join(run.dir, "results.npz")
        row = {"code": "PySPH", "scheme": scheme.upper(), "resolution": nx}
        if not os.path.exists(res):
            return row | {"error": (run.proc.stdout + run.proc.stderr).strip().splitlines()[-1], "wall_s": run.wall}
        d = np.load(res)
        m = re.search(r"nfluid = (\d+), dt = ([0-9.e-]+)", run.proc.stdout)
        N, dt = int(m.group(1)), float(m.group(2))
        return row | {"N": N, "dt": dt, "steps": int(round(t_end / dt)), "t": float(d["t"][-1]),
                      "wall_s": run.wall_s(), "speed_L1": float(d["l1"][-1]),
                      "ke_ratio": float(d["ke"][-1] / d["ke_ex"][-1]), "pressure_L1": float(d["p_l1"][-1])}


def run_parsph(nx, variant, t_end=2.0, reynolds=100.0):
    """One parsph run of cases/taylor_green_re100.toml at spacing 1/nx with the knobs of
    `variant` (parsph.benchmarks.convergence.CANDIDATES) and nu = 1/reynolds (inf: 0)."""
    import tomllib
    from parsph.benchmarks.convergence import knobs_of
    from parsph.case import find_case
    from parsph.studies.study import run_point
    base = tomllib.loads(pathlib.Path(find_case("taylor_green_re100")).read_text())
    knobs = knobs_of(variant, nx) | ({"viscosity": 1.0 / reynolds} if reynolds != 100.0 else {})
    r = run_point(base, "taylor_green_re100", knobs, 1, t_end, None)
    row = {"code": "parsph", "scheme": variant, "resolution": nx}
    if r.get("status"):
        return row | {"error": r.get("failure", "?"), "wall_s": r["wall_s"]}
    return row | {"N": r["N"], "dt": t_end / r["steps"], "steps": r["steps"], "t": r["t"], "wall_s": r["loop_s"],
                  "speed_L1": r["speed_L1"], "ke_ratio": r["ke_ratio"], "pressure_L2": r["pressure_L2"],
                  "ke_ratio_max": r.get("ke_ratio_max", float("nan")), "ke_ratio_min": r.get("ke_ratio_min", float("nan")),
                  "pressure_L1": r.get("pressure_L1", float("nan"))}


def markdown(rows):
    from parsph.reporting import table
    return table(["code", "scheme", "n", "N", "dt [s]", "steps", "wall [s]", "L1 |v| error", "E_k/E_k,exact",
                  "pressure L1 (PySPH's)"],
                 [[r["code"], r["scheme"], f"{r['resolution']}²", r.get("N", ""),
                   f"{r['dt']:.3g}" if "dt" in r else "", r.get("steps", ""), f"{r['wall_s']:.1f}",
                   f"{r['speed_L1']:.4f}" if "speed_L1" in r else r.get("error", "")[:80],
                   f"{r['ke_ratio']:.3f}" if "ke_ratio" in r else "",
                   f"{r['pressure_L1']:.3f}" if isinstance(r.get("pressure_L1"), float) and r["pressure_L1"] == r["pressure_L1"]
                   else "–"] for r in rows])


def figure(rows, png):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for key in sorted({(r["code"], r["scheme"]) for r in rows}):
        sel = sorted((r for r in rows if (r["code"], r["scheme"]) == key and "speed_L1" in r),
                     key=lambda r: r["resolution"])
        if not sel:
            continue
        style = "k^-" if key[0] == "PySPH" and key[1] == "EDAC" else ("ks--" if key[0] == "PySPH" else "o-")
        lab = f"{key[0]} {key[1]}"
        ax[0].plot([r["resolution"] for r in sel], [r["speed_L1"] for r in sel], style, label=lab)
        ax[1].plot([r["wall_s"] for r in sel], [r["speed_L1"] for r in sel], style, label=lab)
        for r in sel:
            ax[1].annotate(f"{r['resolution']}²", (r["wall_s"], r["speed_L1"]), fontsize=6)
    ax[0].set_xscale("log")
    ax[0].set_xlabel("particles per side")
    ax[1].set_xscale("log")
    ax[1].set_xlabel("wall time of the time loop, one core [s]")
    for a in ax:
        a.set_yscale("log")
        a.set_ylabel("L1 of |v| at t = 2 (PySPH's measure)")
        a.legend(fontsize=7)
    fig.suptitle("Taylor-Green, Re = 100, to t = 2: parsph and PySPH 1.0b2 in one session", fontsize=10)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pysph", default=None, help="the pysph command of a PySPH install (skip PySPH without)")
    ap.add_argument("--nx", type=int, nargs="+", default=[25, 50, 100])
    ap.add_argument("--schemes", default="edac,sisph")
    ap.add_argument("--t-end", type=float, default=2.0)
    ap.add_argument("--variants", default="fast,disorder",
                    help="parsph runs: names of parsph.benchmarks.convergence.CANDIDATES")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--png", default=None)
    ap.add_argument("--markdown", default=None, help="write the table between the PYSPH markers of this file")
    ap.add_argument("--replot", default=None, metavar="CSV", help="no runs: table and figure from an earlier --csv")
    args = ap.parse_args(argv)
    rows = []
    if args.replot:
        from parsph.reporting import read_csv
        rows = read_csv(args.replot, floats=("dt", "wall_s", "speed_L1", "ke_ratio", "pressure_L1"))
    for nx in [] if args.replot else args.nx:
        if args.pysph:
            for scheme in args.schemes.split(","):
                rows.append(run_pysph(args.pysph, nx, scheme, args.t_end))
                print(rows[-1], flush=True)
        for variant in args.variants.split(","):
            rows.append(run_parsph(nx, variant, args.t_end))
            print(rows[-1], flush=True)
    from parsph.reporting import publish
    publish(markdown(rows), rows, args.csv, args.markdown, "PYSPH", "parsph.benchmarks.pysph_compare", argv)
    if args.png:
        figure(rows, args.png)
    return rows


if __name__ == "__main__":
    main()
