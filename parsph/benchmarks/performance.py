"""Throughput, phase breakdown, memory, the pair-loop limit and parallel scaling of parsph,
measured here and now (a command, not a test: it prints tables and writes CSV + figures).

    python -m parsph.benchmarks.performance [--out docs/performance] [--only throughput,...]
                                            [--steps 20] [--quick]
    python -m parsph.benchmarks.performance --targets docs/performance.md   (tables from the CSVs)

Sections (--only picks some):
  throughput  Taylor-Green 2D at 1e4, 1e5, 1e6 particles and the 3D Taylor-Green vortex at
              1e5, one rank: particle-steps per second, the time of each phase per step
              (from the PETSc events of -log_view), Newton / KSP iterations, peak memory per
              particle;
  pairloop    the machine's pair-loop limit: one minimal compiled pass (out_a = sum_b w_ab
              f_b) over the same pair list, and each step's cost in such passes;
  knobs       the reuse options at 1e5 in 2D: Verlet skin 0 / 0.5 dx, AMG set-up lagged
              over steps, AMG coarsening, numpy instead of numba; speed, iterations and the
              closure's volume error (their accuracy effect);
  history     the optimisations switched on one after the other at 1e5 in 2D, from numpy
              loops with a search and an AMG set-up every step to today's defaults (not in
              the default --only);
  amg         the AMG coarsening, smoother and KSP tolerance variants at 1e5 in 2D and 3D on
              1 and 2 ranks (the 2-rank efficiency's levers; not in the default --only);
  memory      where the bytes go (parsph.benchmarks.memory): the arrays and matrices alive at
              the closure's solution by structure, and the peak resident set, for the 3D
              Taylor-Green vortex at 1e5 and 2D at 1e5 and 1e6 (not with --quick), one rank;
  million     the 3D dam break refined to 1e6 particles (cases/dam_break_3d_1m.toml) on 2
              ranks for --million-steps steps: throughput and peak memory per rank (not in
              the default --only: it takes the machine for most of an hour at 100 steps);
  scaling     strong scaling at 1e5 (1 and 2 ranks; 3 and 4 ranks oversubscribed on this
              2-core machine, labelled: they check the halo traffic, not the speed; 3D at
              46^3 on 1 and 2 ranks) and weak
              scaling at 5e4 particles per rank (1 and 2 ranks).
The 1- and 2-rank runs of scaling and amg are repeated (--repeats, default 3), interleaved,
and the fastest of each kept (rate_min: the slowest): this machine's rates move by 10-20 %.
Every run is `python -m parsph` on a generated case file in a temporary directory; timings
of one invocation are comparable with each other, not across machines or loads.
"""
import argparse
import csv
import pathlib
import subprocess
import time

import numpy as np

from parsph.benchmarks.memory import sections as memory, table as memory_table
from parsph.benchmarks.runner import best_of, case_text, flat, run
from parsph.reporting import (publish, read_csv, read_series, run_failure, table,  # noqa: F401
                                      write_csv, write_generated, write_series)

ROOT = pathlib.Path(__file__).resolve().parents[2]
PHASES = ("pairs", "density", "surface", "closure", "forces", "redistribute", "output")


