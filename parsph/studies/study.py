"""The speed <-> accuracy study: run a case over a grid of knobs and record, per run, its
errors against the exact solution, wall time, particle-steps per second, Newton / KSP
iterations and peak memory, to CSV; failures are rows too, with their diagnosis.

    python -m parsph.studies.study CASE --sweep resolution=16,32 --sweep cfl=0.25,0.5 \\
        [--sweep snes_atol=1e-8,1e-10] [--t-end T] [--ranks N] [--csv FILE] [--pareto PNG]
        [--map X,Y PNG]            (stability map of two swept knobs)

Knobs (each --sweep KNOB=v1,v2,...; the runs are the Cartesian product):
  resolution   particles per side: spacing = (upper - lower)[0] / n
  spacing      [particles] spacing (m): for walled scenes, whose blocks are absolute boxes
               (walls must stay at least a support radius thick: refine, don't coarsen)
  disorder     [[fluid]] disorder of every block (fraction of dx)
  background_pressure           [closure] background_pressure (Pa)
  support, skin                 [kernel] support, skin (multiples of dx)
  c, viscosity                  [physics]
  cfl, dt, integrator           [time]
  shifting, tensile             [shifting] coefficient, tensile
  shift_length                  [shifting] length (m)
  kernel                        [kernel] name
  transport, transport_stress   [transport] background, stress
  filter                        [closure] filter
  viscosity_form, viscosity_eta [physics] viscosity_form, viscosity_eta
  jacobian, pc_matrix           [closure]
  closure                       [model] closure: C0, C1
  c1_density                    [model] c1_density: kernel, partition, offset
  snes_atol, snes_rtol, ksp_rtol, ksp_type, pc_type, pc_setup_every
                                -pressure_<knob> on the command line
  petsc.NAME                    any -pressure_NAME
  backend, tolerances           --backend numba|numpy, --tolerances loose|medium|tight
Every run is `python -m parsph` (under mpirun with --ranks > 1) on a generated case file;
the errors are computed from its output: for taylor_green* and gresho the volume-weighted
relative L2 errors of velocity and pressure at the last step (as parsph.studies.validate) and
PySPH's L1 of the speed; for dam_break* (2D) the RMS of the surge front Z(T) against
Martin & Moyce and against Koshizuka & Oka (parsph.studies.dambreak, every 10th step written);
for every case the energy drift max |E - E0| / E_k(0) (/ max E_k for a flow from rest).
"""
import argparse
import csv
import glob
import itertools
import json
import pathlib
import re
import subprocess
import sys
import tempfile
import time
import tomllib

import numpy as np

CASE_KNOBS = {"support": ("kernel", "support"), "skin": ("kernel", "skin"), "c": ("physics", "c"),
              "viscosity": ("physics", "viscosity"), "cfl": ("time", "cfl"), "dt": ("time", "dt"),
              "integrator": ("time", "integrator"), "shifting": ("shifting", "coefficient"),
              "jacobian": ("closure", "jacobian"), "pc_matrix": ("closure", "pc_matrix"),
              "closure": ("model", "closure"), "c1_density": ("model", "c1_density"),
              "kernel": ("kernel", "name"), "tensile": ("shifting", "tensile"),
              "shift_length": ("shifting", "length"),
              "transport": ("transport", "background"), "transport_stress": ("transport", "stress"),
              "filter": ("closure", "filter"), "damping": ("closure", "damping"),
              "viscosity_form": ("physics", "viscosity_form"),
              "viscosity_eta": ("physics", "viscosity_eta")}
PETSC_KNOBS = ("snes_atol", "snes_rtol", "ksp_rtol", "ksp_type", "pc_type", "pc_setup_every")


