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
  shift_energy                  [shifting] energy: neutral, free
  shift_length                  l (m): shifting's coefficient times l / H at each spacing (the removed
                                [shifting] length)
  output_dx_c                   the output interval in dx / c of simulated time ([output] every = it / cfl):
                                what the outputs sample compares across steps
  output_field                  one more [output] field (pbar: the study then reports pbar_L2 beside pressure_L2)
  kernel                        [kernel] name
  transport, transport_stress   [transport] background, stress
  filter                        [closure] filter
  walls, slip                   [walls] model (volume, extrapolated), slip (no_slip, free, free_damped)
  wall_lag                      [free_surface] wall_lag (the dry walls' switch, lagged)
  fluid_tension                 [free_surface] fluid_tension (false: fluid rows resist compression only)
  artificial_viscosity, damping [physics] artificial_viscosity, [closure] damping
  repulsion, repulsion_radius   [wall_repulsion] strength, radius (dx)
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
import os
import glob
import itertools
import json
import pathlib
import sys
import tempfile
import tomllib

import numpy as np

from parsph.studies import plan
from parsph.studies.harness import launch
from parsph.studies.knobs import (CASE_KNOBS, KNOB_COLUMNS, PETSC_KNOBS, apply_knobs,  # noqa: F401
                                  parse_value, toml_dump, toml_value)
from parsph.studies.fronts import outcome, pareto, pareto_figure, stability_map  # noqa: F401 (re-exported)

def errors_of(case_file, out):
    """Error metrics from the last output step and diagnostics.csv of a finished run."""
    from parsph.case import load_case
    from parsph.exact import speed_l1
    case = load_case(case_file)
    res = {}
    files = sorted(f for f in glob.glob(str(out / "data" / "*.h5")) if not f.endswith("topology.h5"))
    import h5py
    with h5py.File(files[-1]) as f:
        t = float(f.attrs["time"])
        x, v, p, m, kind = (f[k][...] for k in ("position", "velocity", "pressure", "mass", "kind"))
        pbar = f["pbar"][...] if "pbar" in f else None
    x, v = x[:, :case.dimension], v[:, :case.dimension]    # written with 3 components for ParaView
    res["t"] = t
    if case.exact.solution == "poiseuille":
        from parsph.core.kinds import KIND_FLUID
        from parsph.exact import exact, poiseuille_peak
        fluid = kind == KIND_FLUID
        ve, _ = exact(case, x[fluid], t)
        res["profile_error"] = float(np.abs(v[fluid] - ve).max() / poiseuille_peak(case))
    if case.exact.solution in ("taylor_green", "gresho"):
        from parsph.exact import exact
        ve, pe = exact(case, x, t)
        vol = m / case.physics.rho0
        res["velocity_L2"] = float(np.sqrt((vol * ((v - ve) ** 2).sum(1)).sum() / (vol * (ve ** 2).sum(1)).sum()))
        # the part of the error at the particle scale: what its mean over 4 dx around each
        # particle does not hold (docs/theory.md, "Hyperviscosity")
        rough = rough_part(x, v - ve, vol, 4.0 * case.particles.spacing, case.domain)
        res["velocity_L2_rough"] = float(np.sqrt((vol * (rough ** 2).sum(1)).sum() / (vol * (ve ** 2).sum(1)).sum()))
        dp, dpe = p - (vol * p).sum() / vol.sum(), pe - (vol * pe).sum() / vol.sum()
        res["pressure_L2"] = float(np.sqrt((vol * (dp - dpe) ** 2).sum() / (vol * dpe ** 2).sum()))
        if pbar is not None:
            # the model's smoothed pressure, sum_i phi_ij p_i, the one its forces read (docs/theory.md)
            dq = pbar - (vol * pbar).sum() / vol.sum()
            res["pbar_L2"] = float(np.sqrt((vol * (dq - dpe) ** 2).sum() / (vol * dpe ** 2).sum()))
        if case.exact.solution == "taylor_green":
            res["speed_L1"] = speed_l1(x, v, t, case.physics.viscosity)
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
        # the walls' largest pressure before the surge reaches the far wall and the noise, / (rho0 g H)
        from parsph.studies.dambreak import pressure_history
        H = case.fluid[0].upper[1] - case.fluid[0].lower[1]
        hist = pressure_history(str(out), H)
        far = max(w.lower[0] for w in case.walls.blocks) if case.walls.blocks else np.inf
        before = hist[:, 3] < far - case.particles.spacing
        res["wall_p_max_before"] = float(hist[before, 2].max()) if before.any() else float("nan")
        peak = hist[int(np.argmax(hist[:, 1]))]       # the noise and its parts where it is largest
        res.update(zip(("noise_max", "noise_surface", "noise_walls", "noise_bulk"), map(float, peak[[1, 4, 5, 6]])))
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    E0, K = float(rows[0]["total"]), [float(r["kinetic"]) for r in rows]
    if case.exact.solution in ("taylor_green", "gresho") and K[0] > 0:
        # E_k(t) / E_k,exact(t) at every step from 0.1 t on (both directions): the exact decay
        # is the exact field's energy on the particles' last positions, relative to t = 0
        from parsph.exact import exact
        e0 = (m * (exact(case, x, 0.0)[0] ** 2).sum(1)).sum()
        ratio = [Ki / (K[0] * (m * (exact(case, x, float(r["t"]))[0] ** 2).sum(1)).sum() / e0)
                 for Ki, r in zip(K, rows) if float(r["t"]) >= 0.1 * t]
        res["ke_ratio_max"], res["ke_ratio_min"] = float(max(ratio)), float(min(ratio))
    # relative to E_k(0), or, for a flow starting at rest (a dam break), to the largest E_k
    scale = K[0] if K[0] > 0 else max(max(K), 1e-300)
    res["energy_drift"] = max(abs(float(r["total"]) - E0) for r in rows) / scale
    if "budget_relative" in rows[0]:
        # what no term's work accounts for, relative to the energy that moves (parsph.budget)
        res["budget_max"] = budget_over_run(rows)
    if "work_free_surface" in rows[0] or "work_filtered_targets" in rows[0]:
        res["surface_work_max"] = held_work(rows)
    # the change of linear momentum against the fluid's mass times its rms initial speed
    axes = [k for k in ("px", "py", "pz") if k in rows[0]]
    P = max(np.sqrt(sum((float(r[k]) - float(rows[0][k])) ** 2 for k in axes)) for r in rows)
    res["momentum_error"] = float(P / max(m.sum() * np.sqrt(2 * K[0] / m.sum()) if K[0] > 0 else 1.0, 1e-300))
    return res


def energy_moved(rows):
    """J: the energy that moves over a run (diagnostics.csv's rows): E_k(0) + the most potential
    energy released + the most work moving walls put in."""
    U0, K0 = float(rows[0]["potential"]), float(rows[0]["kinetic"])
    return K0 + max(0.0, max(U0 - float(r["potential"]) for r in rows)) + max(
        [float(r.get("work_moving_walls", 0.0) or 0.0) for r in rows] + [0.0])


def budget_over_run(rows):
    """max over the run of |budget| over the energy that moves in the whole run (the running
    budget_relative of diagnostics.csv divides by what has moved so far, which makes its first
    steps' round-off look large)."""
    return max(abs(float(r["budget"])) for r in rows) / max(energy_moved(rows), 1e-300)


def held_work(rows):
    """What the free surface's held rows, the dry walls and filtered targets put in (their budget
    columns, the largest |sum| over the run), relative to the energy that moves (energy_moved)."""
    keys = ("work_free_surface", "work_dry_walls", "work_filtered_targets")
    return max(abs(sum(float(r.get(k, 0.0) or 0.0) for k in keys)) for r in rows) / max(energy_moved(rows), 1e-300)


def rough_part(x, e, vol, radius, domain):
    """(n, d) e minus its volume-weighted mean over the particles within `radius` (m) of each
    (periodic axes wrapped when every axis is periodic). x: (n, d) positions, e: (n, d), vol: (n,)."""
    from scipy.spatial import cKDTree
    lo, hi = np.asarray(domain.lower, float), np.asarray(domain.upper, float)
    if all(domain.periodic):
        box = hi - lo
        tree = cKDTree(np.minimum(np.mod(x - lo, box), np.nextafter(box, 0)), boxsize=box)
    else:
        tree = cKDTree(x)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    a, b = np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(len(x))]), \
        np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(len(x))])
    w = np.bincount(a, weights=vol[b], minlength=len(x))
    mean = np.stack([np.bincount(a, weights=vol[b] * e[b, k], minlength=len(x)) for k in range(e.shape[1])], 1)
    return e - mean / w[:, None]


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
    # the dam-break front is read off every output step; the exact-solution cases need the last
    every = 10 if name.startswith("dam_break") else 1000000
    extra = ["--output-every", str(every), "--progress-every", "1000000"]
    extra += (["--t-end", str(t_end)] if t_end else []) + (["--steps", str(steps)] if steps else []) + list(args)
    with launch(doc, name=name, ranks=ranks, args=extra, prefix="parsph-study-") as run:
        row["wall_s"] = run.wall
        row["status"] = run.proc.returncode
        if not run.ok:
            row["failure"] = diagnosis(run.proc.stderr + run.proc.stdout)
            return row
        s = run.summary()
        row.update(steps=s["steps"], N=s["particles"], particle_steps_per_s=s["particle_steps_per_s"],
                   loop_s=s["loop_s"], peak_mb=s["peak_mb"], newton=s["newton_per_step"], ksp=s["ksp_per_step"])
        row.update(errors_of(run.case_file, run.out))
    return row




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
    ap.add_argument("--yes", action="store_true",
                    help=f"run a study of more than {plan.MAX_RUNS} runs or an estimated hour without asking")
    args = ap.parse_args(argv)
    import signal

    def stop(signum, frame):
        # unwinds the run under way: subprocess.run kills its child, the temporary case
        # directory is removed, the rows so far are in --csv
        raise KeyboardInterrupt
    previous = signal.signal(signal.SIGTERM, stop)
    try:
        return _study(args)
    except plan.StudyError as exc:
        print(f"parsph.studies.study: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("parsph.studies.study: interrupted; the rows of the runs that ended are in "
              f"{args.csv or '(no --csv)'}", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)


