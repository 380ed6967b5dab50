"""The shipped cases: particles, steps, wall time on 1 and 2 ranks of this machine, what each
validates against which reference, and its current error (docs/shipped-cases.md).

    python -m parsph.benchmarks.cases --csv docs/shipped/cases.csv --markdown docs/shipped-cases.md
    python -m parsph.benchmarks.cases --replot docs/shipped/cases.csv --markdown docs/shipped-cases.md

Each case of cases/ runs as shipped, on 1 rank and on 2, first for a probe of --probe-steps
steps. When the probe projects the whole run under --budget seconds, the case runs to its end
and the row is what that run took; otherwise the row is the probe's start-up plus its time per
step times the projected steps (t_end over the probe's mean dt), marked "≈": a projection that
assumes the probe's dt holds (in a free-surface scene dt shrinks as the flow speeds up, so it
is a lower bound). The wall time is the whole process's (start-up, initial closure, output)
as a user sees it. The current error is read from the CSV of the validation that measures it
(CASE_INFO), not rerun here.
"""
import argparse
import os
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[2]

# what each shipped case validates, against what, and where its current error is measured:
# (validates, reference, (csv, where, value expression, what the number is) or None)
CASE_INFO = {
    "taylor_green": ("the inviscid sheet with the standard regularisation (the plain model: regularisation = \"none\")",
                     "exact inviscid Taylor–Green sheet",
                     ("docs/validation/validation.csv", {"case": "taylor_green", "n": "32"}, "velocity_L2",
                      "velocity L2 at 32², t = 1")),
    "gresho": ("a steady inviscid vortex held by the pressure", "exact Gresho vortex",
               ("docs/validation/validation.csv", {"case": "gresho", "n": "32"}, "velocity_L2",
                "velocity L2 at 32², one turn")),
    "taylor_green_re100": ("viscous decay at Re = 100 (the standard regularisation, as every periodic case)",
                           "exact decay; PySPH EDAC/SISPH beside it",
                           ("docs/validation/validation.csv", {"case": "taylor_green_re100", "n": "32"},
                            "velocity_L2", "velocity L2 at 32², t = 1")),
    "taylor_green_3d": ("the 3D workload of the benchmarks", "—", None),
    "poiseuille": ("a body force along a periodic axis between no-slip walls", "Morris et al. 1997's series solution",
                   ("docs/validation/poiseuille_validation.csv", {"case": "poiseuille", "n": "20"}, "profile_error",
                    "max \\|u − u_exact\\| / u_peak, 20 across")),
    "hydrostatic": ("walls, gravity, free surface at rest", "hydrostatic pressure ρ₀ g (H − y)",
                    ("docs/validation/hydrostatic_long.csv", {"targets": "initial", "t": "10.0"}, "bulk_error",
                     "bulk pressure error at t = 10 s")),
    "dam_break_2d": ("a collapsing column against a wall", "Martin & Moyce 1952, Koshizuka & Oka 1996",
                     ("docs/validation/dam_break_convergence.csv", {"code": "parsph", "n": "20"}, "front_rms_MM",
                      "front RMS against Martin & Moyce (Z = z/a)")),
    "dam_break_3d": ("the same column in 3D (z periodic)", "Martin & Moyce 1952",
                     ("docs/validation/dam_break_3d.csv", {"code": "parsph"}, "front_rms_MM",
                      "front RMS against Martin & Moyce (Z = z/a)")),
    "dam_break_3d_1m": ("the million-particle memory and scaling workload", "—", None),
    "dam_break_buchner": ("wall pressure at a probe", "Buchner 2002, P1",
                          ("docs/validation/buchner_now.csv", {"code": "parsph", "scheme": "C0", "dx": "0.04"}, "impact_rel",
                           "impact time at P1, relative to the experiment's")),
    "dam_break_wedge_2d": ("walls read from a polygon mesh", "— (runs only)", None),
    "dam_break_obstacle_2d": ("a splash leaving through an open top (the outflow)", "— (runs to its end)",
                              ("docs/stability/outflow.csv", {"scene": "dam break over an obstacle"}, "mass_fraction",
                               "fluid mass removed through the open top (fraction)")),
    "dam_break_lobovsky_3d": ("wall pressure at three sensors in 3D", "Lobovsky et al. 2014, p1 p3 p4; PySPH beside it",
                              ("docs/validation/lobovsky.csv", {"code": "parsph", "scheme": "C0, 2 ranks", "sensor": "p1"}, "peak_rel",
                               "p1 first peak, relative to the experiment's")),
    "sloshing_2d": ("walls that move in time: a tank shaken sideways", "Faltinsen et al. 2000, elevation; PySPH beside it",
                    ("docs/validation/sloshing.csv", {"code": "parsph", "dx": "0.020116279069767443"}, "rms",
                     "elevation RMS at the left wall [m], 1.73 m / 86")),
    "elliptic_drop": ("a free drop's stretching", "Monaghan 1994's ODE for the semi-axes",
                      ("docs/validation/elliptic_drop.csv", {"dx": "0.05"}, "max_err",
                       "largest semi-axis error (relative)")),
    "cavity": ("a sliding lid, no-slip walls, Re = 100", "Ghia et al. 1982 centre lines",
               ("docs/validation/cavity.csv", {"case": "cavity"}, "u_vertical_rms", "u(x = 0.5) RMS [U]")),
    "cavity_re1000": ("the same at Re = 1000", "Ghia et al. 1982 centre lines",
                      ("docs/validation/cavity.csv", {"case": "cavity_re1000"}, "u_vertical_rms",
                       "u(x = 0.5) RMS [U]")),
}
PROBE_STEPS = {"dam_break_3d_1m": 2}          # its set-up alone takes minutes


