"""A splash is not a blow-up (issue 36, item 6): the scenes whose fluid leaves through an open
side, run with the defaults on 2 ranks: cases/dam_break_obstacle_2d.toml (a dam break over a
box obstacle, the jets leave through the open top) and tests/cases/splash.toml (a block of 16
particles thrown up out of its tank, `[checks] max_outflow = 0.5`).

    python -m parsph.benchmarks.outflow [--csv FILE] [--markdown FILE] [--replot CSV]

Per run: whether it reached its t_end (and the exit status), the particles and the fraction of
the fluid's mass removed, the energy they took (work_outflow) and what the cut did to the fluid
that stayed (work_outflow_cut), both over the energy that moves (E_k(0) plus the most potential
energy released), the budget's largest |residual| over that scale before the first removal and
over the whole run, and the wall time (docs/theory.md, "Outflow").
"""
import argparse
import csv

from parsph.benchmarks.runner import ROOT

SCENES = {"dam break over an obstacle": ROOT / "cases" / "dam_break_obstacle_2d.toml",
          "block thrown out (splash.toml)": ROOT / "tests" / "cases" / "splash.toml"}
FLOATS = ("t_end", "t_reached", "reached_end", "mass_fraction", "work_outflow", "work_outflow_cut", "budget_before",
          "budget_max", "wall_s")


def run_one(label, ranks=2):
    from parsph.case import load_case
    from parsph.studies.harness import launch
    path = SCENES[label]
    case = load_case(path)
    with launch(path.read_text(), name=path.stem, ranks=ranks, args=["--output-every", "100000"]) as r:
        rows = list(csv.DictReader(open(r.out / "diagnostics.csv"))) if (r.out / "diagnostics.csv").exists() else []
        err = r.proc.stderr.strip().splitlines()[-1][:200] if r.proc.returncode else ""
        if not rows:
            return {"scene": label, "exit": r.proc.returncode, "error": err}
        last = rows[-1]
        first = next((i for i, x in enumerate(rows) if x.get("outflow", "0") != "0"), len(rows))
        # the budget's own scale at the end: E_k(0) plus the most potential energy released
        moved = max(abs(float(x["budget"]) / float(x["budget_relative"])) for x in rows if float(x["budget_relative"]))
        fluid_mass = _fluid_mass(case)
        return {"scene": label, "exit": r.proc.returncode, "error": err, "t_end": case.time.t_end,
                "t_reached": float(last["t"]), "reached_end": int(r.proc.returncode == 0),
                "removed": int(last.get("outflow", 0)), "mass_fraction": float(last.get("outflow_mass", 0.0)) / fluid_mass,
                "work_outflow": float(last.get("work_outflow", 0.0)) / moved,
                "work_outflow_cut": float(last.get("work_outflow_cut", 0.0)) / moved,
                "budget_before": max(abs(float(x["budget_relative"])) for x in rows[:max(first, 1)]),
                "budget_max": max(abs(float(x["budget_relative"])) for x in rows), "wall_s": r.wall}


def _fluid_mass(case):
    from parsph.scene import block_count
    return case.mass * sum(block_count(case, b) for b in case.fluid)


def markdown(rows):
    from parsph.reporting import table
    return table(["scene", "exit", "reached t_end", "t [s]", "removed", "of the fluid's mass", "work_outflow / E moved",
                  "work_outflow_cut / E moved", "max \\|budget\\| before the first removal", "max \\|budget\\|", "wall [s]"],
                 [[r["scene"], r["exit"], "yes" if int(float(r.get("reached_end", 0))) else "no",
                   f"{float(r.get('t_reached', 0)):.3g}", r.get("removed", ""),
                   f"{float(r.get('mass_fraction', 0)):.2%}", f"{float(r.get('work_outflow', 0)):.3f}",
                   f"{float(r.get('work_outflow_cut', 0)):.3f}", f"{float(r.get('budget_before', 0)):.1e}",
                   f"{float(r.get('budget_max', 0)):.3f}", f"{float(r.get('wall_s', 0)):.0f}"] for r in rows])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--csv", default=None)
    ap.add_argument("--markdown", default=None, help="write the table between the OUTFLOW markers of this file")
    ap.add_argument("--replot", default=None, metavar="CSV", help="no runs: the table from an earlier --csv")
    args = ap.parse_args(argv)
    from parsph.reporting import publish, read_csv
    if args.replot:
        rows, csv_path = read_csv(args.replot, floats=FLOATS), None
    else:
        rows, csv_path = [run_one(label) for label in SCENES], args.csv
    publish(markdown(rows), rows, csv_path, args.markdown, "OUTFLOW", "parsph.benchmarks.outflow", argv,
            render=f"--replot {args.replot or args.csv}" + (f" --markdown {args.markdown}" if args.markdown else ""))
    return rows


if __name__ == "__main__":
    main()