# -- sections ---------------------------------------------------------------------------------
def throughput(steps, quick, baseline=None, repeats=1):
    """The throughput rows; with `baseline` (another checkout's directory) the 10^5 cases
    also run from there, each right before the same case from here (rows tree=baseline),
    `repeats` times interleaved, the fastest of each tree kept (best_of: rate_min the slowest)."""
    sizes = [("taylor_green", 100), ("taylor_green", 316), ("taylor_green_3d", 46)]
    if not quick:
        sizes.insert(2, ("taylor_green", 1000))
    rows = []
    for base, n in sizes:
        s = max(3, steps // 5) if n >= 1000 else steps
        trees = [("baseline", baseline)] if baseline and n in (316, 46) else []
        times = repeats if trees else 1
        results = {label: [] for label, _ in trees + [("current", None)]}
        for _ in range(times):
            for label, tree in trees + [("current", None)]:
                res = run(case_text(base, 1.0 / n), steps=s, tree=tree)
                results[label].append(res)
                print(f"  {label} {base} {n}: {res.get('rate', res.get('error'))}", flush=True)
        for label, res in results.items():
            rows.append(flat(best_of(res) if times > 1 else res[0], case=base, n_side=n, tree=label))
    return rows


def pairloop(throughput_rows):
    """Time one minimal compiled pass over the pair list of each throughput case."""
    from parsph.core import compiled
    from parsph.core.neighbours import find_pairs
    from parsph.benchmarks.decomposition import synthetic
    rows = []
    for tr in throughput_rows:
        if "rate" not in tr or tr.get("tree", "current") != "current":
            continue
        dim = 3 if tr["case"].endswith("3d") else 2
        x, dx = synthetic(dim, int(tr["n_side"]), jitter=0.0)
        # periodic images would add the ghost rows; the pass over owned rows is what counts
        pairs = find_pairs(x, len(x), 3.0 * dx)
        w, f = np.random.default_rng(0).random(len(pairs)), np.random.default_rng(1).random(len(x))
        compiled.pair_pass(pairs.start, pairs.b, w, f)
        best = min(_timed(lambda: compiled.pair_pass(pairs.start, pairs.b, w, f)) for _ in range(7))
        step = tr["N"] / tr["rate"]
        rows.append({"case": tr["case"], "N": tr["N"], "pairs_per_particle": len(pairs) / len(x),
                     "pass_s": best, "ns_per_pair": best / len(pairs) * 1e9, "step_s": step,
                     "step_in_passes": step / best})
    return rows


def _timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


KNOBS = [
    ("default (numba, skin 0.5 dx, AMG every 10 solves, HMIS)", "", [], {}),
    ("skin 0 (search every step)", "skin = 0.0", [], {}),
    ("skin 1.0 dx", "skin = 1.0", [], {}),
    ("AMG set-up every solve", "", ["-pressure_pc_setup_every", "1"], {}),
    ("AMG set-up every 3 solves", "", ["-pressure_pc_setup_every", "3"], {}),
    ("AMG set-up every 30 solves (skin 1.0 dx)", "skin = 1.0", ["-pressure_pc_setup_every", "30"], {}),
    ("BoomerAMG Falgout (no HMIS / agg)", "", ["-pressure_pc_hypre_boomeramg_coarsen_type", "Falgout",
                                              "-pressure_pc_hypre_boomeramg_interp_type", "classical",
                                              "-pressure_pc_hypre_boomeramg_agg_nl", "0"], {}),
    ("assembled Jacobian", "", ["-pressure_jacobian", "assembled"], {}),
    ("numpy backend", "", [], {"PARSPH_BACKEND": "numpy"}),
]


# the optimisations of docs/performance.md, "What was optimised", switched on one after the
# other from the slowest configuration that the options still reach (the first code's
# closure caches and k-d tree are not options: they are inside the numpy row)
FALGOUT = ["-pressure_pc_hypre_boomeramg_coarsen_type", "Falgout", "-pressure_pc_hypre_boomeramg_interp_type",
           "classical", "-pressure_pc_hypre_boomeramg_agg_nl", "0"]
HISTORY = [
    ("numpy pair loops, search every step, AMG set-up every solve, BoomerAMG Falgout", "skin = 0.0",
     ["-pressure_pc_setup_every", "1"] + FALGOUT, {"PARSPH_BACKEND": "numpy"}),
    ("+ numba pair loops", "skin = 0.0", ["-pressure_pc_setup_every", "1"] + FALGOUT, {}),
    ("+ Verlet skin 0.5 dx (search and ghost planning every ~10 steps)", "", ["-pressure_pc_setup_every", "1"] + FALGOUT,
     {}),
    ("+ AMG set-up reused over 10 solves", "", FALGOUT, {}),
    ("+ BoomerAMG HMIS, ext+i, one aggressive level (today's defaults)", "", [], {}),
]


def _variants(specs, steps, key):
    """One 20-step run at 1e5 in 2D per (label, [kernel] lines, PETSc args, env) of specs;
    rows labelled {key: label}."""
    rows = []
    for label, extra, args, env in specs:
        res = run(case_text("taylor_green", 1.0 / 316, extra), steps=steps, args=args, env=env)
        rows.append(flat(res, **{key: label}))
        print(f"  {label}: {res.get('rate', res.get('error'))}", flush=True)
    return rows


def history(steps):
    return _variants(HISTORY, steps, "change")


def knobs(steps):
    return _variants(KNOBS, steps, "knob")


def _repeated(configs, steps, repeats):
    """best_of over `repeats` runs of each (labels, case text, ranks, args, oversubscribe) of
    configs, the configurations interleaved so that a slow spell of the machine hits all."""
    results = [[] for _ in configs]
    for _ in range(repeats):
        for k, (labels, text, ranks, args, over) in enumerate(configs):
            results[k].append(run(text, ranks=ranks, steps=steps, args=args, oversubscribe=over))
    rows = []
    for (labels, *_), res in zip(configs, results):
        rows.append(flat(best_of(res), **labels))
        rates = ", ".join(f"{r['rate']:.3g}" if "rate" in r else "failed" for r in res)
        print(f"  {', '.join(map(str, labels.values()))}: {rates}", flush=True)
    return rows


def scaling(steps, repeats=3):
    """Strong scaling at 1e5 (1, 2 ranks; 3, 4 oversubscribed, run once), strong scaling in 3D
    at 46^3 (1, 2 ranks) and weak scaling at 5e4 per rank; the 1- and 2-rank runs best of
    `repeats`."""
    tg = case_text("taylor_green", 1.0 / 316)
    tg3 = case_text("taylor_green_3d", 1.0 / 46)
    rows = _repeated([({"kind": "strong", "label": f"{p} rank(s)"}, tg, p, (), False) for p in (1, 2)] +
                     [({"kind": "strong 3D", "label": f"{p} rank(s), 46^3"}, tg3, p, (), False) for p in (1, 2)] +
                     [({"kind": "weak", "label": f"{p} rank(s), {n}^2"}, case_text("taylor_green", 1.0 / n), p, (), False)
                      for p, n in ((1, 224), (2, 316))], steps, repeats)
    over = _repeated([({"kind": "strong", "label": f"{p} rank(s) oversubscribed"}, tg, p, (), True) for p in (3, 4)],
                     steps, 1)
    return rows[:2] + over + rows[2:]


# the levers of the 2-rank efficiency named in docs/performance.md: the AMG smoother and the
# KSP's absolute tolerance (PETSc options on top of the closure's defaults)
FALGOUT_ONLY = ["-pressure_pc_hypre_boomeramg_coarsen_type", "Falgout"]
HMIS_ONLY = ["-pressure_pc_hypre_boomeramg_coarsen_type", "HMIS"]
# (dimension, label, PETSc args); 2D at 316^2, 3D at 46^3
AMG_VARIANTS = [
    (2, "default (2D: Falgout, ext+i, agg_nl 1, hybrid SGS smoother)", []),
    (2, "-pressure_pc_hypre_boomeramg_coarsen_type HMIS (the default before)", HMIS_ONLY),
    (2, "-pressure_pc_hypre_boomeramg_relax_type_all l1scaled-SOR/Jacobi",
     ["-pressure_pc_hypre_boomeramg_relax_type_all", "l1scaled-SOR/Jacobi"]),
    (2, "-pressure_pc_hypre_boomeramg_relax_type_all Chebyshev", ["-pressure_pc_hypre_boomeramg_relax_type_all", "Chebyshev"]),
    (2, "-pressure_ksp_atol 1e-8 (0.3 x the Newton tolerance)", ["-pressure_ksp_atol", "1e-8"]),
    (3, "default (3D: HMIS, ext+i, agg_nl 1)", []),
    (3, "-pressure_pc_hypre_boomeramg_coarsen_type Falgout", FALGOUT_ONLY),
]


def amg(steps, repeats=3):
    """Each AMG_VARIANTS entry on 1 and 2 ranks (2D 10^5, 3D 46^3), best of `repeats`."""
    text = {2: case_text("taylor_green", 1.0 / 316), 3: case_text("taylor_green_3d", 1.0 / 46)}
    return _repeated([({"variant": label, "dim": d, "ranks": p}, text[d], p, args, False)
                      for d, label, args in AMG_VARIANTS for p in (1, 2)], steps, repeats)


def amg_table(rows):
    """Variant, rate (KSP) on 1 and 2 ranks, 2-rank efficiency, the 1-rank AMG costs."""
    body = []
    for d, label, _ in AMG_VARIANTS:
        pick = [next((r for r in rows if r.get("variant") == label and r.get("dim", 2) == d and r.get("ranks") == p
                      and "rate" in r), None) for p in (1, 2)]
        one, two = pick
        body.append([f"{d}D", label] + [f"{r['rate']:.3g} ({r['ksp']:g} its)" if r else "failed" for r in pick] +
                    [f"{two['rate'] / 2 / one['rate']:.2f}" if one and two else ""] +
                    ([f"{one.get('phase_PCSetUp', 0):.3f}", f"{one.get('phase_PCApply', 0) / one['ksp']:.4f}"]
                     if one else ["", ""]))
    return table(["dim", "BoomerAMG / KSP variant", "1 rank", "2 ranks", "efficiency",
                  "PCSetUp s (1 rank)", "PCApply s per iteration (1 rank)"], body)


# -- figures ----------------------------------------------------------------------------------
def figures(out, tp, sc):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ok = [r for r in tp if "rate" in r and r.get("tree", "current") == "current"]
    if ok:
        fig, ax = plt.subplots(figsize=(7, 4))
        labels = [f"{'3D' if r['case'].endswith('3d') else '2D'} N={r['N']:.0e}" for r in ok]
        bottom = np.zeros(len(ok))
        for ph in PHASES:
            v = np.array([r.get(f"phase_{ph}", 0.0) for r in ok]) / np.array([r["N"] for r in ok]) * 1e6
            ax.bar(labels, v, bottom=bottom, label=ph)
            bottom += v
        ax.set_ylabel("microseconds per particle-step")
        ax.set_title("Phase breakdown, one rank")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "phases.png", dpi=110)
        plt.close(fig)
    strong = [r for r in sc if r.get("kind") == "strong" and "rate" in r]
    if strong:
        fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
        P = np.array([r["ranks"] for r in strong])
        rate = np.array([r["rate"] for r in strong])
        ax[0].plot(P, rate / rate[0], "o-", label="measured")
        ax[0].plot(P, np.minimum(P, 2), "k--", label="ideal on 2 cores")
        ax[0].set_xlabel("ranks (3, 4 oversubscribed)")
        ax[0].set_ylabel("speed-up")
        ax[0].legend()
        ax[1].plot(P, [r["halo_kib"] for r in strong], "s-")
        ax[1].set_xlabel("ranks")
        ax[1].set_ylabel("halo KiB sent per step per rank (max)")
        fig.suptitle("Strong scaling, Taylor-Green 2D, 99,856 particles")
        fig.tight_layout()
        fig.savefig(out / "scaling.png", dpi=110)
        plt.close(fig)


