"""Does a free-slip wall keep a sliding layer's momentum? A layer of water D deep slides at U
over a floor, periodic along it, under gravity, with a free surface: with free slip nothing
in the physics brakes it, so whatever slows it is the wall model's (or the numerics') friction.

    python -m parsph.benchmarks.sliding_layer [--n 4 8] [--walls volume extrapolated]
           [--slip free] [--variants "" artificial_viscosity=0 ...] [--t-end 1]
           [--csv FILE] [--markdown FILE] [--marker NAME] [--replot CSV]

The scene, in its own scales: D = 0.1 m, U = 1 m/s, g = 9.81 m/s^2, c = 10 sqrt(2 g D) (the
bounded cases' rule), the artificial viscosity the bounded cases ship (0.1), the floor three
spacings thick, the period 1 m, spacing D / n, the fluid displaced off its lattice by up to
0.2 dx per axis at the start (a lattice sliding over a lattice of the same spacing moves in
step with it and feels no corrugation; a surge's layer is disordered). Per run:

- mu, the friction coefficient: -(dP_x/dt) / (M |g|), dP_x/dt the least-squares slope of the
  fluid's momentum over t >= 0.05 s (a fitted rate, two-sided: a layer that speeds up has
  mu < 0). A Coulomb friction of the wall would be mu; a free-slip wall has mu = 0;
- P_x(end) / P_x(0) and E_k(end) / E_k(0);
- the artificial viscosity's and the held surface rows' work over the run (budget columns
  `work_artificial_viscosity`, `work_free_surface`) over E_k(0), and the largest |budget|
  over the energy that moves (parsph.studies.study.budget_over_run).
"""
import argparse
import csv

import numpy as np

D, U, G, RHO0 = 0.1, 1.0, 9.81, 1000.0
PERIOD = 1.0
FIT_FROM = 0.05
FLOATS = ("dx", "mu", "px_ratio", "ek_ratio", "av_work", "surface_work", "budget_max", "wall_s")


def case(n, walls=None, slip="free", knobs=None, t_end=1.0):
    """The sliding layer at spacing D / n as a case document, with the study knobs `knobs`."""
    from parsph.studies.knobs import apply_knobs
    dx = D / n
    doc = {
        "case": {"dimension": 2, "description": "a layer of water sliding over a floor (parsph.benchmarks.sliding_layer)"},
        "domain": {"lower": [0.0, -3 * dx], "upper": [PERIOD, 1.0], "periodic": [True, False]},
        "particles": {"spacing": dx},
        "fluid": [{"lower": [0.0, 0.0], "upper": [PERIOD, D], "pressure": "hydrostatic", "velocity": [U, 0.0],
                   "disorder": 0.2}],
        "wall": [{"lower": [0.0, -3 * dx], "upper": [PERIOD, 0.0]}],
        "physics": {"rho0": RHO0, "c": 10 * np.sqrt(2 * G * D), "gravity": [0.0, -G], "artificial_viscosity": 0.1},
        "walls": {"slip": slip} | ({"model": walls} if walls else {}),
        "free_surface": {"detect": True},
        "time": {"t_end": t_end},
        "output": {"every": 10 ** 8, "progress_every": 10 ** 8},
    }
    doc, args = apply_knobs(doc, knobs or {})
    if args:
        raise SystemExit(f"parsph.benchmarks.sliding_layer: {' '.join(args)}: command-line knobs are not passed to "
                         "its runs (case keys only)")
    return doc


def scores(rows):
    """The measures above from a run's diagnostics.csv rows."""
    from parsph.studies.study import budget_over_run
    t = np.array([float(r["t"]) for r in rows])
    px = np.array([float(r["px"]) for r in rows])
    ek = np.array([float(r["kinetic"]) for r in rows])
    sel = t >= FIT_FROM
    slope = np.polyfit(t[sel], px[sel], 1)[0]
    mass = px[0] / U
    last = rows[-1]
    return {"mu": float(-slope / (mass * G)), "px_ratio": float(px[-1] / px[0]), "ek_ratio": float(ek[-1] / ek[0]),
            "av_work": float(last.get("work_artificial_viscosity") or 0.0) / ek[0],
            "surface_work": float(last.get("work_free_surface") or 0.0) / ek[0],
            "budget_max": budget_over_run(rows), "t_end": float(t[-1])}


