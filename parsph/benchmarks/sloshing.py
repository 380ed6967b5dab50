"""Sloshing under horizontal excitation (Faltinsen et al. 2000): the free-surface elevation
0.05 m from the left wall against the experiment, parsph's cases/sloshing_2d.toml and PySPH's
sloshing_tank_horizontal (WCSPH) at the same spacing, one after the other, in one invocation.

    python -m parsph.benchmarks.sloshing [--n 43 86] [--t-end 10] [--pysph pysph-env/bin/pysph]
        [--csv docs/validation/sloshing.csv] [--series docs/validation/sloshing_series.csv]
        [--png docs/validation/sloshing.png] [--markdown docs/validation.md]
    python -m parsph.benchmarks.sloshing --replot CSV SERIES [--png ...] [--markdown ...]

Both codes' elevation is PySPH's own measure (its example's post_process): the highest fluid
particle within one smoothing length (1.3 dx) of the vertical line 0.05 m from the left wall's
inner face, less where it was at rest (each code's own first output: parsph's lattice is
cell-centred, PySPH's block has particles on its top edge). The score is the RMS of the computed elevation minus the
experiment's at the experiment's times (t <= t_end), and the same relative to the experiment's
RMS elevation there.
"""
import argparse
import csv
import os
import pathlib
import textwrap

import numpy as np

CASE = "sloshing_2d"
L, DEPTH = 1.73, 0.6                    # m, the experiment's tank and water depth
PROBE = 0.05                            # m from the left wall
HDX = 1.3                               # PySPH's h / dx, the measure's reach
DATA = pathlib.Path(__file__).resolve().parents[1] / "studies" / "data" / "faltinsen_2000_elevation.csv"
FLOATS = ("dx", "depth", "wall_s", "t_end", "rms", "rms_rel", "max_abs_exp", "max_abs", "budget_walls")


def experiment():
    """(t (s), elevation (m)) of Faltinsen et al. 2000, Fig. 7, as digitised."""
    t, e = np.loadtxt(DATA, delimiter=",", comments="#", unpack=True)
    return t, e


def scores(t, eta, t_end):
    """The elevation series (t, eta) against the experiment over its times <= t_end."""
    te, ee = experiment()
    sel = (te <= min(t_end, float(t[-1]))) & (te >= float(t[0]))
    diff = np.interp(te[sel], t, eta) - ee[sel]
    rms_exp = float(np.sqrt(np.mean(ee[sel] ** 2)))
    rms = float(np.sqrt(np.mean(diff ** 2)))
    return {"t_end": t_end, "rms": rms, "rms_rel": rms / rms_exp, "max_abs_exp": float(np.abs(ee[sel]).max()),
            "max_abs": float(np.abs(eta[t <= t_end]).max())}


def elevation(x, y, x_probe, dx, depth):
    """PySPH's measure: the highest fluid particle (x, y) within HDX dx of x = x_probe, less depth."""
    near = np.abs(x - x_probe) <= HDX * dx
    return float(y[near].max()) - depth if near.any() else float("nan")


def parsph_series(directory):
    """(t, eta) of a run's output steps; the left wall's face is where the motion has it."""
    import glob
    import json

    import h5py
    from parsph.case import load_case
    from parsph.core.kinds import KIND_FLUID
    from parsph.wall_motion import WallMotion
    run = json.load(open(os.path.join(directory, "run.json")))
    dx = run["case"]["spacing"]
    case = load_case(run["case"]["file"]) if os.path.exists(run["case"].get("file", "")) else None
    motion = WallMotion.of_case(case) if case is not None else None
    depth = max(b.upper[1] for b in case.fluid) if case is not None else DEPTH
    out = []
    for f in sorted(g for g in glob.glob(os.path.join(directory, "data", "*.h5")) if "topology" not in g):
        with h5py.File(f, "r") as h:
            t = float(h.attrs["time"])
            fl = h["kind"][:] == KIND_FLUID
            x, y = h["position"][:, 0][fl], h["position"][:, 1][fl]
        face = motion.blocks[0][2].place(np.zeros((1, 2)), t)[0, 0] if motion is not None else 0.0
        out.append((t, elevation(x, y, face + PROBE, dx, depth)))
    a = np.array(out)
    return a[:, 0], a[:, 1] - a[0, 1]


