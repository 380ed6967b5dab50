"""Wall pressure against experiment in 3D: the dam break of Lobovsky et al. (2014), sensors p1, p3,
p4 on the downstream wall at 3, 30 and 80 mm, parsph (cases/dam_break_lobovsky_3d.toml) and
PySPH's `dam_break.dam_break_3d_lobovsky` (WCSPH) at the same spacing, in one invocation, one
after another.

    python -m parsph.benchmarks.lobovsky [--dx 0.025] [--ranks 2] [--pysph PATH/bin/pysph] [--T-end 7]
           [--variants "" walls=extrapolated ...]
           [--csv FILE] [--series FILE] [--png FILE] [--markdown FILE]
           [--replot CSV SERIES]

Per code and sensor: the impact time (the first T at which p/(rho g H) reaches 0.25), the first
peak (the largest p over T <= 4: the impact's) and its time, their differences from the
experiment's median curve (parsph/studies/data/lobovsky_2014_pressure.csv), and the RMS
difference from it over T = 2 to the end (T = 7, or --T-end: 4 holds every sensor's first
peak); the run's particles, steps and wall time. T = t sqrt(g / H). For each parsph run
also where the energy went (the budget's work columns by the run's end over the energy that
moves, a second table): which term took or put in what.
parsph's sensors are the case's probes (the Shepard mean of the fluid's pressure within one
support radius: at H/12 p1, 3 mm above the floor, averages over 7.5 cm); PySPH's are its
example's own post-processing (Shepard interpolation over fluid and boundary particles of every
output file; run here without its mayavi figures, which this machine lacks).
"""
import argparse
import os
import pathlib
import textwrap

import numpy as np

H, G, RHO0 = 0.3, 9.81, 1000.0
CASE = "dam_break_lobovsky_3d"
T_SCALE = np.sqrt(G / H)
T_END = 7.0
SENSORS = ("p1", "p3", "p4")
LEVEL = 0.25
FLOATS = ("kinetic_end", "budget_max", "work_gravity", "work_artificial_viscosity", "work_free_surface", "work_walls",
          "work_pressure", "dx", "T_end", "impact_T", "impact_T_exp", "peak_T", "peak_T_exp", "peak_T_rel", "peak", "peak_exp", "peak_rel",
          "rms_2_7", "wall_s")


def experiment(sensor):
    """(T, p / (rho g H)) of the sensor's median curve, sorted by T."""
    from parsph.studies.dambreak import DATA
    rows = [ln.split(",") for ln in open(os.path.join(DATA, "lobovsky_2014_pressure.csv"))
            if ln[0] != "#" and not ln.startswith("sensor")]
    d = np.array([(float(t), float(p)) for s, t, p in rows if s == sensor])
    order = np.argsort(d[:, 0], kind="stable")
    return d[order, 0], d[order, 1]


def scores(sensor, T, p, T_end=T_END):
    """The sensor's impact time, first peak and RMS difference (T = 2 to T_end), each beside the
    experiment's."""
    from parsph.benchmarks.buchner import impact_time
    Te, pe = experiment(sensor)
    out = {"impact_T": impact_time(T, p, LEVEL), "impact_T_exp": impact_time(Te, pe, LEVEL)}
    for key, (t, q) in (("", (T, p)), ("_exp", (Te, pe))):
        w = t <= 4.0
        i = int(np.argmax(np.where(w, q, -np.inf)))
        out["peak_T" + key], out["peak" + key] = float(t[i]), float(q[i])
    out["peak_T_rel"] = (out["peak_T"] - out["peak_T_exp"]) / out["peak_T_exp"]
    out["peak_rel"] = (out["peak"] - out["peak_exp"]) / out["peak_exp"]
    sel = (Te >= 2.0) & (Te <= min(T_end, float(np.max(T))))
    out["rms_2_7"] = float(np.sqrt(np.mean((np.interp(Te[sel], T, p) - pe[sel]) ** 2))) if sel.any() else float("nan")
    return out


def run_parsph(dx, ranks, T_end=T_END, knobs=None):
    """The case at spacing dx (walls, margins, probes unchanged) with the study knobs `knobs`
    ({"walls": "extrapolated"}, ...) to T_end: (row, T, {sensor: p/(rho g H)})."""
    import tomllib
    from parsph.case import find_case
    from parsph.io.probes import read_probes
    from parsph.studies.harness import launch
    from parsph.studies.knobs import apply_knobs
    # args: the knobs that are command-line options (petsc.NAME, backend, ...)
    doc, args = apply_knobs(tomllib.loads(pathlib.Path(find_case(CASE)).read_text()), {"spacing": dx} | (knobs or {}))
    doc["output"] = dict(doc.get("output", {}), every=100000, progress_every=100000)
    doc["time"]["t_end"] = T_end / T_SCALE
    with launch(doc, name=CASE, ranks=ranks, args=args, prefix="parsph-lobovsky-") as run:
        from parsph.reporting import knob_label
        row = {"code": "parsph", "scheme": ", ".join(filter(None, [f"C0, {ranks} ranks", knob_label(knobs)])), "dx": dx}
        if not run.ok:
            return row | {"error": run.failure(), "wall_s": run.wall}, None, None
        d = read_probes(run.out / "probes.csv")
        s = run.summary()
        return (row | {"N": s["particles"], "steps": s["steps"], "wall_s": s["loop_s"]} | energy(run.out), d["t"] * T_SCALE,
                {k: d[f"{k}_p"] / (RHO0 * G * H) for k in SENSORS})


