"""Wall pressure against experiment: the 2D dam break of Buchner (2002), probe P1 on the far
wall at 0.2 H, parsph (cases/dam_break_buchner.toml) and PySPH's `db_2d_buchner` example at
the same spacings, in one invocation, one core each, one after another.

    python -m parsph.benchmarks.buchner [--dx 0.04 0.02] [--pysph PATH/bin/pysph]
           [--pysph-scheme wcsph] [--walls MODEL ...] [--slip SLIP ...] [--csv FILE] [--series FILE]
           [--png FILE] [--markdown FILE]
           [--replot CSV SERIES]

Measures per run: the impact time T_i, the first time p/(rho g H) at P1 reaches 0.25
(linearly interpolated; the experiment's points sorted by T, whose pre-impact sensor noise
stays below 0.17), its difference from the experiment's, and the RMS difference from the
experiment over T = 2-7 (the run's P1 series interpolated at the experiment's points); for
parsph also the time its surge reaches the far wall (a fluid particle within dx of it), the
largest wall-particle pressure before that, and the largest particle-scale pressure noise
(parsph.studies.dambreak.pressure_history, at outputs every 25 dx/c of simulated time), with
its parts at that output on the free-surface rows, the fluid within a support of the walls and
the bulk (their squares add up to its square). T =
t sqrt(g / H): the axis PySPH's example plots the data on, Marrone et al. (2011) use, and the
header of parsph/studies/data/buchner_2002_p1.csv names (an earlier header said sqrt(2 g / H),
which would put the impact before Ritter's front, 2 sqrt(g H), could reach the wall).

parsph's P1 is the probe of the case (parsph/io/probes.py: the fluid's pressure beside the
wall's face, sampled every step); PySPH's is its own post-processing (results.npz: Shepard
interpolation over fluid and boundary particles of every output file, written every
`--pysph-pfreq` steps; its boundary pressures are extrapolated from the fluid).
"""
import argparse
import os
import pathlib

import numpy as np


H, G, RHO0 = 1.0, 9.81, 1000.0
OUTPUT_DX_C = 25.0      # the output interval in dx / c: every 100th step at CFL 0.25, every 25th at 1
CASE = "dam_break_buchner"
T_SCALE = np.sqrt(G / H)       # T = t sqrt(g / H)
T_END = 7.0
IMPACT_LEVEL = 0.25            # p / (rho g H) that marks the impact


def experiment():
    """(T, p / (rho g H)) of Buchner's P1, sorted by T."""
    from parsph.studies.dambreak import DATA
    data = np.loadtxt(os.path.join(DATA, "buchner_2002_p1.csv"), delimiter=",", comments=("#", "T"))
    order = np.argsort(data[:, 0], kind="stable")
    return data[order, 0], data[order, 1]


def impact_time(T, p, level=IMPACT_LEVEL):
    """First T at which p crosses `level` upwards (linear between samples); NaN if never."""
    T, p = np.asarray(T), np.asarray(p)
    above = np.nonzero(p >= level)[0]
    if len(above) == 0:
        return float("nan")
    i = above[0]
    if i == 0:
        return float(T[0])
    return float(T[i - 1] + (level - p[i - 1]) * (T[i] - T[i - 1]) / (p[i] - p[i - 1]))


def scores(T, p):
    """Impact time, its relative difference from the experiment's, RMS difference over T = 2-7."""
    Te, pe = experiment()
    Ti, Ti_e = impact_time(T, p), impact_time(Te, pe)
    sel = (Te >= 2.0) & (Te <= min(T_END, float(np.max(T))))
    rms = float(np.sqrt(np.mean((np.interp(Te[sel], T, p) - pe[sel]) ** 2))) if sel.any() else float("nan")
    return {"impact_T": Ti, "impact_T_exp": Ti_e, "impact_rel": (Ti - Ti_e) / Ti_e, "rms_2_7": rms}