def run_parsph(n, ranks, t_end, every):
    """The shipped case at spacing L / n (the depth the whole particles nearest 0.6 m): (row, t, eta)."""
    import tomllib
    from parsph.case import find_case
    from parsph.studies.harness import launch
    from parsph.studies.knobs import apply_knobs
    dx = L / n
    layers = int(round(DEPTH / dx))
    doc, _ = apply_knobs(tomllib.loads(pathlib.Path(find_case(CASE)).read_text()), {"spacing": dx})
    doc["fluid"][0]["upper"] = [L, layers * dx]
    for w in doc["wall"]:
        for k in ("lower", "upper"):        # the walls three layers thick at this spacing
            w[k] = [(-3 * dx if v < 0 and v > -0.1 else (L + 3 * dx if v > L else v)) for v in w[k]]
    doc["domain"]["lower"] = [-3 * dx - 2.2 * 0.032, -3 * dx - 0.01]     # room for the walls' travel
    doc["domain"]["upper"] = [L + 3 * dx + 0.01, doc["domain"]["upper"][1]]
    doc["output"] = dict(doc.get("output", {}), every=every, progress_every=100000)
    doc["time"]["t_end"] = t_end
    with launch(doc, name=CASE, ranks=ranks, prefix="parsph-sloshing-") as run:
        row = {"code": "parsph", "scheme": f"C0, {ranks} ranks", "n": n, "dx": dx, "depth": layers * dx}
        if not run.ok:
            return row | {"error": run.failure(), "wall_s": run.wall}, None, None
        s = run.summary()
        t, eta = parsph_series(str(run.out))
        diag = list(csv.DictReader(open(run.out / "diagnostics.csv")))
        walls_in = max(float(r["work_moving_walls"]) for r in diag)
        budget = max(abs(float(r["budget"])) for r in diag) / walls_in   # the energy the walls put in
        return row | {"N": s["particles"], "steps": s["steps"], "wall_s": s["loop_s"], "budget_walls": budget}, t, eta


# PySPH's elevation measure (its example's post_process, without the plotting)
_PYSPH_ELEVATION = textwrap.dedent("""
    import sys, numpy as np
    from pysph.solver.utils import iter_output, get_files
    dx = float(sys.argv[3]); n_layers = 3; h = 1.3 * dx
    t, eta = [], []
    for sd, fluid, solid in iter_output(get_files(sys.argv[1]), "fluid", "solid"):
        xp = solid.x.min() + 0.05 + dx * (n_layers - 1)
        near = np.abs(fluid.x - xp) <= h
        t.append(sd["t"]); eta.append(fluid.y[near].max() - 0.6 if near.any() else np.nan)
    np.savez(sys.argv[2], t=np.asarray(t), eta=np.asarray(eta) - eta[0])
""")


def run_pysph(pysph, dx, t_end, pfreq):
    """PySPH's sloshing_tank_horizontal at spacing dx, one core: (row, t, eta)."""
    from parsph.benchmarks.pysph_run import pysph_run
    args = ["--dx", f"{dx:.8g}", "--tf", f"{t_end:g}", "--pfreq", pfreq]
    with pysph_run(pysph, "sloshing_tank_horizontal", args, "pysph-sloshing-") as run:
        row = {"code": "PySPH", "scheme": "WCSPH, 1 core", "n": int(round(L / dx)), "dx": dx, "depth": DEPTH}
        if run.took() is None:
            return row | {"error": run.error(), "wall_s": run.wall}, None, None
        res = os.path.join(run.dir, "eta.npz")
        post = run.post(_PYSPH_ELEVATION, run.dir, res, f"{dx:.8g}")
        if post.returncode:
            return row | {"error": f"elevation: {post.stderr.strip().splitlines()[-1:]}", "wall_s": run.wall}, None, None
        d = np.load(res)
        n = run.search(r"Total: (\d+)")
        return (row | {"N": int(n) if n else "", "steps": run.last_iteration(), "wall_s": run.took()},
                np.asarray(d["t"], float), np.asarray(d["eta"], float))


