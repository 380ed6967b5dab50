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

FLOATS = ("re", "dt", "wall_s", "speed_L1", "ke_ratio", "pressure_L1", "pressure_L2", "ke_ratio_max", "ke_ratio_min")


MATRIX_FROM = 25       # issue 35's matrix is 25² ... 200²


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


def front(rows):
    """[(L1, wall s)] of one code's runs at one Re, resolution ascending, keeping a run only
    when its L1 is below every coarser run's (a finer run that is less accurate buys nothing)."""
    out = []
    for r in sorted((r for r in rows if "speed_L1" in r and r["speed_L1"] == r["speed_L1"]),
                    key=lambda r: int(r["resolution"])):
        if not out or r["speed_L1"] < out[-1][0]:
            out.append((float(r["speed_L1"]), float(r["wall_s"])))
    return out


def time_at(points, error):
    """The wall time at which a front reaches L1 = error, interpolated on log-log axes between
    its runs; None outside the errors it measured (no extrapolation)."""
    for (e0, t0), (e1, t1) in zip(points, points[1:]):
        if e1 <= error <= e0:
            f = math.log(e0 / error) / math.log(e0 / e1) if e0 > e1 else 0.0
            return t0 * (t1 / t0) ** f
    return points[0][1] if len(points) == 1 and points[0][0] == error else None


def equal_error_ratio(rows, re, finest=False):
    """(ratio, L1, scheme): the largest over the errors both sides measured of parsph's wall time
    over the fastest PySPH scheme's at that L1 (each side's time interpolated on its own front,
    the errors tried: every run's L1 of either side); finest: the ratio at the smallest such L1
    instead; None without a common range."""
    sel = [r for r in rows if float(r["re"]) == float(re)]
    mine = front([r for r in sel if r["code"] == "parsph"])
    theirs = {s: front([r for r in sel if r["code"] == "PySPH" and r["scheme"] == s])
              for s in sorted({r["scheme"] for r in sel if r["code"] == "PySPH"})}
    worst = None
    for error in sorted({e for e, _ in mine} | {e for f in theirs.values() for e, _ in f}):
        tp = time_at(mine, error)
        ts = {s: time_at(f, error) for s, f in theirs.items()}
        ts = {s: t for s, t in ts.items() if t is not None}
        if tp is None or not ts:
            continue
        s = min(ts, key=ts.get)
        if finest:
            return (tp / ts[s], error, s)
        if worst is None or tp / ts[s] > worst[0]:
            worst = (tp / ts[s], error, s)
    return worst


def summary(rows):
    """The matrix's targets (issue 35) as rows of quantity, value, where: the error targets over
    the issue's resolutions (MATRIX_FROM² up); coarser runs only widen the errors the
    time-to-solution comparison can use."""
    mine = [r for r in rows if r["code"] == "parsph" and "speed_L1" in r and int(r["resolution"]) >= MATRIX_FROM]
    out = []
    fine = [r for r in mine if int(r["resolution"]) >= 50]
    def ke(r, k):
        """E_k/E_k,exact over the run (k: ke_ratio_max or _min), the end's where a row lacks it."""
        v = r.get(k, float("nan"))
        return v if v == v else r["ke_ratio"]
    if fine:
        hi = max(fine, key=lambda r: ke(r, "ke_ratio_max"))
        lo = min(fine, key=lambda r: ke(r, "ke_ratio_min"))
        out.append({"quantity": "ke_ratio_max", "value": ke(hi, "ke_ratio_max"),
                    "where": f"Re {re_label(hi['re'])}, {int(hi['resolution'])}²"})
        out.append({"quantity": "ke_ratio_min", "value": ke(lo, "ke_ratio_min"),
                    "where": f"Re {re_label(lo['re'])}, {int(lo['resolution'])}²"})
    edac = {(float(r["re"]), int(r["resolution"])): r["speed_L1"] for r in rows
            if r["code"] == "PySPH" and r["scheme"] == "EDAC" and "speed_L1" in r}
    pairs = [(r["speed_L1"] / edac[(float(r["re"]), int(r["resolution"]))], r) for r in mine
             if (float(r["re"]), int(r["resolution"])) in edac]
    if pairs:
        q, r = max(pairs, key=lambda p: p[0])
        out.append({"quantity": "L1_over_EDAC_max", "value": q,
                    "where": f"Re {re_label(r['re'])}, {int(r['resolution'])}² (of {len(pairs)} pairs)"})
    rises = []
    for re in sorted({float(r["re"]) for r in mine}):
        seq = sorted((r for r in mine if float(r["re"]) == re), key=lambda r: int(r["resolution"]))
        rises += [f"Re {re_label(re)} {int(a['resolution'])}²→{int(b['resolution'])}²" for a, b in zip(seq, seq[1:])
                  if b["speed_L1"] >= a["speed_L1"]]
    out.append({"quantity": "L1_rises", "value": float(len(rises)), "where": "; ".join(rises) or "none"})
    for re in (100.0, 1000.0):
        w, f = equal_error_ratio(rows, re), equal_error_ratio(rows, re, finest=True)
        out.append({"quantity": f"time_at_equal_L1_re{int(re)}", "value": w[0] if w else float("nan"),
                    "where": f"at L1 {w[1]:.4g} against {w[2]} (the largest ratio over the common errors; "
                    f"at the smallest, L1 {f[1]:.4g}: {f[0]:.3g} against {f[2]})" if w
                    else "no error both codes measured: no common range of their refinements"})
    return out


def summary_markdown(rows):
    from parsph.reporting import table
    return table(["quantity", "value", "where"], [[s["quantity"], f"{s['value']:.3g}", s["where"]] for s in summary(rows)])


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
    ap.add_argument("--summary", default=None, metavar="CSV", help="write the matrix's targets (worst E_k ratio at "
                    "N >= 50, worst L1 over EDAC's, L1 rises, time at equal L1) to this CSV (docs/status.md reads it)")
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
    publish(markdown(rows) + "\n\n" + summary_markdown(rows), rows, csv_path, args.markdown, "TG MATRIX",
            "parsph.benchmarks.tg_matrix", argv,
            render=f"--replot {args.replot or args.csv}" + (f" --png {args.png}" if args.png else "")
            + (f" --markdown {args.markdown}" if args.markdown else ""))
    if args.summary:
        from parsph.reporting import write_csv
        write_csv(args.summary, summary(rows), argv)
    if args.png:
        figure(rows, args.png)
    return rows


if __name__ == "__main__":
    main()