def run_parsph(dx, ranks=1, walls=None, slip=None, knobs=None):
    """cases/dam_break_buchner.toml at spacing dx, with the boundary model `walls` and the
    wall slip `slip` ([walls] model and slip; None: the case's) and other study knobs
    (parsph.studies.knobs: {"cfl": 1.0, "c": 15.7}): (row, T, p / (rho g H))."""
    import tomllib
    from parsph.case import find_case
    from parsph.studies.knobs import apply_knobs
    # args: the knobs that are command-line options (petsc.NAME, backend, ...)
    doc, args = apply_knobs(tomllib.loads(pathlib.Path(find_case(CASE)).read_text()),
                         {"spacing": dx} | ({"walls": walls} if walls else {}) | ({"slip": slip} if slip else {})
                         | dict(knobs or {}))
    # walls (and the domain's margin) a support radius thick at every spacing: 3 layers
    t = doc["kernel"]["support"] * dx if "kernel" in doc else 3.0 * dx
    thick = {-0.12: -t, 5.486: 5.366 + t}
    for block in [doc["domain"]] + doc["wall"]:
        for k in ("lower", "upper"):
            block[k] = [thick.get(round(v, 6), v) for v in block[k]]
    # the noise and the walls' maxima are sampled at the output steps: a fixed interval of
    # simulated time (OUTPUT_DX_C dx / c), whatever the step, so that runs at other steps compare
    from parsph.studies.knobs import output_every
    doc["output"] = dict(doc.get("output", {}), every=output_every(doc, OUTPUT_DX_C), progress_every=100000)
    from parsph.io.probes import read_probes
    from parsph.studies.dambreak import pressure_history
    from parsph.studies.harness import launch
    with launch(doc, name=CASE, ranks=ranks, args=args, prefix="parsph-buchner-") as run:
        scheme = ", ".join(["C0"] + ([f"{walls} walls"] if walls else []) + ([f"{slip} slip"] if slip else [])
                           + [f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in (knobs or {}).items()])
        row = {"code": "parsph", "scheme": scheme, "dx": dx} | dict(knobs or {})
        if not run.ok:
            return row | {"error": run.failure(), "wall_s": run.wall}, None, None
        d = read_probes(run.out / "probes.csv")
        s = run.summary()
        row |= {"N": s["particles"], "steps": s["steps"], "wall_s": s["loop_s"]}
        hist = pressure_history(str(run.out), H)
        before = hist[:, 3] < 5.366 - dx          # the surge has not reached the far wall
        peak = int(np.argmax(hist[:, 1]))          # the noise's parts at its largest
        row |= {"wall_p_max_before": float(hist[before, 2].max()), "noise_max": float(hist[peak, 1]),
                "noise_surface": float(hist[peak, 4]), "noise_walls": float(hist[peak, 5]),
                "noise_bulk": float(hist[peak, 6]), "noise_max_T": float(hist[peak, 0] * T_SCALE),
                "noise_top10": float(hist[peak, 7]), "noise_worst_p": float(hist[peak, 8]),
                "noise_worst_surface": float(hist[peak, 9]), "noise_worst_neighbours": int(hist[peak, 10]),
                "noise_median_2_7": _median_between(hist[:, 0] * T_SCALE, hist[:, 1], 2.0, T_END),
                "front_arrival_T": float(hist[~before, 0][0] * T_SCALE) if (~before).any() else float("nan")}
        row |= _budget(run.out)
        return row, d["t"] * T_SCALE, d["P1_p"] / (RHO0 * G * H)


def run_pysph(pysph, dx, scheme="wcsph", pfreq=20):
    """PySPH's db_2d_buchner at spacing dx to the same end time: (row, T, p / (rho g H))."""
    from parsph.benchmarks.pysph_run import pysph_run
    args = ["--dx", dx, "--scheme", scheme, "--tf", f"{T_END / T_SCALE:.6g}", "--pfreq", pfreq]
    with pysph_run(pysph, "dam_break.db_2d_buchner", args, "pysph-buchner-") as run:
        row = {"code": "PySPH", "scheme": scheme.upper(), "dx": dx}
        res = os.path.join(run.dir, "results.npz")
        if not os.path.exists(res):
            return row | {"error": run.error(), "wall_s": run.wall}, None, None
        d = np.load(res)
        dt = run.search(r"dt = ([0-9.e-]+)")
        nf = int(round(2.0 * H / dx)) * int(round(H / dx))
        row |= {"N": nf, "steps": int(round(T_END / T_SCALE / float(dt))) if dt else "", "wall_s": run.wall_s()}
        # its time axis is t sqrt(g/H) (factor_x in its post_process) and p is / (rho g H)
        return row, np.asarray(d["t"], float), np.asarray(d["p0"], float).ravel()


