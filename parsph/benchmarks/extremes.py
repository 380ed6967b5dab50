"""The extremes matrix of docs/stability.md, measured: each extreme setting or input run as a
user would, its outcome (stable, or the stop and its diagnosis) and what it measured.

    python -m parsph.benchmarks.extremes [--only NAME ...] [--csv FILE] [--markdown FILE]
           [--replot CSV]

Every row is one run of `python -m parsph` on a copy of a shipped case with the row's knobs
(parsph.studies.study's), one after another. Recorded per run: the exit status and the first line of
the diagnosis (stops), the steps run, the largest |E - E0| / E_k(0) and the signed
(E_end - E0) / E_k(0) (two-sided: a loss shows as surely as a gain), the velocity L2 error
against the exact field at the last output step (Taylor-Green), the Newton iterations per
step, and for the lone particle its largest distance from x0 + v t. The tests that assert
each outcome are named in the table; this command is what the numbers come from.
"""
import argparse
import csv
import glob
import os
import pathlib
import re
import tomllib

import numpy as np

LONE = """
[case]
dimension = {dim}
[domain]
lower = {lo}
upper = {up}
[particles]
spacing = 0.1
[[fluid]]
lower = {blo}
upper = {bup}
[[fluid]]
lower = {plo}
upper = {pup}
velocity = {vel}
[physics]
c = 10.0
[time]
cfl = 0.25
t_end = 0.1
{surface}
"""