WORKS = ("gravity", "artificial_viscosity", "free_surface", "walls", "pressure")


def energy(out):
    """Where the energy went by the run's end: each term's work (budget columns work_*) over
    the energy that moves (parsph.studies.study.energy_moved), E_k at the end over it, and the
    largest |budget| over it."""
    import csv
    from parsph.studies.study import budget_over_run, energy_moved
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    moved, last = max(energy_moved(rows), 1e-300), rows[-1]
    return ({f"work_{k}": float(last.get(f"work_{k}") or 0.0) / moved for k in WORKS}
            | {"kinetic_end": float(last["kinetic"]) / moved, "budget_max": budget_over_run(rows)})


# PySPH's own post-processing (its example's post_process) without the mayavi import it begins
# with; its example is posed in units of H (H = 1, the tank 161/30 long), z up
_PYSPH_SENSORS = textwrap.dedent("""
    import sys, numpy as np
    from pysph.solver.utils import iter_output, get_files
    from pysph.tools.interpolator import Interpolator
    H = 1.0
    files = get_files(sys.argv[1])
    px = np.repeat(161 * H / 30, 3); py = np.repeat(0.0, 3); pz = np.array([H / 100, H / 10, 8 * H / 30])
    t, p0, interp = [], [], None
    for sd, fluid, boundary in iter_output(files, "fluid", "boundary"):
        t.append(sd["t"] * np.sqrt(9.81 / H))
        if interp is None:
            interp = Interpolator([fluid, boundary], x=px, y=py, z=pz, method="shepard")
        else:
            interp.update_particle_arrays([fluid, boundary])
        p0.append(interp.interpolate("p") / (1000.0 * 9.81 * H))
    np.savez(sys.argv[2], t=np.asarray(t), p0=np.asarray(p0))
""")


def run_pysph(pysph, dx, pfreq=20, T_end=T_END):
    """PySPH's dam_break_3d_lobovsky at spacing dx (m, of this H = 0.3 m: the example is posed
    with H = 1, so it runs at dx / H and to T_END / sqrt(g)), one core, to the same T."""
    from parsph.benchmarks.pysph_run import pysph_run
    args = ["--dx", f"{dx / H:.8g}", "--tf", f"{T_end / np.sqrt(G):.6g}", "--pfreq", pfreq]
    with pysph_run(pysph, "dam_break.dam_break_3d_lobovsky", args, "pysph-lobovsky-") as run:
        row = {"code": "PySPH", "scheme": "WCSPH, 1 core", "dx": dx}
        if run.took() is None:
            return row | {"error": run.error(), "wall_s": run.wall}, None, None
        res = os.path.join(run.dir, "sensors.npz")
        post = run.post(_PYSPH_SENSORS, run.dir, res)
        if post.returncode:
            return row | {"error": f"sensors: {post.stderr.strip().splitlines()[-1:]}", "wall_s": run.wall}, None, None
        d = np.load(res)
        n = run.search(r"Total: (\d+)")
        # its output files are named by iteration, the last written at the end
        row |= {"N": int(n) if n else "", "steps": run.last_iteration(), "wall_s": run.took()}
        p = np.asarray(d["p0"], float)
        return row, np.asarray(d["t"], float), {k: p[:, i] for i, k in enumerate(SENSORS)}


def markdown(rows):
    from parsph.reporting import table

    def f(r, k, fmt):
        v = r.get(k)
        return "" if v in (None, "") else format(float(v), fmt)
    return table(["code", "scheme", "dx [m]", "N", "steps", "wall [s]", "sensor", "impact T (exp.)", "first peak T (exp.)",
                  "peak T rel.", "first peak (exp.)", "peak rel.", "RMS T = 2 – end"],
                 [[r["code"], r["scheme"], f(r, "dx", "g"), r.get("N", ""), r.get("steps", ""), f(r, "wall_s", ".0f"),
                   r.get("sensor", ""), r.get("error") or f"{f(r, 'impact_T', '.3f')} ({f(r, 'impact_T_exp', '.3f')})",
                   f"{f(r, 'peak_T', '.3f')} ({f(r, 'peak_T_exp', '.3f')})" if "peak_T" in r else "",
                   f(r, "peak_T_rel", "+.3f"), f"{f(r, 'peak', '.2f')} ({f(r, 'peak_exp', '.2f')})" if "peak" in r else "",
                   f(r, "peak_rel", "+.2f"), f(r, "rms_2_7", ".3f")] for r in rows]) + energy_table(rows, f)