def markdown(rows):
    from parsph.reporting import table
    def f(r, k, fmt):
        return fmt.format(r[k]) if k in r and r[k] == r[k] and r[k] != "" else ""
    budget = any(r.get("budget_max") not in (None, "") for r in rows)     # runs that measured it
    split = any(r.get("noise_surface") not in (None, "") for r in rows)
    return table(["code", "scheme", "dx / H", "particles (parsph: fluid + wall; PySPH: fluid)", "steps", "wall [s]",
                  "impact T_i (T = t √(g/H))", "T_i vs experiment", "RMS p/(ρgH), T = 2-7", "surge at far wall, T",
                  "max wall p/(ρgH) before", "max noise p/(ρgH)"]
                 + (["max \\|budget\\| / energy moved", "max \\|free-surface + dry-wall + target work\\| / energy moved"]
                    if budget else [])
                 + (["median noise, T = 2-7", "at the max noise: T", "its surface / by-wall / bulk parts",
                     "share of the 10 largest", "the largest's p/(ρgH), surface weight, fluid neighbours",
                    "max \\|work\\| / energy moved: free-surface rows, filtered targets"]
                    if split else []),
                 [[r["code"], r["scheme"], f"{r['dx']:g}", r.get("N", ""), r.get("steps", ""), f"{r['wall_s']:.0f}",
                   f(r, "impact_T", "{:.3f}") or r.get("error", "")[:60], f(r, "impact_rel", "{:+.1%}"),
                   f(r, "rms_2_7", "{:.3f}"), f(r, "front_arrival_T", "{:.2f}"), f(r, "wall_p_max_before", "{:.2f}"),
                   f(r, "noise_max", "{:.3f}")]
                  + ([f(r, "budget_max", "{:.2e}"), f(r, "surface_work_max", "{:.3f}")] if budget else [])
                  + ([f(r, "noise_median_2_7", "{:.3f}"), f(r, "noise_max_T", "{:.2f}"),
                      " / ".join(f(r, k, "{:.3f}") for k in NOISE_PARTS) if f(r, "noise_surface", "{}") else "",
                      f(r, "noise_top10", "{:.2f}"),
                      ", ".join([f(r, "noise_worst_p", "{:.1f}"), f(r, "noise_worst_surface", "{:.2f}"),
                                 f(r, "noise_worst_neighbours", "{:.0f}")]) if f(r, "noise_worst_p", "{}") else "",
                      ", ".join([f(r, "free_surface_work_max", "{:.3f}"), f(r, "filtered_targets_work_max", "{:.3f}")])
                      if f(r, "filtered_targets_work_max", "{}") else ""]
                     if split else []) for r in rows])


def _median_between(T, q, lo, hi):
    """The median of q over lo <= T <= hi (NaN if no sample there)."""
    sel = (T >= lo) & (T <= hi)
    return float(np.median(q[sel])) if sel.any() else float("nan")


# the particle-scale noise split by where the particles are (parsph.studies.dambreak.pressure_history)
NOISE_PARTS = ("noise_surface", "noise_walls", "noise_bulk")