TG = "taylor_green"
C1 = {"closure": "C1"}
# (name, base case or lone-particle spec, knobs, run arguments, test, text edits of the case)
EXTREMES = [
    ("dt far below the CFL limit (dt = 1e-4 s, 1/57 of dx/(c+U))", TG, {"resolution": 16, "dt": 1e-4},
     ["--steps", "100"], "test_dt_far_below_the_cfl_limit_conserves_energy", {}),
    ("dt beyond the limit (dt = 0.02 s, 3.5x)", TG, {"resolution": 16, "dt": 0.02}, ["--t-end", "0.5"],
     "test_dt_beyond_the_cfl_limit_stops_on_energy_growth", {}),
    ("CFL 2", TG, {"resolution": 16, "cfl": 2.0}, ["--t-end", "0.5"],
     "test_dt_beyond_the_cfl_limit_stops_on_energy_growth", {}),
    ("c = 0.5 U (below the flow speed), CFL 0.5", TG, {"resolution": 16, "c": 0.5, "cfl": 0.5}, ["--t-end", "0.5"],
     "test_sound_speed_from_below_the_flow_speed_to_100x_is_stable", {}),
    ("c = U, CFL 0.5", TG, {"resolution": 16, "c": 1.0, "cfl": 0.5}, ["--t-end", "0.5"],
     "test_sound_speed_from_below_the_flow_speed_to_100x_is_stable", {}),
    ("c = 10 U (the case), CFL 0.5", TG, {"resolution": 16, "cfl": 0.5}, ["--t-end", "0.5"], "—", {}),
    ("c = 100 U, CFL 0.5", TG, {"resolution": 16, "c": 100.0, "cfl": 0.5}, ["--t-end", "0.5"],
     "test_sound_speed_from_below_the_flow_speed_to_100x_is_stable", {}),
    ("support 1.2 dx, lattice", TG, {"resolution": 16, "support": 1.2}, ["--t-end", "0.3"],
     "test_support_1_2_on_a_lattice_stops_on_energy_growth", {}),
    ("support 1.2 dx, disorder 0.25", TG, {"resolution": 16, "support": 1.2, "disorder": 0.25}, ["--steps", "40"],
     "test_support_1_2_on_a_disordered_lattice_stops_naming_the_neighbour_count", {}),
    ("support 1.2 dx, disorder 0.5", TG, {"resolution": 16, "support": 1.2, "disorder": 0.5}, ["--steps", "40"],
     "—", {}),
    ("support 3 dx (the case), lattice, to t = 0.3", TG, {"resolution": 16}, ["--t-end", "0.3"], "—", {}),
    ("support 4 dx, disorder 0.25, to t = 0.3", TG, {"resolution": 16, "support": 4.0, "disorder": 0.25},
     ["--t-end", "0.3"], "test_wide_support_and_strong_disorder_are_stable", {}),
    ("support 3 dx, disorder 0.5, to t = 0.3", TG, {"resolution": 16, "disorder": 0.5}, ["--t-end", "0.3"],
     "test_wide_support_and_strong_disorder_are_stable", {}),
    ("initial pressure 300 ρc² (a constant)", TG, {"resolution": 16}, ["--steps", "40"],
     "test_initial_pressure_of_300_rho_c2_is_only_a_warm_start", {'pressure = "taylor_green"': "pressure = 30000.0"}),
    ("background pressure +1 ρc²", TG, {"resolution": 16, "background_pressure": 100.0}, ["--t-end", "0.3"], "—", {}),
    ("background pressure −1 ρc²", TG, {"resolution": 16, "background_pressure": -100.0}, ["--t-end", "0.3"], "—", {}),
    ("background pressure +100 ρc²", TG, {"resolution": 16, "background_pressure": 1e4}, ["--t-end", "0.3"],
     "test_background_pressure_of_100_rho_c2_stops_on_energy_growth", {}),
    ("background pressure −100 ρc²", TG, {"resolution": 16, "background_pressure": -1e4}, ["--t-end", "0.3"], "—", {}),
    ("background pressure +300 ρc²", TG, {"resolution": 16, "background_pressure": 3e4}, ["--t-end", "0.3"], "—", {}),
    ("hydrostatic pressure 1 ρc² (water column, c = √(gH))", "hydrostatic", {"c": 3.13}, ["--steps", "40"], "—", {}),
    ("hydrostatic pressure 10 ρc² (c = √(gH)/3.2)", "hydrostatic", {"c": 0.978}, ["--steps", "40"], "—", {}),
    ("hydrostatic pressure 35 ρc² (c = √(gH)/5.5)", "hydrostatic", {"c": 0.569}, ["--steps", "40"], "—", {}),
    ("hydrostatic pressure 100 ρc² (c = √(gH)/10)", "hydrostatic", {"c": 0.313}, ["--steps", "40"],
     "test_hydrostatic_pressure_of_100_rho_c2_stops_naming_c", {}),
    ("isolated particle, no free surface (2D)", ("lone", 2, False), {}, ["--steps", "40"],
     "test_isolated_particle_without_a_free_surface_stops_naming_it", {}),
    ("isolated particle, no free surface (3D)", ("lone", 3, False), {}, ["--steps", "40"],
     "test_isolated_particle_without_a_free_surface_stops_naming_it", {}),
    ("isolated particle, free surface on (flies at p = 0)", ("lone", 2, True), {}, ["--steps", "30"],
     "test_isolated_particle_with_a_free_surface_flies_at_zero_pressure", {}),
    ("3D beyond the CFL limit (TG 10³, CFL 2)", "taylor_green_3d", {"resolution": 10, "cfl": 2.0}, ["--t-end", "2.0"],
     "test_3d_beyond_the_cfl_limit_stops_and_disordered_3d_is_stable", {}),
    ("3D, disorder 0.5 dx (TG 10³, 20 steps)", "taylor_green_3d", {"resolution": 10, "disorder": 0.5},
     ["--steps", "20"], "test_3d_beyond_the_cfl_limit_stops_and_disordered_3d_is_stable", {}),
    ("C1 at CFL 0.5, 16² (its h/L rule on)", TG, {"resolution": 16, "cfl": 0.5, **C1}, ["--steps", "30"],
     "test_c1.py::test_c1_cfl_rule_keeps_32x32_stable_where_the_plain_rule_blew_up", {}),
    ("C1 at CFL 0.5, 32² (its h/L rule on)", TG, {"cfl": 0.5, **C1}, ["--steps", "30"],
     "test_c1.py::test_c1_cfl_rule_keeps_32x32_stable_where_the_plain_rule_blew_up", {}),
    ("C1 with a fixed dt of 0.004 s (above 0.6 h²/(c L)), 16²", TG, {"resolution": 16, "dt": 0.004, **C1},
     ["--steps", "100"], "test_c1.py::test_fixed_dt_above_the_c1_limit_is_warned", {}),
    ("C1, disorder 0.5, support 2 dx (16², t = 0.1)", TG, {"resolution": 16, "support": 2.0, "disorder": 0.5, **C1},
     ["--t-end", "0.1"], "test_c1.py::test_c1_closure_failure_names_the_points_lambda_sees_as_boundaries", {}),
    ("C1, disorder 0.5, support 2.5 dx (16², t = 0.1)", TG,
     {"resolution": 16, "support": 2.5, "disorder": 0.5, **C1}, ["--t-end", "0.1"], "—", {}),
    ("C1, disorder 0.5, support 3 dx (16², t = 0.1)", TG, {"resolution": 16, "disorder": 0.5, **C1},
     ["--t-end", "0.1"], "—", {}),
    ("C0, disorder 0.5, support 2 dx (16², t = 0.1)", TG, {"resolution": 16, "support": 2.0, "disorder": 0.5},
     ["--t-end", "0.1"], "—", {}),
    ("C0, disorder 0.5, support 2.5 dx (16², t = 0.1)", TG, {"resolution": 16, "support": 2.5, "disorder": 0.5},
     ["--t-end", "0.1"], "—", {}),
    ("C0, disorder 0.5, support 3 dx (16², t = 0.1)", TG, {"resolution": 16, "disorder": 0.5}, ["--t-end", "0.1"],
     "—", {}),
    ("TG 32², CFL 1, shifting A = 2 (t = 0.5)", TG, {"cfl": 1.0, "shifting": 2.0}, ["--t-end", "0.5"], "—", {}),
    ("TG 32², CFL 1, no shifting (t = 0.5)", TG, {"cfl": 1.0}, ["--t-end", "0.5"], "—", {}),
    ("TG 48², CFL 0.5, no shifting (t = 0.5)", TG, {"resolution": 48, "cfl": 0.5}, ["--t-end", "0.5"], "—", {}),
    ("C1 with a free surface (elliptic drop)", "elliptic_drop", C1, ["--steps", "5"],
     "test_case_validation.py::test_c1_refuses_free_surfaces_and_walls", {}),
]
OUTCOMES = {0: "stable", 2: "refused at input", 4: "stop"}