def toml_value(v):
    """A TOML literal for a str, bool, number, list or dict (inline table)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"no TOML form for {v!r}")


def toml_dump(doc):
    """A case-file document (tables, arrays of tables) as TOML text."""
    out = []
    for name, table in doc.items():
        if isinstance(table, list):
            for t in table:
                out.append(f"[[{name}]]")
                out += [f"{k} = {toml_value(v)}" for k, v in t.items()]
                out.append("")
        else:
            out.append(f"[{name}]")
            out += [f"{k} = {toml_value(v)}" for k, v in table.items()]
            out.append("")
    return "\n".join(out)


def parse_value(text):
    """'0.5' -> 0.5, '16' -> 16, 'true' -> True, else the string."""
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text, text)


def apply_knobs(doc, knobs):
    """(case document, PETSc/CLI arguments) for one point of the grid."""
    doc = json.loads(json.dumps(doc))
    args = []
    for k, v in knobs.items():
        if k == "resolution":
            L = doc["domain"]["upper"][0] - doc["domain"]["lower"][0]
            doc["particles"]["spacing"] = L / int(v)
        elif k == "spacing":
            doc["particles"]["spacing"] = float(v)
        elif k == "disorder":
            for block in doc["fluid"]:
                block["disorder"] = v
        elif k == "background_pressure":
            doc.setdefault("closure", {})["background_pressure"] = v
        elif k in CASE_KNOBS:
            sec, key = CASE_KNOBS[k]
            doc.setdefault(sec, {})[key] = v
        elif k in PETSC_KNOBS or k.startswith("petsc."):
            args += [f"-pressure_{k.removeprefix('petsc.')}", str(v)]
        elif k in ("backend", "tolerances"):
            args += [f"--{k}", str(v)]
        else:
            raise SystemExit(f"parsph.studies.study: unknown knob {k!r}: allowed: resolution, spacing, disorder, background_pressure, "
                             f"{', '.join(CASE_KNOBS)}, {', '.join(PETSC_KNOBS)}, petsc.NAME, backend, tolerances")
    if doc.get("model", {}).get("closure", "C0") != "C1":
        # a grid over closure = C0, C1 with c1_density fixed: the C0 runs have no C1 density
        doc.get("model", {}).pop("c1_density", None)
    return doc, args


def errors_of(case_file, out):
    """Error metrics from the last output step and diagnostics.csv of a finished run."""
    from parsph.case import load_case
    from parsph.benchmarks.pysph_compare import speed_l1
    case = load_case(case_file)
    res = {}
    files = sorted(f for f in glob.glob(str(out / "data" / "*.h5")) if not f.endswith("topology.h5"))
    import h5py
    with h5py.File(files[-1]) as f:
        t = float(f.attrs["time"])
        x, v, p, m = (f[k][...] for k in ("position", "velocity", "pressure", "mass"))
    x, v = x[:, :case.dimension], v[:, :case.dimension]    # written with 3 components for ParaView
    res["t"] = t
    if case.exact_solution in ("taylor_green", "gresho"):
        from parsph.exact import exact
        ve, pe = exact(case, x, t)
        vol = m / case.rho0
        res["velocity_L2"] = float(np.sqrt((vol * ((v - ve) ** 2).sum(1)).sum() / (vol * (ve ** 2).sum(1)).sum()))
        dp, dpe = p - (vol * p).sum() / vol.sum(), pe - (vol * pe).sum() / vol.sum()
        res["pressure_L2"] = float(np.sqrt((vol * (dp - dpe) ** 2).sum() / (vol * dpe ** 2).sum()))
        if case.exact_solution == "taylor_green":
            res["speed_L1"] = speed_l1(x, v, t, case.viscosity)
            # PySPH's pressure error: mean |p - p_e| / max |p_e|, p with its mean removed
            res["pressure_L1"] = float(np.abs(dp - pe).mean() / np.abs(pe).max())
        # the decay, two-sided: > 1 when the flow keeps too much energy, < 1 when it loses it
        res["ke_ratio"] = float((m * (v ** 2).sum(1)).sum() / (m * (ve ** 2).sum(1)).sum())
    if case.name.startswith("dam_break") and case.dimension == 2:
        from parsph.studies.dambreak import compare
        a = case.fluid[0].upper[0] - case.fluid[0].lower[0]        # the column's width
        cmp, _ = compare(str(out), a)
        for src, key in (("Martin & Moyce 1952", "front_rms_MM"), ("Koshizuka & Oka 1996", "front_rms_KO")):
            d = np.array([zp - zd for n, t, zd, zp in cmp if n == src])
            res[key] = float(np.sqrt((d ** 2).mean())) if len(d) else float("nan")
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    E0, K = float(rows[0]["total"]), [float(r["kinetic"]) for r in rows]
    # relative to E_k(0), or, for a flow starting at rest (a dam break), to the largest E_k
    scale = K[0] if K[0] > 0 else max(max(K), 1e-300)
    res["energy_drift"] = max(abs(float(r["total"]) - E0) for r in rows) / scale
    # the change of linear momentum against the fluid's mass times its rms initial speed
    axes = [k for k in ("px", "py", "pz") if k in rows[0]]
    P = max(np.sqrt(sum((float(r[k]) - float(rows[0][k])) ** 2 for k in axes)) for r in rows)
    res["momentum_error"] = float(P / max(m.sum() * np.sqrt(2 * K[0] / m.sum()) if K[0] > 0 else 1.0, 1e-300))
    return res


def diagnosis(text):
    """parsph's error message in a run's output, its continuation lines joined (the hint),
    without the paths of the offending and last good states."""
    lines = text.strip().splitlines()
    first = max((i for i, l in enumerate(lines) if l.startswith("parsph")), default=None)
    if first is None:
        return lines[-1] if lines else "?"
    out = [lines[first]]
    for l in lines[first + 1:]:
        if l.startswith(("offending state", "last good state", "parsph", "---", "Primary job", "mpirun")) or not l.strip():
            break
        out.append(l.strip())
    return " ".join(out)


def run_point(base_doc, name, knobs, ranks, t_end, steps):
    """One run of the grid; a dict of its knobs and measurements (or its failure)."""
    doc, args = apply_knobs(base_doc, knobs)
    row = dict(knobs)
    if "c1_density" in row and doc.get("model", {}).get("closure") != "C1":
        row["c1_density"] = ""          # apply_knobs left it out of the C0 case
    row["dx"] = float(doc["particles"]["spacing"])
    with tempfile.TemporaryDirectory(prefix="parsph-study-") as tmp:
        case_file = pathlib.Path(tmp) / f"{name}.toml"
        case_file.write_text(toml_dump(doc))
        out = pathlib.Path(tmp) / "out"
        # the dam-break front is read off every output step; the exact-solution cases need the last
        every = 10 if name.startswith("dam_break") else 1000000
        cmd = [sys.executable, "-m", "parsph", str(case_file), "--out", str(out), "--output-every", str(every),
               "--progress-every", "1000000"]
        cmd += ["--t-end", str(t_end)] if t_end else []
        cmd += ["--steps", str(steps)] if steps else []
        cmd += args
        if ranks > 1:
            cmd = ["mpirun", "-n", str(ranks), "--oversubscribe"] + cmd
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        row["wall_s"] = time.perf_counter() - t0
        row["status"] = proc.returncode
        if proc.returncode != 0:
            row["failure"] = diagnosis(proc.stderr + proc.stdout)
            return row
        so = proc.stdout
        m = re.search(r"done: (\d+) steps .* (\d+) particles on .* ([0-9.e+]+) particle-steps/s", so)
        row.update(steps=int(m.group(1)), N=int(m.group(2)), particle_steps_per_s=float(m.group(3)))
        m = re.search(r"rank\(s\), ([0-9.]+)s wall", so)
        row["loop_s"] = float(m.group(1)) if m else float("nan")     # the time loop, without start-up
        m = re.search(r"peak memory (\d+) MB", so)
        row["peak_mb"] = float(m.group(1)) if m else float("nan")
        m = re.search(r"closure: ([0-9.]+) Newton, ([0-9.]+) KSP", so)
        if m:
            row["newton"], row["ksp"] = float(m.group(1)), float(m.group(2))
        row.update(errors_of(case_file, out))
    return row


def pareto(rows, x, y):
    """Indices of the non-dominated rows (smaller x and smaller y are better)."""
    ok = [i for i, r in enumerate(rows) if isinstance(r.get(x), float) and isinstance(r.get(y), float)
          and np.isfinite(r[x]) and np.isfinite(r[y])]
    return [i for i in ok if not any(rows[j][x] <= rows[i][x] and rows[j][y] <= rows[i][y]
                                     and (rows[j][x], rows[j][y]) != (rows[i][x], rows[i][y]) for j in ok)]


OUTCOMES = (("energy grew", "stop: energy growth"), ("closure failed", "stop: closure failed"),
            ("no neighbour", "stop: isolated particle"), ("coincide", "stop: coincident particles"),
            ("clumped", "stop: clumped"), ("non-finite", "stop: non-finite state"),
            ("left the domain", "stop: left the domain"), ("time step collapsed", "stop: dt collapsed"),
            ("implicit midpoint", "stop: midpoint diverged"), ("volume error", "stop: volume error"))


def outcome(row):
    """'stable', 'stop: <criterion>' (exit status 4 with a diagnosis) or 'FAILED' (anything else)."""
    if row.get("status") == 0:
        return "stable"
    if row.get("status") == 4:
        text = row.get("failure", "")
        return next((label for key, label in OUTCOMES if key in text), "stop: other")
    return "FAILED"


def stability_map(rows, png, kx, ky, title):
    """Outcome of every run on the (kx, ky) plane of two knobs, log axes where numeric.
    Returns what it drew: {outcome: [(x, y), ...]}."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = [r for r in rows if kx in r and ky in r]       # one-at-a-time grids: runs on the plane only
    labels = sorted({outcome(r) for r in rows}, key=lambda o: (o != "stable", o == "FAILED", o))
    style = {"stable": ("o", "C2")} | {o: (m, c) for o, m, c in zip(
        [o for o in labels if o != "stable"], "xsD^v<>P*", ["C1", "C3", "C4", "C5", "C6", "C7", "C8", "C9", "k"])}
    fig, ax = plt.subplots(figsize=(8.4, 4.6))
    drawn = {}
    for o in labels:
        sel = [r for r in rows if outcome(r) == o]
        drawn[o] = [(r[kx], r[ky]) for r in sel]
        m, c = style[o]
        ax.scatter([r[kx] for r in sel], [r[ky] for r in sel], marker=m, c=c, s=70, label=f"{o} ({len(sel)})")
    for r in rows:
        if outcome(r) == "stable" and isinstance(r.get("energy_drift"), float):
            ax.annotate(f"{r['energy_drift']:.0e}", (r[kx], r[ky]), fontsize=6, xytext=(4, 4),
                        textcoords="offset points")
        if {kx, ky} == {"dt", "c"} and isinstance(r.get("dx"), float):
            # the acoustic Courant number of a fixed step: where the leapfrog's limit is
            ax.annotate(f"dt c/dx {r['dt'] * r['c'] / r['dx']:.2g}", (r[kx], r[ky]), fontsize=6,
                        xytext=(4, -9), textcoords="offset points", color="0.35")
    for k, set_scale in ((kx, ax.set_xscale), (ky, ax.set_yscale)):
        vals = [r[k] for r in rows if isinstance(r.get(k), (int, float))]
        if vals and min(vals) > 0 and max(vals) / min(vals) > 20:
            set_scale("log")
    ax.set_xlabel(kx)
    ax.set_ylabel(ky)
    ax.set_title(f"{title}: outcome of {len(rows)} runs (numbers: max |E - E0| / E_k(0))", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return drawn


def pareto_figure(rows, png, title, error=None):
    """The error against wall time and against memory, the non-dominated runs joined.
    Returns what it drew: {x: {"points": [(x, error)], "front": [(x, error)]}} for x in
    wall_s, peak_mb."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    error = error or next((k for k in ("velocity_L2", "front_rms_MM") if any(k in r for r in rows)), "energy_drift")
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    varying = {k for k in (rows[0] if rows else {}) if len({str(r.get(k)) for r in rows}) > 1}
    drawn = {}
    for a, x, label in ((ax[0], "wall_s", "wall time [s]"), (ax[1], "peak_mb", "peak memory per rank [MB]")):
        good = [r for r in rows if isinstance(r.get(error), float) and np.isfinite(r[error])]
        front = set(pareto(good, x, error))
        drawn[x] = {"points": [(r[x], r[error]) for r in good],
                    "front": sorted((good[i][x], good[i][error]) for i in front)}
        groups = sorted({str(r.get("closure", "")) for r in good})
        for g, (m, col) in zip(groups, zip("os^D", ("0.6", "C0", "C2", "C4"))):
            sel = [r for r in good if str(r.get("closure", "")) == g]
            a.scatter([r[x] for r in sel], [r[error] for r in sel], c=col, marker=m,
                      label=f"runs, closure {g}" if len(groups) > 1 else "runs")
        fr = sorted((good[i] for i in front), key=lambda r: r[x])
        a.plot([r[x] for r in fr], [r[error] for r in fr], "o-", c="C3", label="non-dominated")
        for i in front:
            a.annotate(_label(good[i], varying), (good[i][x], good[i][error]), fontsize=6)
        a.set_xlabel(label)
        a.set_ylabel(error)
        if not good:
            # every run failed (or has no error): a figure that says so, with each failure's diagnosis
            a.text(0.5, 0.5, "no run to draw: every run failed\n" + "\n".join(
                f"{_label(r, varying)}: {str(r.get('failure', r.get('outcome', '?')))[:60]}" for r in rows[:8]),
                ha="center", va="center", fontsize=7, transform=a.transAxes)
            continue
        positive = all(r[error] > 0 for r in good) and all(r[x] > 0 for r in good)
        if x == "wall_s" and positive:
            a.set_xscale("log")
        if positive:
            a.set_yscale("log")
        a.legend(fontsize=7)
    failed = sum(1 for r in rows if r.get("status"))
    fig.suptitle(f"{title} ({len(rows)} runs, {failed} failed)")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return drawn


KNOB_COLUMNS = ["resolution", "spacing", "disorder", "background_pressure", *CASE_KNOBS, *PETSC_KNOBS, "backend", "tolerances"]


def _label(r, varying=None):
    """The knobs of a row as k=v,... (only those in varying, if given: the swept ones)."""
    return ",".join(f"{k}={r[k]}" for k in r if (k in KNOB_COLUMNS or k.startswith("petsc.")) and r[k] != ""
                    and (varying is None or k in varying))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case", help="a case name from cases/ or a .toml path")
    ap.add_argument("--replot", metavar="CSV", help="no runs: read the rows of an earlier --csv and draw "
                    "--pareto / --map from them")
    ap.add_argument("--sweep", action="append", default=[], metavar="KNOB=v1,v2,...")
    ap.add_argument("--set", action="append", default=[], metavar="KNOB=v",
                    help="a knob fixed for every run")
    ap.add_argument("--one-at-a-time", action="store_true",
                    help="vary each swept knob alone (the others at the case's values) instead of the product")
    ap.add_argument("--t-end", type=float, default=None)
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--ranks", type=int, default=1)
    ap.add_argument("--csv", default=None, help="write the rows here (default: print only)")
    ap.add_argument("--pareto", default=None, metavar="PNG", help="error against wall time and memory")
    ap.add_argument("--map", nargs=2, default=None, metavar=("KNOBS", "PNG"),
                    help="stability map: KNOBS = X,Y (two swept knobs), outcome of every run on their plane")
    args = ap.parse_args(argv)
    from parsph.case import find_case
    path = find_case(args.case)
    base = tomllib.loads(pathlib.Path(path).read_text())
    name = pathlib.Path(path).stem
    grid = []
    for spec in args.sweep:
        k, _, vals = spec.partition("=")
        grid.append([(k, parse_value(v)) for v in vals.split(",")])
    if args.replot:
        rows = [{k: parse_value(v) for k, v in r.items() if v != ""} for r in csv.DictReader(open(args.replot))]
        for r in rows:
            for k in ("wall_s", "peak_mb", "dx", "energy_drift", "velocity_L2", "front_rms_MM"):
                if k in r:
                    r[k] = float(r[k])
        _figures(args, rows, name)
        return 0
    fixed = {}
    for spec in args.set:
        k, _, v = spec.partition("=")
        fixed[k] = parse_value(v)
    points = ([[kv] for axis in grid for kv in axis] if args.one_at_a_time else itertools.product(*grid))
    rows = []
    for point in points:
        knobs = fixed | dict(point)
        row = run_point(base, name, knobs, args.ranks, args.t_end, args.steps)
        row["outcome"] = outcome(row)
        rows.append(row)
        print(json.dumps({k: (float(f"{v:.6g}") if isinstance(v, float) else v) for k, v in row.items()}), flush=True)
    if args.csv:
        keys = []
        for r in rows:
            keys += [k for k in r if k not in keys]
        with open(args.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=keys)
            w.writeheader()
            w.writerows(rows)
    _figures(args, rows, name)
    return 0


def _figures(args, rows, name):
    if args.pareto:
        pareto_figure(rows, args.pareto, name)
    if args.map:
        kx, _, ky = args.map[0].partition(",")
        stability_map(rows, args.map[1], kx, ky, name)


if __name__ == "__main__":
    raise SystemExit(main())
