"""Time to solution, parsph beside PySPH 1.0b2 on every scene both run (issue 37, item 4):
one table and one figure of wall time against each scene's own error measure, from the CSVs
the scene benchmarks write (each of them runs both codes in one invocation, one after
another, one core each unless the table says otherwise):

    python -m parsph.benchmarks.time_to_solution [--run --pysph pysph-env/bin/pysph]
        [--csv docs/performance/time_to_solution.csv] [--png FILE] [--markdown docs/performance.md]

--run first runs every scene's benchmark (SCENES' commands, one after another: hours), then
renders; without it the table is rendered from the CSVs as they are. Per scene and code: the
runs' resolutions, wall times (the codes' own time loops: PySPH's "Run took", parsph's
wall_s as its benchmark records it, start-up and compilation outside both), steps and error;
the ratio of parsph's wall time over the fastest PySPH scheme's at the same resolution; and the
ratio at equal error, each code's wall time interpolated on log-log axes along its own
refinement (only runs more accurate than every coarser one count; no extrapolation) at the
errors both measured, the largest such ratio; where the ranges do not overlap, a bound at the
worse of the two best errors (bound_ratio: "≤" where parsph is the more accurate, "≥" where
the peer is).
"""
import argparse
import math

# scene -> where its rows are, how a run is told apart, its error measure and the command
# that writes the CSV (docs/validation.md, docs/accuracy-convergence.md)
SCENES = {
    "taylor_green_re100": {
        "csv": ["docs/accuracy/pysph_compare.csv"], "resolution": "resolution", "error": "speed_L1",
        "label": "L1 of \\|v\\| at t = 2", "n": lambda r: f"{int(r['resolution'])}²",
        "command": "python -m parsph.benchmarks.pysph_compare --pysph {pysph} --csv docs/accuracy/pysph_compare.csv"},
    "dam_break_2d": {
        "csv": ["docs/validation/dam_break_convergence.csv", "docs/validation/dam_break_convergence_edac.csv"],
        "resolution": "n", "error": "front_rms_MM", "label": "front RMS vs Martin & Moyce",
        "n": lambda r: f"a/{int(r['n'])}",
        "command": "python -m parsph.benchmarks.dambreak_convergence --n 20 40 80 --pysph {pysph} "
                   "--csv docs/validation/dam_break_convergence.csv --series docs/validation/dam_break_convergence_series.csv"},
    "dam_break_buchner": {
        "csv": ["docs/validation/buchner_37_reuse.csv"], "resolution": "dx", "error": "rms_2_7", "label": "P1 RMS, T = 2-7",
        "n": lambda r: f"H/{round(1.0 / float(r['dx']))}", "fine_first": True,
        "command": "python -m parsph.benchmarks.buchner --dx 0.04 0.02 --pysph {pysph} "
                   "--csv docs/validation/buchner_37_reuse.csv --series docs/validation/buchner_37_reuse_series.csv"},
    "sloshing_2d": {
        "csv": ["docs/validation/sloshing.csv"], "resolution": "dx", "error": "rms", "label": "elevation RMS [m]",
        "n": lambda r: f"1.73/{round(1.73 / float(r['dx']))}", "fine_first": True,
        "command": "python -m parsph.benchmarks.sloshing --n 43 86 --t-end 10 --every 10 --pysph {pysph} "
                   "--csv docs/validation/sloshing.csv --series docs/validation/sloshing_series.csv"},
    "dam_break_lobovsky_3d": {
        "csv": ["docs/validation/lobovsky_37_reuse.csv"], "resolution": "dx", "error": "rms_2_7", "label": "p1 RMS, T = 2-7",
        "where": {"sensor": "p1"}, "exclude_schemes": ("C0, 2 ranks, walls = extrapolated",),
        "n": lambda r: f"H/{round(0.3 / float(r['dx']))}", "fine_first": True,
        "command": "python -m parsph.benchmarks.lobovsky --dx 0.025 --ranks 2 --T-end 4 --pysph {pysph} "
                   "--csv docs/validation/lobovsky_37_reuse.csv --series docs/validation/lobovsky_37_reuse_series.csv"},
}
COLUMNS = ("scene", "code", "scheme", "resolution", "N", "steps", "wall_s", "error", "error_name")