def _case_text(base, knobs, edits):
    """(case TOML text, extra CLI arguments, lone-particle velocity or None)."""
    from parsph.case import find_case
    from parsph.studies.knobs import apply_knobs, toml_dump
    if isinstance(base, tuple):
        _, dim, surface = base
        v = [0.5, -0.25, 0.125][:dim]
        text = LONE.format(dim=dim, lo=[0.0] * dim, up=[4.0] * dim, blo=[1.0] * dim, bup=[1.6] * dim,
                           plo=[3.0] * dim, pup=[3.1] * dim, vel=v,
                           surface="[free_surface]\ndetect = true" if surface else "")
        return text, [], np.array(v)
    # the plain model's extremes (measured so before the standard regularisation; docs/stability.md)
    doc, args = apply_knobs(tomllib.loads(pathlib.Path(find_case(base)).read_text()), {"regularisation": "none"} | knobs)
    text = toml_dump(doc)
    for a, b in edits.items():
        if a not in text:
            raise SystemExit(f"parsph.benchmarks.extremes: {a!r} not in the case {base}")
        text = text.replace(a, b)
    return text, args, None


def _message(stderr, out):
    """The warnings and the diagnosis (every line from `parsph: error:` on, joined; where the
    offending state was written is left out, the output directory shown as OUT)."""
    warn = [" ".join(w.split()) for w in re.findall(r"(?m)^(?:parsph: )?warning: (.*)$", stderr)]
    m = re.search(r"parsph: error: (.*)", stderr, re.S)
    err = " ".join(m.group(1).split()).split(" offending state")[0] if m else ""
    return " ".join([f"warning: {w}" for w in warn] + ([err] if err else [])).replace(out, "OUT")