def figure(series, png):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    Te, pe = experiment()
    fig, ax = plt.subplots(figsize=(9, 4.2))
    ax.plot(Te, pe, "ko", ms=3, label="experiment (Buchner 2002)")
    for label, (T, p) in series.items():
        ax.plot(T, p, "--" if label.startswith("PySPH") else "-", lw=1, label=label)
    ax.set_xlim(0, T_END)
    ax.set_xlabel("T = t sqrt(g/H)")
    ax.set_ylabel("p / (ρ g H) at P1 (far wall, 0.2 H)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


SERIES_COLUMNS = ("T", "p_over_rho_g_H")


def _budget(out):
    """The run's energy budget (parsph.budget): max |budget| and max |free-surface + dry-wall +
    target work| over the energy that moves in the run (parsph.studies.study)."""
    import csv
    from parsph.studies.study import budget_over_run, energy_moved, held_work
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    moved = max(energy_moved(rows), 1e-300)
    # the three held-row columns apart: which one puts the energy in
    parts = {f"{k}_work_max": max(abs(float(r.get(f"work_{k}") or 0.0)) for r in rows) / moved
             for k in ("free_surface", "dry_walls", "filtered_targets")}
    return {"budget_max": budget_over_run(rows), "surface_work_max": held_work(rows)} | parts


def _knobs(text):
    """{"cfl": 1.0, "filter": 0, "fluid_tension": False, ...} of "cfl=1.0,filter=0,..."
    (parsph.reporting.parse_value: integers, other numbers, true/false, the rest as text)."""
    from parsph.reporting import parse_value
    out = {}
    for item in filter(None, text.split(",")):
        k, v = item.split("=", 1)
        out[k.strip()] = parse_value(v.strip())
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dx", type=float, nargs="+", default=[0.04, 0.02], help="spacings in units of H (= 1 m)")
    ap.add_argument("--pysph", default=None, help="the pysph command of a PySPH install (skip PySPH without)")
    ap.add_argument("--pysph-scheme", default="wcsph")
    ap.add_argument("--pysph-pfreq", type=int, default=20, help="PySPH output every this many steps")
    ap.add_argument("--ranks", type=int, default=1, help="parsph's ranks")
    ap.add_argument("--walls", nargs="+", default=[None], metavar="MODEL",
                    help="parsph's boundary models ([walls] model), one run each (default: the case's)")
    ap.add_argument("--slip", nargs="+", default=[None], metavar="SLIP",
                    help="parsph's wall slips ([walls] slip), one run each with every model (default: the case's)")
    ap.add_argument("--variants", nargs="+", default=[""], metavar="KNOBS",
                    help="parsph runs with these study knobs each (\"cfl=1.0,c=15.7\"; \"\": the case as it is)")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--series", default=None, help="CSV of every run's P1 series (for --replot)")
    ap.add_argument("--png", default=None)
    ap.add_argument("--markdown", default=None, help="write the table between the BUCHNER markers of this file")
    ap.add_argument("--marker", default="BUCHNER", help="the markers of --markdown to write between")
    ap.add_argument("--replot", nargs=2, default=None, metavar=("CSV", "SERIES"))
    args = ap.parse_args(argv)
    if args.markdown and not args.replot and not (args.csv and args.series):
        ap.error("--markdown needs --csv and --series: the table in the docs is rendered from them (--replot)")
    rows, series = [], {}
    if args.replot:
        from parsph.reporting import read_csv
        rows = read_csv(args.replot[0])
        from parsph.reporting import read_series
        series = read_series(args.replot[1], SERIES_COLUMNS)
    for dx in [] if args.replot else args.dx:
        runs = [("parsph", lambda w=w, s=s, k=k: run_parsph(dx, args.ranks, w, s, _knobs(k)))
                for w in args.walls for s in args.slip for k in args.variants]
        if args.pysph:
            runs.append(("PySPH", lambda: run_pysph(args.pysph, dx, args.pysph_scheme, args.pysph_pfreq)))
        for _, fn in runs:
            row, T, p = fn()
            if T is not None:
                row |= scores(T, p)
                series[f"{row['code']} {row['scheme']} dx = {dx:g} H"] = (T, p)
            rows.append(row)
            print(row, flush=True)
    from parsph.reporting import publish
    files = " ".join(args.replot) if args.replot else f"{args.csv} {args.series}"
    png = f" --png {args.png}" if args.png else ""
    publish(markdown(rows), None if args.replot else rows, None if args.replot else args.csv, args.markdown,
            args.marker, "parsph.benchmarks.buchner", argv,
            render=f"--replot {files}{png} --markdown {args.markdown} --marker {args.marker}")
    if args.series:
        from parsph.reporting import write_series
        write_series(args.series, series, SERIES_COLUMNS)
    if args.png:
        figure(series, args.png)
    return rows


if __name__ == "__main__":
    main()