def targets(out):
    """The issue-7 and issue-20 targets against the throughput and scaling CSVs in `out` (markdown)."""
    tp = [r for r in read_csv(out / "throughput.csv") if r.get("tree", "current") == "current" and "rate" in r]
    sc = read_csv(out / "scaling.csv")
    r = min((r for r in tp if r.get("case") == "taylor_green"), key=lambda r: abs(r["N"] - 1e5))
    one = next(q for q in sc if q.get("kind") == "strong" and q.get("ranks") == 1)
    two = next(q for q in sc if q.get("kind") == "strong" and q.get("ranks") == 2)
    eff = two["rate"] / 2 / one["rate"]
    rows = [["full C0 step at 10⁵ particles in 2D (pairs, closure with warm start, forces, integration) "
             "≥ 100,000 particle-steps/s per core", f"**{r['rate']:.3g}** (Taylor–Green, N = {r['N']:,}, one rank)",
             "yes" if r["rate"] >= 1e5 else "no"],
            ["2-rank strong-scaling efficiency ≥ 90 %",
             f"**{eff:.2f}** ({one['rate']:.3g} → {two['rate']:.3g} particle-steps/s)", "yes" if eff >= 0.9 else "no"]]
    per = (lambda q: q["peak_mb"] * 1048576.0 / q["N"])
    r3 = next((q for q in tp if q.get("case") == "taylor_green_3d"), None)
    r6 = next((q for q in tp if q.get("case") == "taylor_green" and q["N"] >= 5e5), None)
    if r3 is not None:
        rows.append(["3D memory ≤ 8,000 bytes per particle at 10⁵ (goal 4,000)",
                     f"**{per(r3):,.0f}** (N = {r3['N']:,}, peak resident set)", "yes" if per(r3) <= 8000 else "no"])
        ratio = r["rate"] / r3["rate"]
        rows.append(["a 3D particle-step ≤ 2.5× a 2D one at 10⁵", f"**{ratio:.2f}×** ({r['rate']:.3g} vs "
                     f"{r3['rate']:.3g} particle-steps/s)", "yes" if ratio <= 2.5 else "no"])
    if r6 is not None:
        rows.append(["2D memory ≤ 3,000 bytes per particle at 10⁶ (goal 1,500)",
                     f"**{per(r6):,.0f}** (N = {r6['N']:,})", "yes" if per(r6) <= 3000 else "no"])
    return table(["target", "measured", "met?"], rows)