def measure(name, base, knobs, run, test, edits):
    """One row: the run's outcome and measurements."""
    import h5py
    from parsph.case import load_case
    text, args, v_lone = _case_text(base, knobs, edits)
    row = {"extreme": name, "test": test}
    from parsph.studies.harness import launch
    # every step written: the last output is the last good state, whatever step a run stops at
    with launch(text, name=base if isinstance(base, str) else "lone", args=["--output-every", "1", *run, *args],
                timeout=1800, prefix="parsph-extreme-") as r:
        proc, path, out = r.proc, str(r.case_file), str(r.out)
        row["status"] = proc.returncode
        row["outcome"] = OUTCOMES.get(proc.returncode, f"failed (exit {proc.returncode})")
        row["message"] = _message(proc.stdout + proc.stderr, out).replace(path, "CASE")
        if "Traceback" in proc.stderr:
            row["outcome"] = "traceback"
        diag = os.path.join(out, "diagnostics.csv")
        if os.path.exists(diag):
            rows = list(csv.DictReader(open(diag)))
            E = np.array([float(r["total"]) for r in rows])
            K0 = float(rows[0]["kinetic"])
            row["steps"], row["t"] = int(rows[-1]["step"]), float(rows[-1]["t"])
            if K0 > 0 and v_lone is None:      # the lone particle's E_k(0) is not the scene's scale
                row["max_energy_error"] = float(np.abs(E - E[0]).max() / K0)
                row["energy_change"] = float((E[-1] - E[0]) / K0)
            row["newton"] = float(np.mean([float(r["newton"]) for r in rows[1:]])) if len(rows) > 1 else ""
        files = sorted(f for f in glob.glob(os.path.join(out, "data", "*.h5")) if not f.endswith("topology.h5"))
        if files:
            with h5py.File(files[-1], "r") as h:
                x, v, m, t = h["position"][:], h["velocity"][:], h["mass"][:], float(h.attrs["time"])
                ids, p = h["id"][:], h["pressure"][:]
                finite = all(np.isfinite(h[k][...]).all() for k in ("position", "velocity", "pressure"))
            row["finite_output"] = finite
            if base == TG:                     # 2D: an exact solution (the 3D vortex has none)
                from parsph.exact import exact
                case = load_case(path)
                dim = case.dimension
                ve, _ = exact(case, x[:, :dim], t)
                vv = v[:, :dim]
                row["velocity_L2"] = float(np.sqrt((m * ((vv - ve) ** 2).sum(1)).sum() / (m * (ve ** 2).sum(1)).sum()))
            if v_lone is not None and proc.returncode == 0:
                dim = len(v_lone)
                k = int(np.flatnonzero(ids == 6 ** dim)[0])
                row["lone_drift"] = float(np.abs(x[k, :dim] - (3.05 + v_lone * t)).max())
                row["lone_pressure"] = float(p[k])
    return row


def markdown(rows):
    from parsph.reporting import table

    def g(r, k, fmt):
        v = r.get(k, "")
        return fmt.format(float(v)) if v not in ("", None) else ""

    def what(r):
        out = []
        if r.get("lone_drift", "") != "":
            out.append(f"|x − (x0 + v t)| ≤ {float(r['lone_drift']):.1e} m, p = {float(r['lone_pressure']):g}")
        msg = str(r.get("message", ""))
        if msg:
            out.append(msg[:400] + ("…" if len(msg) > 400 else ""))
        return "; ".join(out).replace("|", "\\|")
    return table(["extreme", "outcome", "exit", "steps", "t", "max \\|E − E0\\|/E_k(0)", "(E_end − E0)/E_k(0)",
                  "velocity L2", "Newton/step", "diagnosis or measurement", "test"],
                 [[r["extreme"], r["outcome"], r.get("status", ""), r.get("steps", ""), g(r, "t", "{:.3g}"),
                   g(r, "max_energy_error", "{:.2e}"), g(r, "energy_change", "{:+.2e}"), g(r, "velocity_L2", "{:.3f}"),
                   g(r, "newton", "{:.2f}"), what(r), f"`{r['test']}`" if r["test"] != "—" else "—"] for r in rows])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="+", default=None, help="run the rows whose name contains any of these")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--markdown", default=None, help="write the table between the EXTREMES markers of this file")
    ap.add_argument("--replot", default=None, metavar="CSV", help="no runs: the table from an earlier --csv")
    args = ap.parse_args(argv)
    from parsph.reporting import needs_csv, publish, read_csv
    if not args.replot:
        needs_csv(ap, args)
    if args.replot:
        rows = read_csv(args.replot)
    else:
        rows = []
        for spec in EXTREMES:
            if args.only and not any(s in spec[0] for s in args.only):
                continue
            rows.append(measure(*spec))
            print(rows[-1], flush=True)
    publish(markdown(rows), rows, args.csv, args.markdown, "EXTREMES", "parsph.benchmarks.extremes", argv,
            render=f"--replot {args.replot or args.csv} --markdown {args.markdown}")
    return rows


if __name__ == "__main__":
    main()
