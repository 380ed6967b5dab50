"""Does the error fall when a user pays for resolution? The candidate formulations of issue 17
side by side on one case over a list of resolutions, each run through parsph.studies.study (same
machine, one after another, one rank): PySPH's L1 of the speed, the velocity and pressure
L2, the kinetic energy against the exact one (two-sided: > 1 keeps too much, < 1 loses),
the energy drift, the linear-momentum error, wall time.

    python -m parsph.benchmarks.convergence [--case taylor_green_re100] [--resolutions 25 50 100]
        [--candidates shipped,before,...] [--t-end T (the case's)] [--csv FILE] [--png FILE] [--markdown FILE]
        [--replot CSV]

Each candidate is a set of study knobs applied to the case as shipped (CANDIDATES below);
`--only-at N=cand1,cand2` restricts resolution N to some candidates (the finest runs cost
minutes each). --markdown writes the table between the GENERATED markers of that file.
"""
import argparse
import csv
import pathlib
import tomllib

import numpy as np

# Every candidate sets its knobs explicitly (so that it does not change with the case file):
# the regularisation, support, c, disorder and time step; the rest (eta, the laminar term's form,
# kernel) is the schema default unless set, and damping and filter are pinned (PINNED).
# `damped_filter_cfl15_length` is cases/taylor_green_re100.toml as shipped, run with --tolerances loose;
# `fast` is the case as it was shipped before the closure damping.
_C10 = {"c": 10.0, "shifting": 2.0, "cfl": 1.0}
CANDIDATES = {
    "before": ("the best configuration before issue 17 (docs/performance.md): support 3 dx, shifting A = 2, "
               "plain Morris with eta = 0.1 h, no disorder, c = 10, CFL 1",
               dict(_C10, support=3.0, viscosity_eta=0.1, viscosity_form="morris", disorder=0.0)),
    "eta": ("before, with eta = 0.01 h", dict(_C10, support=3.0, viscosity_form="morris", disorder=0.0)),
    "normalised": ("eta, with the normalised laminar term", dict(_C10, support=3.0, disorder=0.0)),
    "support4": ("normalised, with support 4 dx", dict(_C10, support=4.0, disorder=0.0)),
    "disorder": ("support4, with a disorder of 0.01 dx", dict(_C10, support=4.0, disorder=0.01)),
    "disorder_cfl05": ("disorder, at CFL 0.5", dict(_C10, support=4.0, disorder=0.01, cfl=0.5)),
    "fast": ("the case as shipped until 2026-12-17 (disorder, with c = 3.5, i.e. 3.5 times the peak speed, and "
             "support 3.5 dx) run with --tolerances loose (the closure to 1e-8)",
             dict(_C10, c=3.5, support=3.5, disorder=0.01, tolerances="loose")),
    "damped": ("fast, with the closure damping tau = 0.2 h / c (docs/theory.md, \"Closure damping\")",
               dict(_C10, c=3.5, support=3.5, disorder=0.01, tolerances="loose", damping=0.2)),
    "damped_filter": ("damped, with filtered targets (2 Shepard passes)",
                      dict(_C10, c=3.5, support=3.5, disorder=0.01, tolerances="loose", damping=0.2, filter=2)),
    "damped_filter_cfl15": ("damped_filter at CFL 1.5, i.e. at the closure damping's step bound (0.9 of its "
                            "stability limit, below CFL 1.5 throughout): the case as shipped on 2026-12-17 before the "
                            "shift length, run with --tolerances loose",
                            dict(_C10, c=3.5, support=3.5, disorder=0.01, tolerances="loose", damping=0.2, filter=2,
                                 cfl=1.5)),
    "damped_filter_cfl15_length": ("damped_filter_cfl15 with the shift length fixed at 0.035 m (docs/theory.md, "
                                   "\"Shift length\"): A = 2 at 100^2, 1 at 50^2, 0.5 at 25^2 in the support's units; the case "
                                   "as shipped since 2026-12-17, run with --tolerances loose",
                                   dict(_C10, c=3.5, support=3.5, disorder=0.01, tolerances="loose", damping=0.2,
                                        filter=2, cfl=1.5, shift_length=0.035)),
    "neutral": ("damped_filter_cfl15 with the energy-neutral shift (docs/theory.md, \"The shift's length, and its "
                "step bound\"): cases/taylor_green_re100.toml as shipped since 2026-12-23, run with --tolerances loose",
                dict(_C10, c=3.5, support=3.5, disorder=0.01, tolerances="loose", damping=0.2, filter=2, cfl=1.5,
                     shift_energy="neutral")),
    "standard": ("the standard regularisation from the defaults (docs/theory.md, \"The standard regularisation\"): "
                 "the case as shipped (no [shifting], [closure], [kernel] or disorder keys; since 2026-12-24 with the "
                 "hyperviscosity and the start off the lattice), run with --tolerances loose; nothing pinned",
                 {"tolerances": "loose"}),
    "standard_defaults": ("standard without the loose preset: the case exactly as `python -m parsph CASE` runs it "
                          "(the closure's default tolerances)", {}),
    "standard_filter": ("standard with filtered targets (2 Shepard passes: the viscous case's until 2026-12-23)",
                        {"tolerances": "loose", "filter": 2}),
    "standard_support3": ("standard with support 3 dx (the schema's default for the plain model)",
                          {"tolerances": "loose", "support": 3.0}),
    "standard_neutral": ("standard with the one-sided neutral shift (what it puts in is taken back, what it "
                         "dissipates stays)", {"tolerances": "loose", "shift_energy": "neutral"}),
    "standard_lattice": ("standard from the lattice itself (disorder 0)", {"tolerances": "loose", "disorder": 0.0}),
    "standard_nohyper": ("standard without the hyperviscosity", {"tolerances": "loose", "hyperviscosity": 0.0}),
    "standard_disorder10": ("standard with the start disordered by 0.1 dx", {"tolerances": "loose", "disorder": 0.1}),
    "standard_solenoidal": ("standard with the start's disorder solenoidal (disorder_kind: no long-wave volume error)",
                            {"tolerances": "loose", "disorder_kind": "solenoidal"}),
    "standard_hyper4": ("standard with the hyperviscosity B = 0.004", {"tolerances": "loose", "hyperviscosity": 0.004}),
    "standard_c25": ("standard with c = 2.5 U (U the flow's peak speed)", {"tolerances": "loose", "c": 2.5}),
    "standard_c35": ("standard with c = 3.5 U (the viscous Taylor-Green case's)", {"tolerances": "loose", "c": 3.5}),
    "standard_c5": ("standard with c = 5 U", {"tolerances": "loose", "c": 5.0}),
    "standard_c10": ("standard with c = 10 U (the inviscid cases')", {"tolerances": "loose", "c": 10.0}),
    "standard_c20": ("standard with c = 20 U", {"tolerances": "loose", "c": 20.0}),
    "standard_before": ("the standard until 2026-12-24: no hyperviscosity, the lattice start (cases/taylor_green.toml's; "
                        "Gresho and Taylor-Green at Re = 100 shipped disorder 0.01 then)",
                        {"tolerances": "loose", "hyperviscosity": 0.0, "disorder": 0.0}),
    "filter_fast": ("fast, with filtered targets (2 Shepard passes), no damping",
                    dict(_C10, c=3.5, support=3.5, disorder=0.01, tolerances="loose", filter=2)),
    "regularised": ("shifting A = 2, support 4 dx, disorder 0.01 dx, CFL 1, set explicitly (for the inviscid cases)",
                    {"shifting": 2.0, "support": 4.0, "disorder": 0.01, "cfl": 1.0}),
    "regularised_damped": ("regularised, with the closure damping tau = 0.2 h / c",
                           {"shifting": 2.0, "support": 4.0, "disorder": 0.01, "cfl": 1.0, "damping": 0.2}),
    "regularised_damped_filter": ("regularised_damped, with filtered targets (2 Shepard passes)",
                                  {"shifting": 2.0, "support": 4.0, "disorder": 0.01, "cfl": 1.0, "damping": 0.2,
                                   "filter": 2}),
    "regularised_length": ("regularised with the shift length fixed at 0.0625 m, the support radius at 64^2 "
                           "(A = 1, 2, 4 at 32^2, 64^2, 128^2 in the support's units)",
                           {"shifting": 2.0, "support": 4.0, "disorder": 0.01, "cfl": 1.0, "shift_length": 0.0625}),
    "regularised_length2": ("regularised with the shift length fixed at 0.125 m (A = 2, 4, 8 at 32^2, 64^2, 128^2)",
                            {"shifting": 2.0, "support": 4.0, "disorder": 0.01, "cfl": 1.0, "shift_length": 0.125}),
    "plain": ("the model without regularisation (support 3 dx, no disorder, CFL 0.25: cases/taylor_green.toml's "
              "Lagrangian model)", {"shifting": 0.0, "support": 3.0, "disorder": 0.0, "cfl": 0.25}),
    "shifted_3dx": ("plain with shifting A = 2 (the first regularised configuration, 2026-12-13)",
                    {"shifting": 2.0, "support": 3.0, "disorder": 0.0, "cfl": 0.25}),
    "regularised_cfl05": ("regularised at CFL 0.5", {"shifting": 2.0, "support": 4.0, "disorder": 0.01, "cfl": 0.5}),
    "c4": ("disorder, with Wendland C4", dict(_C10, support=4.0, disorder=0.01, kernel="wendland_c4")),
    "tensile": ("disorder, with delta+-SPH's anti-pairing term R = 0.2",
                dict(_C10, support=4.0, disorder=0.01, tensile=0.2)),
    "filter": ("disorder, with filtered targets (2 Shepard passes)", dict(_C10, support=4.0, disorder=0.01, filter=2)),
    "transport": ("disorder, with the transport velocity p_b = rho0 c^2 and its stress term instead of shifting, "
                  "CFL 0.5", dict(_C10, support=4.0, disorder=0.01, shifting=0.0, transport=1.0, cfl=0.5)),
    "transport_nostress": ("transport without the stress term",
                           dict(_C10, support=4.0, disorder=0.01, shifting=0.0, transport=1.0,
                                transport_stress=False, cfl=0.5)),
    "none": ("disorder, without regularisation, CFL 0.5", dict(_C10, support=4.0, disorder=0.01, shifting=0.0, cfl=0.5)),
}

