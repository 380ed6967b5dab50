"""The 2D dam break refined: surge front and residual column height against Martin & Moyce
(1952) at successive spacings, parsph (cases/dam_break_2d.toml) beside PySPH's `dam_break_2d`
example at the same spacing relative to the column, in one invocation, one run after another.

    python -m parsph.benchmarks.dambreak_convergence [--n 20 40 80] [--case dam_break_3d] [--pysph PATH/bin/pysph]
           [--pysph-scheme wcsph,edac] [--no-parsph] [--csv FILE] [--series FILE] [--png FILE]
           [--markdown FILE] [--replot CSV SERIES [CSV SERIES ...]]

n is the number of particles across the column (a / dx; the shipped case is n = 20 with
a = 0.5 m; PySPH's example has a = 1 m, so its dx is 1 / n). Per run, to T = t sqrt(2g/a) = 3:
the front Z = z / a (largest fluid x plus half a spacing, as parsph.studies.dambreak) and the residual
column height H = eta / (2a) at the left wall (largest fluid y within 1.5 dx of the wall's face,
plus half a spacing), both measured from the column's edges at t = 0 (the wall's face and the
floor: PySPH's example starts its column a spacing away from both, and its own `x_max` would
carry that offset),
against tau = t sqrt(g/a); the RMS difference from Martin & Moyce's points (fronts also from
Koshizuka & Oka's) and, the convergence check, the RMS difference between the run and the same
code's previous (coarser) spacing on T = 0.5-3 (front) and tau = 0.56-2.1 (height). parsph's
walls are rescaled to 3 spacings thick at every n (the case's 0.075 m would be 12 layers at
n = 80). With --case dam_break_3d the same for the 3D extrusion (z periodic, the slice at least
7 spacings deep).
"""
import argparse
import json
import os
import pathlib

import numpy as np

from parsph.core.kinds import KIND_FLUID

G = 9.81
A = 0.5                        # parsph's column width (m)
T_END = 3.0                    # T = t sqrt(2 g / a)
GRID_T = np.linspace(0.5, 3.0, 51)
GRID_TAU = np.linspace(0.56, T_END / np.sqrt(2.0), 31)

PYSPH_POST = r"""
import glob, json, sys
import numpy as np
from pysph.solver.utils import iter_output
d, dx = sys.argv[1], float(sys.argv[2])
files = sorted(glob.glob(d + "/*_[0-9]*.npz") + glob.glob(d + "/*_[0-9]*.hdf5"),
               key=lambda f: int(f.rsplit("_", 1)[1].split(".")[0]))
out, x0, y0 = [], None, None
for sd, fl in iter_output(files, "fluid"):
    x, y = fl.get("x"), fl.get("y")
    if x0 is None:                # the wall's face and the floor: the column's edges at t = 0
        x0, y0 = x.min() - 0.5 * dx, y.min() - 0.5 * dx
    near = x <= x0 + 1.5 * dx
    out.append([sd["t"], float(x.max()) + 0.5 * dx - x0, float(y[near].max()) + 0.5 * dx - y0 if near.any() else 0.0,
                len(x)])
print(json.dumps(out))
"""


def martin_moyce_height():
    """(tau, H) of Martin & Moyce's residual column height, tau = t sqrt(g/a), H = eta / (2a)."""
    import csv
    from parsph.studies.dambreak import DATA
    rows = [r for r in csv.reader(open(os.path.join(DATA, "martin_moyce_1952.csv"))) if r and r[0] == "height"]
    return np.array([float(r[1]) for r in rows]), np.array([float(r[2]) for r in rows])


def history(directory):
    """(t (s), front x (m), column height at the left wall (m)) per output step of a parsph run."""
    import glob
    import h5py
    dx = json.load(open(os.path.join(directory, "run.json")))["case"]["spacing"]
    out = []
    for f in sorted(g for g in glob.glob(os.path.join(directory, "data", "*.h5")) if "topology" not in g):
        with h5py.File(f, "r") as h:
            fluid = h["kind"][:] == KIND_FLUID
            x = h["position"][:, :2][fluid]
            near = x[:, 0] <= 1.5 * dx
            out.append((float(h.attrs["time"]), float(x[:, 0].max()) + 0.5 * dx,
                        float(x[near, 1].max()) + 0.5 * dx if near.any() else 0.0))
    return np.array(out)


def scores(T, Z, tau, Hc):
    """RMS differences of a run's front (T, Z) and height (tau, Hc) from the data."""
    from parsph.studies.dambreak import reference
    res = {}
    for key, (Td, Zd) in zip(("front_rms_MM", "front_rms_KO"), reference().values()):
        sel = (Td >= T[0]) & (Td <= T[-1])
        res[key] = float(np.sqrt(np.mean((np.interp(Td[sel], T, Z) - Zd[sel]) ** 2)))
    td, hd = martin_moyce_height()
    sel = (td >= tau[0]) & (td <= tau[-1])
    res["height_rms_MM"] = float(np.sqrt(np.mean((np.interp(td[sel], tau, Hc) - hd[sel]) ** 2)))
    return res


