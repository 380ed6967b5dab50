"""The closure damping's step bound and where its margin ends (docs/theory.md, "Closure damping",
"The bound's margin"): the scalar model's stability edge, and the standard regularisation's
inviscid Taylor-Green sheet run at fixed steps below and at the rule's on a large lattice.

    python -m parsph.benchmarks.damping_edge [--resolutions 256 700] [--safeties 0.9 0.8 0.7]
                                             [--steps 16] [--csv docs/accuracy/damping_edge.csv]

The rule (parsph.timestep.damping_limit) keeps (1 + 2 tau/dt)(omega dt)^2 < 4 for the fast band's
omega = 4 c/h, 0.9 of the bound. The scalar model x'' = -omega^2 (x + tau xdot), xdot the
one-step difference the damper uses, under the kick-drift-kick, gives the largest omega that a
step of `safety` times the bound keeps stable (`edge`): the margin the rule leaves to a band
faster than 4 c/h. Each run is the shipped sheet (cases/taylor_green.toml, c = 10 U, the standard
regularisation) at spacing 1/N with [time] dt fixed at `safety` times the rule's step (at 0.9
the rule's own), one rank, for --steps steps: the largest rise of the total energy over its
start, in units of E_k(0) (positive: energy put in, which nothing in the scene supplies); then
at the finest resolution and the largest safety, the same run without the damping and from the
lattice (no disorder) and from the solenoidal disorder; and last under the CFL rule itself
(`watched`: no fixed dt, the damper raising its band when the run shows a faster one,
parsph.terms.damping). --merge keeps the CSV's other rows and replaces those run again;
--variants chooses which of the variant rows run (--safeties and --resolutions then apply to
the standard rows, none with --resolutions given as 0).
"""
import argparse
import csv
import pathlib

import numpy as np

from parsph.benchmarks.runner import ROOT

BETA = 0.2          # the standard regularisation's damping (parsph.case.regularisation)
SUPPORT = 3.5       # its support, dx


def edge(beta, safety, band=4.0):
    """(c dt / h of `safety` times the rule's step, the largest omega h / c that step keeps
    stable, |lambda| per step of the mode at omega = band c / h): the scalar model's roots."""
    s = safety * (np.sqrt(beta * beta + 4.0 / band ** 2) - beta)
    g = beta / s

    def growth(w):
        return float(max(abs(np.roots([1.0, -(2.0 - w * w * (1.0 + g)), 1.0 - w * w * g]))))
    ws = np.linspace(1e-3, 4.0, 8001)
    unstable = [w for w in ws if growth(w) > 1.0 + 1e-9]
    return s, (unstable[0] / s if unstable else float("inf")), growth(band * s)


VARIANTS = ("no damping", "no disorder", "solenoidal", "watched")


def run(n, safety, steps, variant=""):
    """One run of the sheet at 1/n with dt fixed at `safety` times the rule's step: a CSV row.
    variant: one of VARIANTS (the same step without the damping, from the lattice, or from the
    solenoidal disorder: docs/theory.md, "The start off the lattice") or ""."""
    import re
    from parsph.studies.harness import launch
    text = (ROOT / "cases" / "taylor_green.toml").read_text()
    dx = 1.0 / n
    c = float(re.search(r"(?m)^c = (\S+)", text).group(1))
    dt = safety * (SUPPORT * dx / c) * (np.sqrt(BETA * BETA + 0.25) - BETA)
    text = re.sub(r"(?m)^spacing = .*$", f"spacing = {dx!r}", text)
    if variant != "watched":
        text = re.sub(r"(?m)^\[time\]\n", f"[time]\ndt = {dt!r}\n", text)
    if variant in ("no disorder", "solenoidal"):
        key = "disorder = 0.0" if variant == "no disorder" else 'disorder_kind = "solenoidal"'
        text = re.sub(r"(?m)^(\[\[fluid\]\]\n)", rf"\1{key}\n", text, count=1)
    elif variant == "no damping":
        text += "\n[closure]\ndamping = 0.0\n"
    row = {"resolution": n, "safety": safety, "variant": variant or "standard", "dt": dt, "steps": steps}
    with launch(text, name="sheet", args=["--steps", str(steps), "--output-every", str(10 * steps)],
                prefix="parsph-damping-") as r:
        diag = r.out / "diagnostics.csv"
        if diag.exists():
            rows = list(csv.DictReader(open(diag)))
            E = np.array([float(x["total"]) for x in rows])
            K0 = float(rows[0]["kinetic"])
            row.update(steps_run=len(rows) - 1, rise=float((E - E[0]).max() / K0),
                       final=float((E[-1] - E[0]) / K0))
            if variant == "watched":
                dts = np.array([float(x["dt"]) for x in rows[1:]])
                fell = np.nonzero(dts < dts[0] * (1.0 - 1e-9))[0]
                row.update(dt=float(dts[0]), dt_after=float(dts[-1]), lowered_at=int(fell[0]) + 1 if len(fell) else "")
        lines = (r.proc.stdout + r.proc.stderr).strip().splitlines()
        bands = re.findall(r"fast band reaches (\S+) c/h", r.proc.stderr)
        if bands:
            row["band"] = float(bands[-1])
        stop = [x for x in lines if x.startswith("parsph: error:")] or lines[-1:]
        row["outcome"] = "ran" if r.ok else stop[0][len("parsph: error: "):][:160]
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m parsph.benchmarks.damping_edge", description=__doc__.splitlines()[0])
    ap.add_argument("--resolutions", type=int, nargs="+", default=[256, 700])
    ap.add_argument("--safeties", type=float, nargs="+", default=[0.9, 0.8, 0.7])
    ap.add_argument("--steps", type=int, default=16)
    ap.add_argument("--csv", default=str(ROOT / "docs" / "accuracy" / "damping_edge.csv"))
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--finest", type=int, default=None, help="the variants' resolution (default: the largest of --resolutions)")
    ap.add_argument("--merge", action="store_true")
    args = ap.parse_args(argv)
    rows = []
    for safety in args.safeties:
        s, w, lam = edge(BETA, safety)
        rows.append({"resolution": "scalar model", "safety": safety, "c_dt_over_h": s, "edge_omega": w,
                     "growth_at_4": lam})
        print(f"safety {safety}: c dt/h = {s:.3f}, stable up to omega = {w:.2f} c/h, |lambda| at 4 c/h {lam:.3f}")
    for n in [n for n in args.resolutions if n > 0]:
        for safety in args.safeties:
            row = run(n, safety, args.steps)
            print(row, flush=True)
            rows.append(row)
    for variant in [v for v in args.variants.split(",") if v]:
        row = run(args.finest or max(args.resolutions), max(args.safeties), args.steps, variant)
        print(row, flush=True)
        rows.append(row)
    if args.merge and pathlib.Path(args.csv).exists():
        def key(x):
            return (str(x["resolution"]), float(x["safety"]), str(x.get("variant") or ""))
        new = {key(x): x for x in rows}
        kept = [new.pop(key(x), x) for x in csv.DictReader(open(args.csv))]     # replaced in place
        rows = kept + list(new.values())
    from parsph.reporting import write_csv
    pathlib.Path(args.csv).parent.mkdir(parents=True, exist_ok=True)
    write_csv(args.csv, rows)


if __name__ == "__main__":
    main()