def _publish(out, markdown, argv):
    """The tables of --targets: the targets, the memory accounting, the AMG variants."""
    publish(targets(out), [], None, markdown, "TARGETS", "parsph.benchmarks.performance", argv)
    for csv_name, marker, make in (("memory.csv", "MEMORY", memory_table), ("amg.csv", "AMG_VARIANTS", amg_table)):
        if (out / csv_name).exists():
            publish(make(read_csv(out / csv_name)), [], None, markdown, marker, "parsph.benchmarks.performance", argv)


def _million(out, args):
    res = run((ROOT / "cases" / "dam_break_3d_1m.toml").read_text(), ranks=2, steps=args.million_steps,
              timeout=6 * 3600)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT)
    rows = [dict(commit=commit.stdout.strip() if commit.returncode == 0 else "", **flat(res, case="dam_break_3d_1m"))]
    # a run takes most of an hour: earlier trees' rows are kept, each with the commit it measured
    # (read as text: a commit hash like 1234e56 is not a number)
    earlier = list(csv.DictReader(open(out / "million.csv"))) if (out / "million.csv").exists() else []
    write_csv(out / "million.csv", earlier + rows)
    print(table(["N", "ranks", "steps", "particle-steps/s", "peak MB per rank", "Newton", "KSP", "wall s"],
                [[r.get("N", ""), 2, r.get("steps", ""), r.get("rate", r.get("error")), r.get("peak_mb", ""),
                  r.get("newton", ""), r.get("ksp", ""), f"{r['wall']:.0f}"] for r in rows]))