# knobs every candidate pins unless it sets them (a case file that ships them would
# otherwise change the older candidates)
PINNED = {"damping": 0.0, "filter": 0, "shift_length": 0.0, "shift_energy": "free"}


# candidates that are the case as shipped: their numerics come from the defaults, not PINNED
SHIPPED = ("standard", "standard_defaults", "standard_filter", "standard_support3", "standard_neutral",
           "standard_lattice", "standard_nohyper", "standard_disorder10", "standard_solenoidal", "standard_hyper4",
           "standard_before",
           "standard_c25", "standard_c35", "standard_c5", "standard_c10", "standard_c20")


def knobs_of(cand, n):
    """The study knobs of candidate `cand` at n particles per side."""
    return dict({} if cand in SHIPPED else PINNED, **CANDIDATES[cand][1], resolution=n)


COLUMNS = ("speed_L1", "velocity_L2", "velocity_L2_rough", "pressure_L2", "ke_ratio", "energy_drift", "momentum_error", "wall_s")


def run(case, resolutions, candidates, t_end, only_at):
    from parsph.case import find_case
    from parsph.studies.study import outcome, run_point
    path = find_case(case)
    base = tomllib.loads(pathlib.Path(path).read_text())
    name = pathlib.Path(path).stem
    rows = []
    for n in resolutions:
        for cand in candidates:
            if n in only_at and cand not in only_at[n]:
                continue
            knobs = knobs_of(cand, n)
            row = run_point(base, name, knobs, 1, t_end, None)
            row["outcome"] = outcome(row)
            row["candidate"] = cand
            rows.append(row)
            print({k: (float(f"{v:.4g}") if isinstance(v, float) else v) for k, v in row.items()
                   if k in ("candidate", "resolution", "outcome", *COLUMNS)}, flush=True)
    return rows