def run_parsph(n, ranks=1, case="dam_break_2d"):
    """cases/dam_break_2d.toml (or dam_break_3d.toml) at a / n: (row, T, Z, tau, H)."""
    import tomllib
    from parsph.case import find_case
    from parsph.studies.knobs import apply_knobs
    dx = A / n
    doc, _ = apply_knobs(tomllib.loads(pathlib.Path(find_case(case)).read_text()), {"spacing": dx})
    t = 3.0 * dx                     # three wall layers, and the domain's margin as thick
    thick = {-0.075: -t, 2.575: 2.5 + t}
    three_d = doc["case"]["dimension"] == 3
    for block in [doc["domain"]] + doc["wall"] + doc["fluid"]:
        for k in ("lower", "upper"):
            block[k] = [thick.get(round(v, 6), v) if i < 2 else v for i, v in enumerate(block[k])]
            if three_d and k == "upper":
                # the periodic z slice at least 7 spacings deep (a period of twice the support
                # radius at least: docs/cases.md) and a whole number of them
                block[k][2] = max(block[k][2], 7 * dx)
    # outputs at a fixed interval of simulated time whatever the step (every 50th step at a/20
    # and CFL 0.25, the step these tables were first measured at)
    from parsph.studies.knobs import output_every
    doc["output"] = dict(doc.get("output", {}), every=output_every(doc, 12.5 * 20 / n), progress_every=10 ** 8)
    doc["time"]["t_end"] = T_END / np.sqrt(2 * G / A)
    from parsph.studies.harness import launch
    with launch(doc, name=case, ranks=ranks, prefix="parsph-dambreak-") as run:
        row = {"code": "parsph", "scheme": "C0 3D" if three_d else "C0", "n": n, "dx_over_a": 1.0 / n}
        if not run.ok:
            return row | {"error": run.failure(), "wall_s": run.wall}, None
        s = run.summary()
        row |= {"N": s["particles"], "steps": s["steps"], "wall_s": s["loop_s"]}
        h = history(str(run.out))
    return row, (h[:, 0] * np.sqrt(2 * G / A), h[:, 1] / A, h[:, 0] * np.sqrt(G / A), h[:, 2] / (2 * A))


def run_pysph(pysph, n, scheme="wcsph", pfreq=None):
    """PySPH's dam_break_2d (a = 1 m, column 1 x 2, tank 4 x 4) at dx = 1 / n to T = 3."""
    from parsph.benchmarks.pysph_run import pysph_run
    dx = 1.0 / n
    tf = T_END / np.sqrt(2 * G)
    pfreq = pfreq or max(1, round(100 * n / 20))
    row = {"code": "PySPH", "scheme": scheme.upper(), "n": n, "dx_over_a": dx}
    args = ["--dx", f"{dx:.8g}", "--scheme", scheme, "--tf", f"{tf:.6g}", "--pfreq", pfreq]
    with pysph_run(pysph, "dam_break_2d", args, "pysph-dambreak-") as run:
        post = run.post(PYSPH_POST, run.dir, dx)
        if run.failed() or post.returncode != 0:
            return row | {"error": run.error(post.stderr), "wall_s": run.wall}, None
        h = np.array(json.loads(post.stdout))
        wall = run.wall_s()
    row |= {"N": int(h[0, 3]), "wall_s": wall}
    # a = 1: the front is Z itself, the height / 2 is H
    return row, (h[:, 0] * np.sqrt(2 * G), h[:, 1], h[:, 0] * np.sqrt(G), h[:, 2] / 2.0)


def add_successive(rows, series):
    """Per row: RMS of (this run - the same code's next coarser run) on the fixed T and tau grids."""
    prev = {}
    for row in rows:
        key = (row["code"], row["scheme"])
        s = series.get(label(row))
        if s is None:
            continue
        if key in prev:
            T, Z, tau, Hc = s
            Tp, Zp, taup, Hp = prev[key]
            g = GRID_T[GRID_T <= min(T[-1], Tp[-1])]
            q = GRID_TAU[GRID_TAU <= min(tau[-1], taup[-1])]
            row["front_change"] = float(np.sqrt(np.mean((np.interp(g, T, Z) - np.interp(g, Tp, Zp)) ** 2)))
            row["height_change"] = float(np.sqrt(np.mean((np.interp(q, tau, Hc) - np.interp(q, taup, Hp)) ** 2)))
        prev[key] = s


def label(row):
    return f"{row['code']} {row['scheme']} a/{row['n']}"