def front(points):
    """[(error, wall s)] of one code's runs (points: (fineness, error, wall), any order), the
    coarsest first, keeping a run only when its error is below every coarser run's (a finer run
    that is less accurate buys nothing)."""
    out = []
    for _, e, t in sorted(points):
        if e == e and (not out or e < out[-1][0]):
            out.append((float(e), float(t)))
    return out


def time_at(points, error):
    """The wall time at which a front [(error, wall)] reaches `error`, interpolated on log-log
    axes between its runs; None outside the errors it measured (no extrapolation)."""
    for (e0, t0), (e1, t1) in zip(points, points[1:]):
        if e1 <= error <= e0:
            f = math.log(e0 / error) / math.log(e0 / e1) if e0 > e1 else 0.0
            return t0 * (t1 / t0) ** f
    return points[0][1] if len(points) == 1 and points[0][0] == error else None


def equal_error_ratio(mine, theirs):
    """(ratio, error, scheme): the largest over the errors both sides measured of parsph's time
    over the fastest peer scheme's there (mine: a front; theirs: {scheme: front}); None
    without a common error."""
    worst = None
    for error in sorted({e for e, _ in mine} | {e for f in theirs.values() for e, _ in f}):
        tp = time_at(mine, error)
        ts = {s: t for s, t in ((s, time_at(f, error)) for s, f in theirs.items()) if t is not None}
        if tp is None or not ts:
            continue
        s = min(ts, key=ts.get)
        if worst is None or tp / ts[s] > worst[0]:
            worst = (tp / ts[s], error, s)
    return worst


def bound_ratio(mine, peers):
    """Without a common error: (ratio, error, scheme, sign) at e*, the worse of the two codes'
    best errors: parsph's fastest run at least that accurate over the fastest such peer run.
    sign "≤" when parsph is the more accurate (it reaches e* by then, the peer not before its
    best run), "≥" when the peer is (parsph's best run over a peer run at least as accurate).
    mine, peers: rows of scene_rows; None if either side is empty."""
    if not mine or not peers:
        return None
    e_p, e_s = min(r["error"] for r in mine), min(r["error"] for r in peers)
    e = max(e_p, e_s)
    tp = min(r["wall_s"] for r in mine if r["error"] <= e)
    best = min((r for r in peers if r["error"] <= e), key=lambda r: r["wall_s"])
    return (tp / best["wall_s"], e, best["scheme"], "≤" if e_p <= e_s else "≥")


def scene_rows(root, scene):
    """The scene's runs as rows of COLUMNS (failed runs left out), from its CSVs."""
    from parsph.reporting import read_csv
    spec = SCENES[scene]
    out = []
    for path in spec["csv"]:
        if not (root / path).exists():
            continue
        for r in read_csv(root / path):
            if any(str(r.get(k)) != v for k, v in spec.get("where", {}).items()) or \
                    r.get("scheme") in spec.get("exclude_schemes", ()):
                continue
            err, wall = r.get(spec["error"]), r.get("wall_s")
            if r.get("error") or err in (None, "") or wall in (None, ""):
                continue
            res = float(r[spec["resolution"]])
            out.append({"scene": scene, "code": r["code"], "scheme": r["scheme"], "resolution": spec["n"](r),
                        "fineness": 1.0 / res if spec.get("fine_first") else res, "N": r.get("N", ""),
                        "steps": r.get("steps", ""), "wall_s": float(wall), "error": float(err),
                        "error_name": spec["label"]})
    return out