def orders(rows, cand, key="speed_L1"):
    """Observed orders log2(e(n)/e(2n))-style between successive resolutions of a candidate."""
    pts = sorted((r["resolution"], r[key]) for r in rows if r["candidate"] == cand and isinstance(r.get(key), float))
    return [np.log(e0 / e1) / np.log(n1 / n0) for (n0, e0), (n1, e1) in zip(pts, pts[1:])]


def table(rows, candidates, resolutions, key="speed_L1"):
    name = {"speed_L1": "L1", "velocity_L2": "velocity L2"}.get(key, key)
    head = ["candidate", "what it is"] + [f"{name} {n}²" for n in resolutions] + ["orders"] + \
        [f"E_k/E_k,exact {n}²" for n in resolutions] + ["pressure L2 (finest)", "momentum error (max)", "wall [s] (finest)"]
    rough = key == "velocity_L2" and any(isinstance(r.get("velocity_L2_rough"), float) for r in rows)
    if rough:
        head.insert(len(resolutions) + 3, "of it below 4 dx (finest)")
    out = []
    for cand in candidates:
        sel = {r["resolution"]: r for r in rows if r["candidate"] == cand}
        if not sel:
            continue
        finest = sel[max(sel)]

        def cell(n, k, fmt):
            r = sel.get(n)
            if r is None:
                return "–"
            return fmt.format(r[k]) if isinstance(r.get(k), float) else r.get("outcome", "?")
        out.append([cand, CANDIDATES[cand][0]] + [cell(n, key, "{:.4f}") for n in resolutions]
                   + [", ".join(f"{o:+.2f}" for o in orders(rows, cand, key)) or "–"]
                   + ([f"{finest['velocity_L2_rough']:.4f}" if isinstance(finest.get("velocity_L2_rough"), float) else "–"]
                      if rough else [])
                   + [cell(n, "ke_ratio", "{:.3f}") for n in resolutions]
                   + [f"{finest['pressure_L2']:.3g}" if isinstance(finest.get("pressure_L2"), float) else "–",
                      f"{max(r.get('momentum_error', 0.0) for r in sel.values() if isinstance(r.get('momentum_error'), float)):.1e}"
                      if any(isinstance(r.get("momentum_error"), float) for r in sel.values()) else "–",
                      f"{finest['wall_s']:.0f}"])
    from parsph.reporting import table as md
    return md(head, out)