def _known(k):
    return k in ("resolution", "spacing", "disorder", "disorder_kind", "background_pressure", "backend", "tolerances",
                 "output_dx_c", "shift_length", "output_field") \
        or k in CASE_KNOBS or k in PETSC_KNOBS or (k.startswith("petsc.") and len(k) > 6)


def _study(args):
    from parsph.case import find_case
    from parsph.errors import CaseError
    try:
        path = find_case(args.case)
    except CaseError as exc:
        raise plan.StudyError(str(exc)) from None
    base = tomllib.loads(pathlib.Path(path).read_text())
    name = pathlib.Path(path).stem
    outputs = [("--csv", args.csv), ("--pareto", args.pareto)] + ([("--map", args.map[1])] if args.map else [])
    plan.check_writable(outputs)
    if args.replot:
        if not os.path.isfile(args.replot):
            raise plan.StudyError(f"--replot {args.replot}: no such file")
        rows = [{k: parse_value(v) for k, v in r.items() if v != ""} for r in csv.DictReader(open(args.replot))]
        for r in rows:
            for k in ("wall_s", "peak_mb", "dx", "energy_drift", "velocity_L2", "front_rms_MM"):
                if k in r:
                    r[k] = float(r[k])
        _figures(args, rows, name)
        return 0
    for flag, value, ok in (("--ranks", args.ranks, args.ranks >= 1), ("--steps", args.steps, (args.steps or 0) >= 0),
                            ("--t-end", args.t_end, args.t_end is None or 0 < args.t_end < float("inf"))):
        if not ok:
            raise plan.StudyError(f"{flag} {value}: out of range")
    runs = plan.points(args.sweep, args.set, args.one_at_a_time, _known, parse_value)
    if not args.sweep:
        raise plan.StudyError("no --sweep given: name at least one knob to vary (--sweep KNOB=v1,v2,...)")
    seconds = sum(_estimate(base, name, knobs, args) for knobs in runs) / args.ranks
    if (len(runs) > plan.MAX_RUNS or seconds > plan.MAX_SECONDS) and not args.yes:
        raise plan.StudyError(f"{len(runs)} runs, estimated {seconds / 3600:.2g} h at {plan.RATE:.0e} particle-steps/s "
                              "per rank: give --yes to run it (or fewer values)")
    rows = []
    for knobs in runs:
        row = run_point(base, name, knobs, args.ranks, args.t_end, args.steps)
        row["outcome"] = outcome(row)
        rows.append(row)
        print(json.dumps({k: (float(f"{v:.6g}") if isinstance(v, float) else v) for k, v in row.items()}), flush=True)
        if args.csv:
            _write_rows(args.csv, rows)         # what has run so far survives an interrupted study
    _figures(args, rows, name)
    return 0