def run(case, ranks, steps=None, timeout=7200):
    """Run a shipped case (to `steps`, or to its end); returns {wall, loop, steps, t, N} or {error}."""
    from parsph.studies.harness import launch
    with launch(case, ranks=ranks, args=["--steps", str(steps)] if steps is not None else [], timeout=timeout,
                oversubscribe=False, prefix="parsph-cases-") as r:
        if not r.ok:
            return {"error": r.failure(), "wall": r.wall}
        if not (r.out / "summary.json").exists():
            return {"error": "the run wrote no summary.json", "wall": r.wall}
        s = r.summary()
    return {"wall": r.wall, "steps": s["steps"], "t": s["t"], "N": s["particles"], "loop": s["loop_s"]}


def measure(name, ranks, budget, probe_steps):
    """One row: the case on `ranks`, run to its end or projected from a probe."""
    from parsph.case import find_case, load_case
    case = load_case(find_case(name))
    row = {"case": name, "ranks": ranks, "t_end": case.time.t_end}
    probe = run(name, ranks, PROBE_STEPS.get(name, probe_steps))
    if "error" in probe:
        return row | probe
    startup = probe["wall"] - probe["loop"]
    per_step = probe["loop"] / max(probe["steps"], 1)
    steps = probe["steps"] * case.time.t_end / probe["t"] if probe["t"] > 0 else float("nan")
    projected = startup + per_step * steps
    row |= {"N": probe["N"], "startup_s": startup, "step_s": per_step}
    if projected <= budget:
        full = run(name, ranks)
        if "error" in full:
            return row | full
        return row | {"steps": full["steps"], "wall_s": full["wall"], "projected": False}
    return row | {"steps": round(steps), "wall_s": projected, "projected": True,
                  "probe_steps": probe["steps"]}


def current_error(name, root=ROOT):
    """(value, what it is) of a case's current error from its validation CSV, or None."""
    info = CASE_INFO.get(name)
    if not info or info[2] is None:
        return None
    from parsph.benchmarks.status import _one, _value
    path, where, expr, what = info[2]
    if not (root / path).exists():
        return None
    return _value(_one(path, where, root, name), expr), what


def markdown(rows, root=ROOT):
    from parsph.reporting import table
    by = {}
    for r in rows:
        by.setdefault(r["case"], {})[int(r["ranks"])] = r

    def wall(r):
        if r is None:
            return ""
        if "error" in r and r.get("wall_s") in (None, ""):
            return f"failed ({r['error']})"
        w = float(r["wall_s"])
        text = f"{w:,.0f}" if w >= 10 else f"{w:.1f}"
        return ("≈ " + text) if str(r.get("projected")) == "True" else text

    body = []
    for name, runs in by.items():
        one, two = runs.get(1), runs.get(2)
        ref = one or two
        info = CASE_INFO.get(name, ("", "", None))
        err = current_error(name, root)
        steps = ref.get("steps", "")
        body.append([f"`{name}`", f"{int(ref['N']):,}" if ref.get("N") not in (None, "") else "",
                     ("≈ " if str(ref.get("projected")) == "True" else "") + (f"{int(steps):,}" if steps != "" else ""),
                     wall(one), wall(two), info[0], info[1],
                     "—" if err is None else f"{err[0]:.3g} ({err[1]})"])
    return table(["case", "particles (fluid + wall)", "steps", "wall [s], 1 rank", "2 ranks", "validates",
                  "against", "current error"], body)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default=None, help="comma-separated case names (default: every case in cases/)")
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--budget", type=float, default=300.0, help="run to the end when projected under this (s)")
    ap.add_argument("--probe-steps", type=int, default=50)
    ap.add_argument("--csv", default=None)
    ap.add_argument("--markdown", default=None, help="write the table between the SHIPPED_CASES markers")
    ap.add_argument("--replot", default=None, metavar="CSV", help="no runs: the table from an earlier --csv")
    args = ap.parse_args(argv)
    from parsph.reporting import needs_csv, publish, read_csv, write_csv
    if args.replot:
        rows = read_csv(args.replot)
    else:
        needs_csv(ap, args)
        from parsph.case import list_cases
        order = [n for n, _ in list_cases()]
        names = args.only.split(",") if args.only else order
        unknown = [n for n in names if n not in order]
        if unknown:
            ap.error(f"--only {','.join(unknown)}: no such case in cases/ (there are: {', '.join(order)})")
        # --only: the other cases' rows of the CSV stay (in the order of cases/)
        kept = [r for r in read_csv(args.csv) if r["case"] not in names] if args.only and os.path.exists(args.csv) else []
        rows = every = []
        for name in names:
            for ranks in args.ranks:
                rows.append(measure(name, ranks, args.budget, args.probe_steps))
                print(rows[-1], flush=True)
                every = sorted(kept + rows, key=lambda r: (order.index(r["case"]) if r["case"] in order else 99,
                                                           int(r["ranks"])))
                write_csv(args.csv, every)      # what has run survives a later failure
        rows = every
    publish(markdown(rows), None, None, args.markdown, "SHIPPED_CASES", "parsph.benchmarks.cases", argv,
            render=f"--replot {args.replot or args.csv} --markdown {args.markdown}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
