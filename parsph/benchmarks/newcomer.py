"""The newcomer's free-surface scene (issue 36, item 0): tests/cases/drop_into_pool.toml, a pool
at hydrostatic pressure and a drop falling into it with nothing but the physics set, on 2 ranks
to t = 0.1 s (before the drop meets the pool, near t = 0.13 s), with the defaults and with the
lattice targets (`[closure] targets = "reference"`, the default until 2026-12-23).

    python -m parsph.benchmarks.newcomer [--t-end 0.1] [--csv FILE] [--markdown FILE] [--replot CSV]

Per run: max |E − E(0)| / E_k(0) over the steps, the largest E_k / E_k(0), the kinetic energy's
rise beyond gravity's work at the end over E_k(0), and the run's warning (docs/stability.md,
"The equilibrium warning") if it gave one.
"""
import argparse
import csv
import re

from parsph.benchmarks.runner import ROOT

CASE = ROOT / "tests" / "cases" / "drop_into_pool.toml"
VARIANTS = {"defaults": "", "reference targets": '\n[closure]\ntargets = "reference"\n'}
FLOATS = ("t_end", "energy_error", "ke_peak", "ke_rise_beyond_gravity", "wall_s")


def run_one(label, t_end, ranks=2):
    from parsph.studies.harness import launch
    text = CASE.read_text() + VARIANTS[label]
    with launch(text, name="drop_into_pool", ranks=ranks, args=["--t-end", str(t_end), "--output-every", "100000"]) as r:
        if r.proc.returncode != 0:
            return {"variant": label, "t_end": t_end, "error": r.proc.stderr.strip().splitlines()[-1][:200]}
        rows = list(csv.DictReader(open(r.out / "diagnostics.csv")))
        K0, E0 = float(rows[0]["kinetic"]), float(rows[0]["total"])
        warn = re.search(r"(?m)^warning: at step (\d+)", r.proc.stderr)
        last = rows[-1]
        return {"variant": label, "t_end": t_end, "steps": len(rows) - 1,
                "energy_error": max(abs(float(x["total"]) - E0) for x in rows) / K0,
                "ke_peak": max(float(x["kinetic"]) for x in rows) / K0,
                "ke_rise_beyond_gravity": (float(last["kinetic"]) - K0 - float(last.get("work_gravity", 0.0))) / K0,
                "warning_at_step": warn.group(1) if warn else "", "wall_s": r.wall}


def markdown(rows):
    from parsph.reporting import table
    return table(["variant", "to t [s]", "steps", "max \\|E − E(0)\\| / E_k(0)", "max E_k / E_k(0)",
                  "E_k rise beyond gravity's work / E_k(0)", "warning at step"],
                 [[r["variant"], f"{float(r['t_end']):g}", r.get("steps", ""),
                   f"{r['energy_error']:.2g}" if "energy_error" in r else r.get("error", ""),
                   f"{r['ke_peak']:.3g}" if "ke_peak" in r else "",
                   f"{r['ke_rise_beyond_gravity']:.2g}" if "ke_rise_beyond_gravity" in r else "",
                   r.get("warning_at_step") or "none"] for r in rows])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--t-end", type=float, default=0.1)
    ap.add_argument("--csv", default=None)
    ap.add_argument("--markdown", default=None, help="write the table between the NEWCOMER markers of this file")
    ap.add_argument("--replot", default=None, metavar="CSV", help="no runs: the table from an earlier --csv")
    args = ap.parse_args(argv)
    from parsph.reporting import publish, read_csv
    if args.replot:
        rows, csv_path = read_csv(args.replot, floats=FLOATS), None
    else:
        rows, csv_path = [run_one(label, args.t_end) for label in VARIANTS], args.csv
    publish(markdown(rows), rows, csv_path, args.markdown, "NEWCOMER", "parsph.benchmarks.newcomer", argv,
            render=f"--replot {args.replot or args.csv}" + (f" --markdown {args.markdown}" if args.markdown else ""))
    return rows


if __name__ == "__main__":
    main()