def _write_rows(path, rows):
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    tmp = path + ".tmp"
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)


def _estimate(base, name, knobs, args):
    """Seconds one point is estimated to take (0 where its case does not load: it will be a
    FAILED row)."""
    from parsph.case import load_case
    from parsph.errors import CaseError
    doc, _ = apply_knobs(base, knobs)
    with tempfile.TemporaryDirectory(prefix="parsph-plan-") as tmp:
        f = pathlib.Path(tmp) / f"{name}.toml"
        f.write_text(toml_dump(doc))
        try:
            case = load_case(f)
        except (CaseError, OSError, ValueError):
            return 0.0
    if args.t_end:
        case = case.replace(**{"time.t_end": args.t_end})
    seconds = plan.estimate(case)
    if args.steps:
        steps = case.time.t_end / case.time.dt if case.time.dt else case.time.t_end * case.physics.c / (case.time.cfl * case.particles.spacing)
        seconds *= min(1.0, args.steps / max(steps, 1))
    return seconds


def _figures(args, rows, name):
    if args.pareto:
        pareto_figure(rows, args.pareto, name)
    if args.map:
        kx, _, ky = args.map[0].partition(",")
        stability_map(rows, args.map[1], kx, ky, name)


if __name__ == "__main__":
    raise SystemExit(main())
