"""The Taylor-Green family side by side with PySPH: Re = 100, 400, 1000, 10^4 and inviscid,
each at several resolutions, parsph's shipped formulation beside PySPH 1.0b2's schemes, in one
invocation (every run on one core, one after another; parsph.benchmarks.pysph_compare runs each).

    python -m parsph.benchmarks.tg_matrix --pysph pysph-env/bin/pysph [--re 100 400 1000 10000 inf]
        [--nx 25 50 100] [--schemes edac,sisph] [--variant standard] [--csv FILE] [--merge]
        [--png FILE] [--markdown FILE] [--replot CSV]

parsph runs cases/taylor_green_re100.toml with only the viscosity changed (nu = 1/Re; the
formulation of `--variant`, a candidate of parsph.benchmarks.convergence, is the shipped one
by default); PySPH runs `pysph run taylor_green --re R --nx N --scheme S`. To t = 2, the
inviscid flow to t = 1. The error is PySPH's L1 of |v| (parsph.exact.speed_l1), E_k/E_k,exact
the kinetic energy against the exact decay at the end, wall the time loop's.
"""
import argparse
import math

from parsph.benchmarks.pysph_compare import run_parsph, run_pysph

FLOATS = ("re", "dt", "wall_s", "speed_L1", "ke_ratio", "pressure_L1", "pressure_L2")


def t_end_of(re):
    return 1.0 if math.isinf(re) else 2.0


def run(args):
    rows = []
    for re in args.re:
        for nx in args.nx:
            if args.pysph:
                for scheme in args.schemes.split(","):
                    rows.append(run_pysph(args.pysph, nx, scheme, t_end_of(re), re) | {"re": re})
                    print(rows[-1], flush=True)
            rows.append(run_parsph(nx, args.variant, t_end_of(re), re) | {"re": re})
            print(rows[-1], flush=True)
    return rows


def re_label(re):
    return "inviscid" if math.isinf(float(re)) else f"{float(re):g}"


def markdown(rows):
    from parsph.reporting import table
    keys = sorted({(float(r["re"]), r["code"], r["scheme"]) for r in rows})
    nxs = sorted({int(r["resolution"]) for r in rows})
    body = []
    for re, code, scheme in keys:
        sel = {int(r["resolution"]): r for r in rows if (float(r["re"]), r["code"], r["scheme"]) == (re, code, scheme)}
        body.append([re_label(re), code, scheme]
                    + [f"{sel[n]['speed_L1']:.4f}" if n in sel and "speed_L1" in sel[n] else
                       (str(sel[n].get("error", ""))[:40] if n in sel else "") for n in nxs]
                    + [f"{sel[n]['ke_ratio']:.3f}" if n in sel and "ke_ratio" in sel[n] else "" for n in nxs]
                    + [f"{sel[n]['wall_s']:.1f}" if n in sel else "" for n in nxs])
    return table(["Re", "code", "scheme"] + [f"L1 {n}²" for n in nxs] + [f"E_k/E_k,exact {n}²" for n in nxs]
                 + [f"wall [s] {n}²" for n in nxs], body)


def figure(rows, png):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    res = sorted({float(r["re"]) for r in rows})
    fig, axes = plt.subplots(1, len(res), figsize=(3.2 * len(res), 3.4), squeeze=False)
    for ax, re in zip(axes[0], res):
        for key in sorted({(r["code"], r["scheme"]) for r in rows if float(r["re"]) == re}):
            sel = sorted((r for r in rows if float(r["re"]) == re and (r["code"], r["scheme"]) == key and "speed_L1" in r),
                         key=lambda r: int(r["resolution"]))
            style = "o-" if key[0] == "parsph" else ("k^-" if key[1] == "EDAC" else "ks--")
            ax.plot([int(r["resolution"]) for r in sel], [r["speed_L1"] for r in sel], style, label=f"{key[0]} {key[1]}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"Re = {re_label(re)}", fontsize=9)
        ax.set_xlabel("particles per side")
    axes[0][0].set_ylabel("L1 of |v| (PySPH's measure)")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pysph", default=None, help="the pysph command of a PySPH install (skip PySPH without)")
    ap.add_argument("--re", type=float, nargs="+", default=[100.0, 400.0, 1000.0, 1e4, math.inf])
    ap.add_argument("--nx", type=int, nargs="+", default=[25, 50, 100])
    ap.add_argument("--schemes", default="edac,sisph")
    ap.add_argument("--variant", default="standard", help="parsph's formulation: a candidate of "
                    "parsph.benchmarks.convergence (standard: the shipped one)")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--merge", action="store_true", help="keep the rows of the existing --csv at other (Re, n), "
                    "and of a code this run does not run (parsph's rows alone without --pysph)")
    ap.add_argument("--png", default=None)
    ap.add_argument("--markdown", default=None, help="write the table between the TG MATRIX markers of this file")
    ap.add_argument("--replot", default=None, metavar="CSV", help="no runs: table and figure from an earlier --csv")
    args = ap.parse_args(argv)
    from parsph.reporting import publish, read_csv
    if args.replot:
        rows = read_csv(args.replot, floats=FLOATS)
        csv_path = None
    else:
        rows = run(args)
        csv_path = args.csv
        if args.csv and args.merge:
            import os
            if os.path.exists(args.csv):
                # a run without --pysph replaces parsph's rows only
                again = {(float(r["re"]), int(r["resolution"])) for r in rows}
                codes = {r["code"] for r in rows}
                rows = [r for r in read_csv(args.csv, floats=FLOATS) if r["code"] not in codes
                        or (float(r["re"]), int(r["resolution"])) not in again] + rows
                rows.sort(key=lambda r: (float(r["re"]), int(r["resolution"]), r["code"] != "PySPH"))
    publish(markdown(rows), rows, csv_path, args.markdown, "TG MATRIX", "parsph.benchmarks.tg_matrix", argv,
            render=f"--replot {args.replot or args.csv}" + (f" --png {args.png}" if args.png else "")
            + (f" --markdown {args.markdown}" if args.markdown else ""))
    if args.png:
        figure(rows, args.png)
    return rows


if __name__ == "__main__":
    main()