def ratios(rows):
    """Per scene: {"same": (ratio, resolution, scheme) at the coarsest resolution both ran, the
    fastest PySPH scheme there; "equal": equal_error_ratio's; "bound": bound_ratio's when
    there is no common error}."""
    out = {}
    for scene in dict.fromkeys(r["scene"] for r in rows):
        sel = [r for r in rows if r["scene"] == scene]
        mine = [r for r in sel if r["code"] == "parsph"]
        peers = [r for r in sel if r["code"] == "PySPH"]
        same = None
        for r in sorted(mine, key=lambda r: r["fineness"], reverse=True):
            at = [p for p in peers if p["resolution"] == r["resolution"]]
            if at:
                best = min(at, key=lambda p: p["wall_s"])
                same = (r["wall_s"] / best["wall_s"], r["resolution"], best["scheme"])
        theirs = {s: front([(p["fineness"], p["error"], p["wall_s"]) for p in peers if p["scheme"] == s])
                  for s in dict.fromkeys(p["scheme"] for p in peers)}
        equal = equal_error_ratio(front([(r["fineness"], r["error"], r["wall_s"]) for r in mine]), theirs)
        out[scene] = {"same": same, "equal": equal, "bound": None if equal else bound_ratio(mine, peers)}
    return out


def markdown(rows):
    from parsph.reporting import table
    rat = ratios(rows)
    body = []
    for r in rows:
        q = rat[r["scene"]]
        first = r is next(x for x in rows if x["scene"] == r["scene"])
        same = f"{q['same'][0]:.1f} ({q['same'][1]}, {q['same'][2]})" if first and q["same"] else ""
        b = q["bound"]
        equal = (f"{q['equal'][0]:.2g} (at {q['equal'][1]:.3g}, {q['equal'][2]})" if q["equal"] else
                 f"no common error: {b[3]} {b[0]:.2g} (at {b[1]:.3g}, {b[2]})" if b else "") if first else ""
        body.append([r["scene"] if first else "", r["code"], r["scheme"], r["resolution"], str(r["N"]),
                     str(r["steps"]), f"{r['wall_s']:.0f}", f"{r['error']:.3g}", r["error_name"] if first else "",
                     same, equal])
    return table(["scene", "code", "scheme", "resolution", "N", "steps", "wall [s]", "error", "error measure",
                  "parsph / fastest PySPH, same resolution (coarsest both ran)",
                  "parsph / fastest PySPH at equal error (largest)"], body)


def figure(rows, png):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    fig, axes = plt.subplots(1, len(scenes), figsize=(3.6 * len(scenes), 3.4), squeeze=False)
    for ax, scene in zip(axes[0], scenes):
        sel = [r for r in rows if r["scene"] == scene]
        for key in dict.fromkeys((r["code"], r["scheme"]) for r in sel):
            pts = sorted(((r["fineness"], r["wall_s"], r["error"]) for r in sel if (r["code"], r["scheme"]) == key))
            ax.loglog([p[1] for p in pts], [p[2] for p in pts], "o-" if key[0] == "parsph" else "s--",
                      label=f"{key[0]} {key[1]}")
        ax.set_title(scene, fontsize=9)
        ax.set_xlabel("wall time [s]")
        ax.set_ylabel(sel[0]["error_name"].replace("\\", ""), fontsize=8)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=110)


def main(argv=None):
    import pathlib
    import shlex
    import subprocess
    import sys
    from parsph.reporting import publish
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", action="store_true", help="run every scene's benchmark first (hours)")
    ap.add_argument("--pysph", default=None, help="PySPH's pysph command (needed with --run)")
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    ap.add_argument("--root", default=".", help="the directory the CSVs' paths start from (the repository's top)")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--png", default=None)
    ap.add_argument("--markdown", default=None)
    args = ap.parse_args(argv)
    root = pathlib.Path(args.root)
    if args.run:
        if not args.pysph:
            ap.error("--run needs --pysph")
        for scene in args.scenes:
            cmd = shlex.split(SCENES[scene]["command"].format(pysph=args.pysph))
            print("+", " ".join(cmd), flush=True)
            subprocess.run([sys.executable] + cmd[1:], cwd=root, check=True)
    rows = [r for scene in args.scenes for r in scene_rows(root, scene)]
    if args.png and rows:
        figure(rows, args.png)
    # the block's header renders from the CSVs as they are: no --run, and no --csv to write again
    render = " ".join(f"{flag} {value}" for flag, value in (("--png", args.png), ("--markdown", args.markdown)) if value)
    publish(markdown(rows), [{k: r[k] for k in COLUMNS} for r in rows], args.csv, args.markdown, "TIME_TO_SOLUTION",
            "parsph.benchmarks.time_to_solution", argv, render=render)


if __name__ == "__main__":
    main()