def energy_table(rows, f):
    """Where parsph's energy went (one row per run: the rows that carry the work columns)."""
    runs = [r for r in rows if r.get("sensor", "p1") == "p1" and "work_gravity" in r]
    if not runs:
        return ""
    from parsph.reporting import table
    return "\n\nWhere the energy went, each term's work by the run's end over the energy that moves (E_k(0) plus the " \
           "most potential energy released):\n\n" + table(
        ["code", "scheme", "gravity", "pressure", "artificial viscosity", "held surface rows", "extrapolated walls",
         "E_k at the end", "max \\|budget\\|"],
        [[r["code"], r["scheme"], *(f(r, f"work_{k}", "+.3f") for k in ("gravity", "pressure", "artificial_viscosity",
                                                                         "free_surface", "walls")),
          f(r, "kinetic_end", ".3f"), f(r, "budget_max", ".1e")] for r in runs])


def figure(series, png):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(SENSORS), figsize=(5 * len(SENSORS), 3.6))
    for ax, s in zip(axes, SENSORS):
        Te, pe = experiment(s)
        ax.plot(Te, pe, "k.", ms=3, label="Lobovsky et al. 2014 (median)")
        for label, (T, p) in series.items():
            if s in p:
                ax.plot(T, p[s], lw=1, label=label)
        ax.set_xlim(0, max(float(np.max(T)) for T, _ in series.values()))
        ax.set_title(s)
        ax.set_xlabel("T = t sqrt(g/H)")
        ax.set_ylabel("p / (rho g H)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=120)


def _write_series(path, series):
    import csv
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["label", "sensor", "T", "p"])
        for label, (T, p) in series.items():
            for s, v in p.items():
                w.writerows([label, s, f"{a:.6g}", f"{b:.6g}"] for a, b in zip(T, v))


def _read_series(path):
    import csv
    out = {}
    for label, s, a, b in list(csv.reader(open(path, newline="")))[1:]:
        T, p = out.setdefault(label, ({}, {}))
        T.setdefault(s, []).append(float(a))
        p.setdefault(s, []).append(float(b))
    return {label: (np.array(next(iter(T.values()))), {s: np.array(v) for s, v in p.items()}) for label, (T, p) in out.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dx", type=float, default=0.025)
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--pysph", default=None, help="PySPH's `pysph` command (none: parsph only)")
    ap.add_argument("--T-end", type=float, default=T_END, dest="T_end", help="run to this T = t sqrt(g/H)")
    ap.add_argument("--variants", nargs="+", default=[""], metavar="KNOBS",
                    help="parsph runs with these study knobs each (\"walls=extrapolated\"; \"\": the case as it is)")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--series", default=None, help="the sensors' time series (CSV)")
    ap.add_argument("--png", default=None)
    ap.add_argument("--markdown", default=None, help="write the table between the markers of this file")
    ap.add_argument("--marker", default="LOBOVSKY")
    ap.add_argument("--replot", nargs=2, default=None, metavar=("CSV", "SERIES"))
    args = ap.parse_args(argv)
    from parsph.reporting import publish, read_csv, replot_args
    if args.replot:
        rows, series, csv_path = read_csv(args.replot[0], floats=FLOATS), _read_series(args.replot[1]), None
    else:
        rows, series, csv_path = [], {}, args.csv
        from parsph.benchmarks.buchner import _knobs
        runs = [("parsph", lambda k=k: run_parsph(args.dx, args.ranks, args.T_end, _knobs(k))) for k in args.variants]
        if args.pysph:
            runs.append(("PySPH", lambda: run_pysph(args.pysph, args.dx, T_end=args.T_end)))
        for label, go in runs:
            row, T, p = go()
            if T is None:
                rows.append(row)
                continue
            series[f"{label} {row['scheme']}, dx = {args.dx:g}"] = (T, p)
            rows += [row | {"sensor": s, "T_end": args.T_end} | scores(s, T, p[s], args.T_end) for s in SENSORS]
        if args.series:
            _write_series(args.series, series)
    if args.png and series:
        figure(series, args.png)
    render = replot_args(args.replot, args.csv, args.series, args.png, args.markdown)
    if args.markdown and args.marker != "LOBOVSKY":
        render += f" --marker {args.marker}"
    publish(markdown(rows), rows, csv_path, args.markdown, args.marker, "parsph.benchmarks.lobovsky", argv, render=render)
    return rows


if __name__ == "__main__":
    main()