def run(n, walls=None, slip="free", knobs=None, t_end=1.0, ranks=1):
    """One run: its row (the knobs, the measures, or the failure)."""
    from parsph.studies.harness import launch
    knobs = knobs or {}
    from parsph.reporting import knob_label
    row = {"walls": walls or "volume", "slip": slip, "variant": knob_label(knobs), "n": n, "dx": D / n}
    with launch(case(n, walls, slip, knobs, t_end), name="sliding_layer", ranks=ranks, prefix="parsph-slide-") as r:
        if not r.ok:
            return row | {"error": r.failure(), "wall_s": r.wall}
        rows = list(csv.DictReader(open(r.out / "diagnostics.csv")))
        return row | {"N": r.summary()["particles"], "wall_s": r.summary()["loop_s"]} | scores(rows)


def markdown(rows):
    from parsph.reporting import table

    def f(r, k, fmt):
        v = r.get(k)
        return "" if v in (None, "") else format(float(v), fmt)
    return table(["walls", "slip", "variant", "dx = D /", "particles", "friction μ = −(dP/dt)/(M g)", "P(end)/P(0)",
                  "E_k(end)/E_k(0)", "artificial viscosity's work / E_k(0)", "held surface rows' work / E_k(0)",
                  "max \\|budget\\| / energy moved", "time loop [s]"],
                 [[r["walls"], r["slip"], r.get("variant", ""), r["n"], r.get("N", ""),
                   r.get("error") or f(r, "mu", ".1e"), f(r, "px_ratio", ".4f"), f(r, "ek_ratio", ".3f"),
                   f(r, "av_work", "+.3f"), f(r, "surface_work", "+.3f"), f(r, "budget_max", ".1e"), f(r, "wall_s", ".1f")]
                  for r in rows])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, nargs="+", default=[4], help="spacings D / n")
    ap.add_argument("--walls", nargs="+", default=["volume", "extrapolated"], metavar="MODEL")
    ap.add_argument("--slip", nargs="+", default=["free"], metavar="SLIP")
    ap.add_argument("--variants", nargs="+", default=[""], metavar="KNOBS",
                    help="runs with these study knobs each (\"artificial_viscosity=0,fluid_tension=false\"; \"\": none)")
    ap.add_argument("--t-end", type=float, default=1.0, dest="t_end")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--markdown", default=None, help="write the table between the SLIDING_LAYER markers of this file")
    ap.add_argument("--marker", default="SLIDING_LAYER", help="the markers of --markdown to write between")
    ap.add_argument("--replot", default=None, metavar="CSV")
    args = ap.parse_args(argv)
    from parsph.benchmarks.buchner import _knobs
    from parsph.reporting import needs_csv, publish, read_csv
    if not args.replot:
        needs_csv(ap, args)
    if args.replot:
        rows = read_csv(args.replot, floats=FLOATS)
    else:
        rows = []
        for n in args.n:
            for w in args.walls:
                for s in args.slip:
                    for k in args.variants:
                        rows.append(run(n, None if w == "volume" else w, s, _knobs(k), args.t_end))
                        print(rows[-1], flush=True)
    render = f"--replot {args.replot or args.csv}" + (f" --markdown {args.markdown} --marker {args.marker}"
                                                      if args.markdown else "")
    publish(markdown(rows), rows, None if args.replot else args.csv, args.markdown, args.marker,
            "parsph.benchmarks.sliding_layer", argv, render=render)
    return rows


if __name__ == "__main__":
    main()
