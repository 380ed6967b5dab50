"""What a step of a bounded scene costs, phase by phase, before and after a change, one
invocation (issue 37, item 2).

    python -m parsph.benchmarks.step_cost [--scenes dam_break_buchner dam_break_2d]
           [--steps 1200 660] [--baseline DIR] [--variants "" "-pressure_volume_rtol 0" ...] [--repeats K]
           [--csv FILE] [--markdown FILE] [--marker STEP_COST] [--replot CSV]

Each scene is the shipped case as it is (cases/<scene>.toml, one rank), run for its number of
steps with each variant's extra command-line arguments ("" is the defaults) and, with
--baseline DIR, once more from the parsph checkout in DIR (e.g. `git worktree add DIR
<commit>`: the code before the change); with --repeats K the runs of a scene go round-robin K
times and each variant keeps its fastest. Per run: the time loop per step (ms, from its
particle-steps per second), the parsph phases and PETSc events per step from -log_view (ms),
Newton and KSP iterations per step, the closure's fresh AMG set-ups (where the checkout reports
them). Each checkout runs 2 steps first, untimed (numba's cache). The runs of a scene follow
one another; this machine's timings move by 10-20 % between runs, the iterations do not.
"""
import argparse
import pathlib
import shlex

from parsph.benchmarks.runner import ROOT, best_of, flat, run
from parsph.reporting import publish, read_csv, table

PHASES = (("closure", "closure"), ("SNESSolve", "SNES"), ("KSPSolve", "KSP"), ("jacobian", "Jacobian"),
          ("forces", "forces"), ("surface", "surface"), ("pairs", "pairs"), ("redistribute", "redistribute"))


def measure(scenes, steps, variants, baseline=None, repeats=1):
    """CSV rows: one per scene and variant (and the baseline's); with repeats > 1 the runs of
    a scene go round-robin `repeats` times and each keeps its fastest (rate_min the slowest's)."""
    rows = []
    for scene, n in zip(scenes, steps):
        text = (ROOT / "cases" / f"{scene}.toml").read_text()
        runs = [(v or "defaults", shlex.split(v), None) for v in variants]
        if baseline:
            runs.insert(0, (f"baseline ({pathlib.Path(baseline).name})", [], str(pathlib.Path(baseline).resolve())))
        for tree in {t for _, _, t in runs}:
            run(text, ranks=1, steps=2, tree=tree)      # numba's cache filled: no compilation timed
        got = {label: [] for label, _, _ in runs}
        for _ in range(repeats):
            for label, args, tree in runs:
                res = run(text, ranks=1, steps=n, args=args, tree=tree)
                got[label].append(res)
                print(f"{scene} {label}: {res.get('rate', res.get('error'))}", flush=True)
        rows += [flat(best_of(got[label]), scene=scene, variant=label) for label, _, _ in runs]
    return rows


def _per_100(count, steps):
    """count per 100 steps as text; "" where the checkout did not report it."""
    return "" if count in (None, "") else f"{100 * float(count) / float(steps):.0f}"


def render(rows):
    head = (["scene", "variant", "particles", "steps", "ms per step"] + [f"{h} [ms]" for _, h in PHASES] +
            ["Newton / KSP per step", "AMG set-ups per 100 steps"])
    out = []
    for r in rows:
        if r.get("error"):
            out.append([r["scene"], r["variant"], "", r["steps"], r["error"]] + [""] * (len(PHASES) + 2))
            continue
        N, rate = float(r["N"]), float(r["rate"])
        out.append([r["scene"], r["variant"], int(float(r["N"])), r["steps"], f"{1e3 * N / rate:.1f}"] +
                   [f"{1e3 * float(r[f'phase_{k}']):.2f}" if r.get(f"phase_{k}") not in (None, "") else ""
                    for k, _ in PHASES] +
                   [f"{float(r['newton']):.2f} / {float(r['ksp']):.1f}", _per_100(r.get("amg_setups"), r["steps"])])
    return table(head, out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", nargs="+", default=["dam_break_buchner", "dam_break_2d"])
    ap.add_argument("--steps", nargs="+", type=int, default=[1200, 660], help="steps per scene")
    ap.add_argument("--variants", nargs="+", default=["-pressure_volume_rtol 0", ""],
                    help="extra command-line arguments per run (\"\": the defaults)")
    ap.add_argument("--baseline", default=None, metavar="DIR", help="a parsph checkout to run first")
    ap.add_argument("--repeats", type=int, default=1, help="runs per variant, round-robin; the fastest kept")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--markdown", default=None)
    ap.add_argument("--marker", default="STEP_COST")
    ap.add_argument("--replot", default=None, metavar="CSV")
    args = ap.parse_args(argv)
    if args.replot:
        rows = read_csv(args.replot)
        render_args = f"--replot {args.replot}"
    else:
        if len(args.steps) != len(args.scenes):
            ap.error("--steps needs one number per scene")
        rows = measure(args.scenes, args.steps, args.variants, args.baseline, args.repeats)
        render_args = f"--replot {args.csv}"
    publish(render(rows), rows, None if args.replot else args.csv, args.markdown, args.marker,
            "parsph.benchmarks.step_cost", argv, render=render_args + (f" --markdown {args.markdown} --marker "
                                                                     f"{args.marker}" if args.markdown else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