def markdown(rows):
    from parsph.reporting import table

    def failed(r):
        import re as _re
        import signal as _signal
        e = str(r.get("error", ""))
        m = _re.match(r"exit (-\d+)", e)
        if m:
            try:
                return f"crashed ({_signal.Signals(-int(m.group(1))).name})"
            except ValueError:
                pass
        return e[:60]

    def f(r, k, fmt="{:.3f}"):
        v = r.get(k, "")
        return fmt.format(float(v)) if v not in ("", None) and float(v) == float(v) else ""
    return table(["code", "scheme", "dx / a", "N (parsph: fluid + wall; PySPH: fluid)", "steps", "wall [s]", "front RMS vs M&M",
                  "vs K&O", "column height RMS vs M&M", "front change from coarser", "height change from coarser"],
                 [[r["code"], r["scheme"], f"1/{r['n']}", r.get("N", ""), r.get("steps", ""), f(r, "wall_s", "{:.0f}"),
                   f(r, "front_rms_MM") or failed(r), f(r, "front_rms_KO"), f(r, "height_rms_MM"),
                   f(r, "front_change"), f(r, "height_change")] for r in rows])


def figure(series, png):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from parsph.studies.dambreak import reference
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for (name, (Td, Zd)), mk in zip(reference().items(), "os"):
        a1.plot(Td, Zd, "k" + mk, ms=4, mfc="none", label=name)
    td, hd = martin_moyce_height()
    a2.plot(td, hd, "ko", ms=4, mfc="none", label="Martin & Moyce 1952")
    for lab, (T, Z, tau, Hc) in series.items():
        ls = "--" if lab.startswith("PySPH") else "-"
        a1.plot(T, Z, ls, lw=1, label=lab)
        a2.plot(tau, Hc, ls, lw=1, label=lab)
    a1.set(xlabel="T = t sqrt(2g/a)", ylabel="front Z = z/a", xlim=(0, T_END))
    a2.set(xlabel="tau = t sqrt(g/a)", ylabel="column height H = eta/(2a)", xlim=(0, T_END / np.sqrt(2)))
    a1.legend(fontsize=7)
    a2.legend(fontsize=7)
    for a in (a1, a2):
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


SERIES_COLUMNS = ("T", "Z", "tau", "H")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, nargs="+", default=[20, 40, 80], help="particles across the column (a / dx)")
    ap.add_argument("--pysph", default=None, help="the pysph command of a PySPH install (skip PySPH without)")
    ap.add_argument("--pysph-scheme", default="wcsph", help="PySPH's scheme(s), comma-separated (wcsph, edac, ...)")
    ap.add_argument("--no-parsph", action="store_true", help="PySPH's runs only (merge with --replot)")
    ap.add_argument("--ranks", type=int, default=1, help="parsph's ranks")
    ap.add_argument("--case", default="dam_break_2d", choices=("dam_break_2d", "dam_break_3d"),
                    help="parsph's case: the 2D column or its 3D extrusion (z periodic)")
    ap.add_argument("--marker", default="DAMBREAK_CONVERGENCE", help="the markers of --markdown to write between")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--series", default=None, help="CSV of every run's front and height (for --replot)")
    ap.add_argument("--png", default=None)
    ap.add_argument("--markdown", default=None, help="write the table between the DAMBREAK_CONVERGENCE markers")
    ap.add_argument("--replot", nargs="+", default=None, metavar="CSV SERIES",
                    help="no runs: the rows and series of earlier runs (pairs of files, merged in order)")
    args = ap.parse_args(argv)
    from parsph.reporting import publish, read_csv, read_series, write_csv, write_series
    if args.markdown and not args.replot and not (args.csv and args.series):
        ap.error("--markdown needs --csv and --series: the table in the docs is rendered from them (--replot)")
    rows, series = [], {}
    if args.replot:
        if len(args.replot) % 2:
            ap.error("--replot takes pairs of files: CSV SERIES [CSV SERIES ...]")
        for c, sr in zip(args.replot[::2], args.replot[1::2]):
            rows += read_csv(c)
            series |= read_series(sr, SERIES_COLUMNS)
        for r in rows:
            r["n"] = int(float(r["n"]))
        rows.sort(key=lambda r: (r["n"], r["code"] != "parsph", r["scheme"]))
    for n in [] if args.replot else args.n:
        runs = [] if args.no_parsph else [lambda: run_parsph(n, args.ranks, args.case)]
        for scheme in (args.pysph_scheme.split(",") if args.pysph else []):
            runs.append(lambda scheme=scheme: run_pysph(args.pysph, n, scheme))
        for fn in runs:
            row, s = fn()
            if s is not None:
                row |= scores(*s)
                series[label(row)] = s
            rows.append(row)
            print(row, flush=True)
            if args.csv:                      # what has run so far survives a later failure
                write_csv(args.csv, rows)
            if args.series:
                write_series(args.series, series, SERIES_COLUMNS)
    add_successive(rows, series)
    files = " ".join(args.replot) if args.replot else f"{args.csv} {args.series}"
    case = f" --case {args.case}" if args.case != "dam_break_2d" else ""
    png = f" --png {args.png}" if args.png else ""
    publish(markdown(rows), None if args.replot else rows, None if args.replot else args.csv, args.markdown,
            args.marker, "parsph.benchmarks.dambreak_convergence", argv,
            render=f"--replot {files}{case}{png} --markdown {args.markdown} --marker {args.marker}")
    if args.series and not args.replot:
        write_series(args.series, series, SERIES_COLUMNS)
    if args.png:
        figure(series, args.png)
    return rows


if __name__ == "__main__":
    main()