def _memory(out, args):
    me = memory(args.steps, args.quick)
    write_csv(out / "memory.csv", me)
    print(memory_table(me))


def _print_scaling(sc):
    """The scaling rows as a table on stdout, efficiency per rank within each kind."""
    base = {k: next((r for r in sc if r.get("kind") == k and "rate" in r), None) for k in {r["kind"] for r in sc}}
    rows = []
    for r in sc:
        if "rate" not in r:
            rows.append([r["kind"], r["label"], r.get("error"), "", "", "", ""])
            continue
        b = base[r["kind"]]
        eff = (r["rate"] / r["ranks"]) / (b["rate"] / b["ranks"])
        rows.append([r["kind"], r["label"], r["N"], f"{r['rate']:.3g}", f"{eff:.2f}",
                     f"{r['ghost_owned']:.3f}", f"{r['halo_kib']:.0f}"])
    print(table(["scaling", "run", "N", "particle-steps/s", "efficiency per rank", "ghost/owned", "halo KiB/step"],
                rows))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--targets", default=None, metavar="MARKDOWN",
                    help="no runs: the targets table from the CSVs in --out, between the TARGETS markers of this file")
    ap.add_argument("--out", default=None, help="default docs/performance (plain), docs/performance/standard")
    ap.add_argument("--formulation", choices=("plain", "standard"), default="plain",
                    help="the workloads' formulation: plain (the Lagrangian model the targets of issues 7 and 20 "
                         "are of) or standard (the shipped cases' standard regularisation)")
    ap.add_argument("--only", default="throughput,pairloop,memory,knobs,scaling")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--quick", action="store_true", help="skip the 1e6 run")
    ap.add_argument("--million-steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3,
                    help="runs per 1- and 2-rank configuration of scaling and amg, and per tree with --baseline (interleaved; the fastest kept)")
    ap.add_argument("--baseline", default=None, metavar="DIR",
                    help="another parsph checkout (e.g. git worktree add /tmp/base <commit>): its throughput at 1e5 "
                         "in 2D and 3D measured beside this one's, in the same invocation")
    args = ap.parse_args(argv)
    from parsph.benchmarks.runner import FORMULATION
    FORMULATION["name"] = args.formulation
    out = pathlib.Path(args.out or ROOT / "docs" / "performance" / ("standard" if args.formulation == "standard" else ""))
    if args.targets:
        _publish(out, args.targets, argv)
        return
    out.mkdir(parents=True, exist_ok=True)
    only = args.only.split(",")
    tp = sc = []
    if "throughput" in only or "pairloop" in only:
        print("throughput", flush=True)
        tp = throughput(args.steps, args.quick, args.baseline, args.repeats if args.baseline else 1)
        write_csv(out / "throughput.csv", tp)
        ok = [r for r in tp if "rate" in r]
        print(table(["tree", "case", "N", "particle-steps/s", "pairs", "density", "closure", "forces", "redistribute",
                     "Newton", "KSP", "MB", "bytes/particle"],
                    [[r.get("tree", ""), r["case"], r["N"], f"{r['rate']:.3g}"] + [f"{r.get('phase_' + ph, 0):.4f}" for ph in
                     ("pairs", "density", "closure", "forces", "redistribute")] +
                     [r.get("newton", ""), r.get("ksp", ""), int(r["peak_mb"]), int(r["peak_mb"] * 2 ** 20 / r["N"])]
                     for r in ok]))
    if "pairloop" in only:
        pl = pairloop(tp)
        write_csv(out / "pairloop.csv", pl)
        print(table(["case", "N", "pairs/particle", "pass (s)", "ns/pair", "step (s)", "step in passes"],
                    [[r["case"], r["N"], f"{r['pairs_per_particle']:.1f}", f"{r['pass_s']:.4f}",
                      f"{r['ns_per_pair']:.2f}", f"{r['step_s']:.3f}", f"{r['step_in_passes']:.0f}"] for r in pl]))
    for name, section in (("memory", _memory), ("million", _million)):
        if name in only:
            print(name, flush=True)
            section(out, args)
    if "knobs" in only:
        print("knobs", flush=True)
        kn = knobs(args.steps)
        write_csv(out / "knobs.csv", kn)
        print(table(["knob", "particle-steps/s", "closure s", "PCSetUp s", "Newton", "KSP", "max |V-V0|/V0"],
                    [[r["knob"], f"{r['rate']:.3g}", f"{r.get('phase_closure', 0):.3f}",
                      f"{r.get('phase_PCSetUp', 0):.3f}", r.get("newton", ""), r.get("ksp", ""),
                      f"{r['max_volume_error']:.2e}"] if "rate" in r else [r["knob"], r.get("error")] + [""] * 5
                     for r in kn]))
    if "history" in only:
        print("history", flush=True)
        hi = history(args.steps)
        write_csv(out / "history.csv", hi)
        print(table(["change", "particle-steps/s", "Newton", "KSP"],
                    [[r["change"], f"{r['rate']:.3g}", r.get("newton", ""), r.get("ksp", "")] if "rate" in r
                     else [r["change"], r.get("error"), "", ""] for r in hi]))
    if "scaling" in only:
        print("scaling", flush=True)
        sc = scaling(args.steps, args.repeats)
        write_csv(out / "scaling.csv", sc)
        _print_scaling(sc)
    if "amg" in only:
        print("amg", flush=True)
        am = amg(args.steps, args.repeats)
        write_csv(out / "amg.csv", am)
        print(amg_table(am))
    figures(out, tp, sc)


if __name__ == "__main__":
    main()