def markdown(rows):
    from parsph.reporting import table
    cols = ["code", "scheme", "dx [m]", "water depth [m]", "particles (parsph: fluid + wall; PySPH: all)", "steps",
            "wall [s]", "elevation RMS error [m]", "… / experiment's RMS", "max |elevation| [m] (experiment's)",
            "max |budget| / walls' work"]
    body = []
    for r in rows:
        if r.get("error"):
            body.append([r["code"], r["scheme"], f"{float(r['dx']):.4f}", "", "", "", f"{float(r['wall_s']):.0f}",
                         str(r["error"])[:60], "", "", ""])
            continue
        body.append([r["code"], r["scheme"], f"{float(r['dx']):.4f}", f"{float(r['depth']):.4f}", r["N"], r["steps"],
                     f"{float(r['wall_s']):.0f}", f"{float(r['rms']):.4f}", f"{float(r['rms_rel']):.2f}",
                     f"{float(r['max_abs']):.3f} ({float(r['max_abs_exp']):.3f})",
                     f"{float(r['budget_walls']):.2e}" if r.get("budget_walls") not in (None, "") else ""])
    return table(cols, body)


def figure(series, png, t_end):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(9, 3.6))
    te, ee = experiment()
    ax.plot(te[te <= t_end], ee[te <= t_end], "k.", ms=3, label="Faltinsen et al. 2000")
    for label, (t, eta) in series.items():
        ax.plot(t, eta, lw=1, label=label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("elevation 0.05 m from the left wall [m]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=110)


def _write_series(path, series):
    import csv
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["series", "t", "eta"])
        for label, (t, eta) in series.items():
            w.writerows([label, f"{a:.6g}", f"{b:.6g}"] for a, b in zip(t, eta))


def _read_series(path):
    import csv
    out = {}
    for r in csv.DictReader(open(path)):
        out.setdefault(r["series"], ([], []))
        out[r["series"]][0].append(float(r["t"]))
        out[r["series"]][1].append(float(r["eta"]))
    return {k: (np.array(a), np.array(b)) for k, (a, b) in out.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, nargs="+", default=[43], help="particles along the tank, dx = 1.73 m / n (one run each)")
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--t-end", type=float, default=10.0, dest="t_end")
    ap.add_argument("--every", type=int, default=40, help="parsph's output interval (steps) at the first n")
    ap.add_argument("--pysph", default=None, help="PySPH's `pysph` command (none: parsph only)")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--series", default=None)
    ap.add_argument("--png", default=None)
    ap.add_argument("--markdown", default=None, help="write the table between the SLOSHING markers of this file")
    ap.add_argument("--replot", nargs=2, default=None, metavar=("CSV", "SERIES"))
    args = ap.parse_args(argv)
    from parsph.reporting import publish, read_csv, replot_args
    if args.replot:
        rows, series, csv_path = read_csv(args.replot[0], floats=FLOATS), _read_series(args.replot[1]), None
        t_end = max(float(r["t_end"]) for r in rows if r.get("t_end") not in (None, ""))
    else:
        rows, series, csv_path, t_end = [], {}, args.csv, args.t_end
        for n in args.n:
            dx, every = L / n, args.every * n // args.n[0]       # the same output interval in time
            runs = [("parsph", lambda: run_parsph(n, args.ranks, t_end, every))]
            if args.pysph:
                runs.append(("PySPH", lambda: run_pysph(args.pysph, dx, t_end, pfreq=100 * n // args.n[0])))
            for label, go in runs:
                row, t, eta = go()
                if t is None:
                    rows.append(row)
                    continue
                series[f"{label} {row['scheme']}, dx = {dx:.4f}"] = (t, eta)
                rows.append(row | scores(t, eta, t_end))
        if args.series:
            _write_series(args.series, series)
    if args.png and series:
        figure(series, args.png, t_end)
    render = replot_args(args.replot, args.csv, args.series, args.png, args.markdown)
    publish(markdown(rows), rows, csv_path, args.markdown, "SLOSHING", "parsph.benchmarks.sloshing", argv, render=render)
    return rows


if __name__ == "__main__":
    main()