def figure(rows, candidates, png, title, key="speed_L1"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for cand in candidates:
        pts = sorted((r["resolution"], r.get(key), r.get("ke_ratio")) for r in rows if r["candidate"] == cand
                     and isinstance(r.get(key), float))
        if not pts:
            continue
        n, e, k = zip(*pts)
        style = "o-" if cand in ("fast", "before") else ".--"
        ax[0].plot(n, e, style, label=cand)
        ax[1].plot(n, k, style, label=cand)
    for a in ax:
        a.set_xscale("log")
        a.set_xlabel("particles per side")
    ax[0].set_yscale("log")
    ax[0].set_ylabel({"speed_L1": "PySPH's L1 of |v|"}.get(key, key) + " at t_end")
    ax[1].axhline(1.0, c="0.5", lw=0.8)
    ax[1].set_ylabel("E_k / E_k,exact at t_end")
    ax[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main(argv=None):
    import sys
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--case", default="taylor_green_re100")
    ap.add_argument("--resolutions", type=int, nargs="+", default=[25, 50, 100])
    ap.add_argument("--candidates", default=",".join(CANDIDATES))
    ap.add_argument("--only-at", action="append", default=[], metavar="N=cand1,cand2")
    ap.add_argument("--t-end", type=float, default=None, help="default: the case's t_end")
    ap.add_argument("--error", default="speed_L1", help="the error of the table and figure: speed_L1 or velocity_L2")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--png", default=None)
    ap.add_argument("--markdown", default=None)
    ap.add_argument("--tag", default="", help="names the generated block of --markdown (several cases in one file)")
    ap.add_argument("--replot", default=None, metavar="CSV", help="no runs: table and figure from an earlier --csv")
    ap.add_argument("--merge", action="store_true", help="keep the rows of the existing --csv that this run does "
                    "not measure again (other candidates or resolutions)")
    args = ap.parse_args(argv)
    cands = args.candidates.split(",")
    bad = [c for c in cands if c not in CANDIDATES]
    if bad:
        raise SystemExit(f"unknown candidate(s) {', '.join(bad)}: allowed {', '.join(CANDIDATES)}")
    if args.replot:
        from parsph.reporting import read_csv
        rows = read_csv(args.replot, floats=COLUMNS)
    else:
        only = {int(k): v.split(",") for k, _, v in (s.partition("=") for s in args.only_at)}
        rows = run(args.case, args.resolutions, cands, args.t_end, only)
        if args.csv:
            from parsph.reporting import read_csv, write_csv
            if args.merge and pathlib.Path(args.csv).exists():
                again = {(r["candidate"], int(r["resolution"])) for r in rows}
                rows = [r for r in read_csv(args.csv) if (r["candidate"], int(r["resolution"])) not in again] + rows
            write_csv(args.csv, rows)
    text = table(rows, cands, args.resolutions, args.error)
    print(text)
    if args.png:
        until = f"t = {args.t_end:g}" if args.t_end else "its t_end"
        figure(rows, cands, args.png, f"{args.case} to {until}: error and decay against resolution",
               args.error)
    if args.markdown:
        from parsph.reporting import write_generated
        write_generated(args.markdown, f"CONVERGENCE {args.tag}" if args.tag else "CONVERGENCE", text,
                        "python -m parsph.benchmarks.convergence " + " ".join(argv or sys.argv[1:]))
    return rows


if __name__ == "__main__":
    main()
