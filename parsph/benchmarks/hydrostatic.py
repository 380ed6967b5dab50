"""The hydrostatic tank at rest over a long time: bulk pressure error against rho0 g (H - y)
with each target rule, to t = 10 s by default, and what it is made of: its level (the mean
offset) and its particle-scale part (p minus the Shepard mean of its neighbours).

    python -m parsph.benchmarks.hydrostatic [--t-end 10] [--targets initial reference] [--spacing DX] [--walls MODEL ...]
           [--disorder D ...]
           [--damping 0 0.2] [--fluid-tension true false] [--volume-rtol 0 0.01] [--every N] [--wall-layers K] [--csv FILE] [--markdown FILE] [--marker NAME] [--replot CSV]

Runs cases/hydrostatic.toml (20 x 20, a free surface, three wall layers) with `[closure]
targets` set to each value and reports, at every output step (every 2000 steps), the
relative RMS error of the fluid pressure below 0.7 H (the bulk), the largest |v| (m/s)
and the free surface's height change (m): the issue-17 target is <= 1 % at t = 10 s with
targets = "reference" (each particle's target the lattice volume, not its initial one).
"""
import argparse
import glob
import pathlib

import numpy as np

from parsph.core.kinds import KIND_FLUID


def bulk_error(path, rho0=1000.0, g=9.81, H=1.0):
    """(t, relative RMS pressure error below 0.7 H, max |v|, top fluid y) of one output file."""
    t, err, vmax, top, _, _ = bulk_parts(path, rho0, g, H)
    return t, err, vmax, top


def bulk_parts(path, rho0=1000.0, g=9.81, H=1.0, h=None, kernel="wendland_c2"):
    """bulk_error's four values, then what the error is made of, both over the same bulk and
    mean exact pressure: its level (the mean of p - rho0 g (H - y), signed) and its
    particle-scale part (the RMS of p minus the Shepard mean of the fluid neighbours'
    pressures within h, parsph.studies.dambreak.neighbour_mean; NaN without h)."""
    import h5py
    with h5py.File(path, "r") as d:
        fl = d["kind"][:] == KIND_FLUID
        x, p = d["position"][:][fl], d["pressure"][:][fl]
        V = d["volume"][:][fl]
        v = np.sqrt((d["velocity"][:][fl] ** 2).sum(axis=1))
        t = float(d.attrs["time"])
    y = x[:, 1]
    exact = rho0 * g * (H - y)
    bulk = y < 0.7 * H
    scale = exact[bulk].mean()
    err = float(np.sqrt(((p - exact)[bulk] ** 2).mean()) / scale)
    level = float((p - exact)[bulk].mean() / scale)
    speckle = np.nan
    if h:
        from parsph.core.kernels import get_kernel
        from parsph.studies.dambreak import neighbour_mean
        mean = neighbour_mean(x, p, V, h, get_kernel(kernel))
        speckle = float(np.sqrt(((p - mean)[bulk] ** 2).mean()) / scale)
    return t, err, float(v.max()), float(y.max()), level, speckle


def run(targets, t_end, every=2000, spacing=None, wall_layers=None, damping=0.0, walls=None, disorder=0.0,
        fluid_tension=None, volume_rtol=None):
    import tomllib
    from parsph.case import find_case
    from parsph.studies.harness import launch
    doc = tomllib.loads(pathlib.Path(find_case("hydrostatic")).read_text())
    doc["closure"] = dict(doc.get("closure", {}), targets=targets)
    if walls:
        doc["walls"] = {"model": walls}
    if damping:
        doc["closure"]["damping"] = damping
    if fluid_tension is not None:
        doc["free_surface"] = dict(doc["free_surface"], fluid_tension=fluid_tension)
    tag = {"fluid_tension": "" if fluid_tension is None else str(fluid_tension).lower()}
    if volume_rtol is not None:       # the closure's relative stop (docs/theory.md, "The closure's tolerance")
        doc["closure"]["petsc"] = dict(doc["closure"].get("petsc", {}), volume_rtol=volume_rtol)
        tag["volume_rtol"] = volume_rtol
    if disorder:
        from parsph.studies.knobs import apply_knobs
        doc, _ = apply_knobs(doc, {"disorder": disorder})     # every fluid block, fraction of dx
    doc["time"]["t_end"] = t_end
    if spacing:
        doc["particles"]["spacing"] = spacing
    if wall_layers:
        # walls (and the domain's margin) this many spacings thick instead of the case's 0.15 m
        t = wall_layers * doc["particles"]["spacing"]
        thick = {-0.15: -t, 1.15: 1.0 + t}
        for block in [doc["domain"]] + doc["wall"]:
            for k in ("lower", "upper"):
                block[k] = [thick.get(round(v, 6), v) for v in block[k]]
    doc["output"] = dict(doc.get("output", {}), every=every, progress_every=100000)
    with launch(doc, name="hydrostatic", prefix="parsph-hydrostatic-") as run:
        if not run.ok:
            return [{"targets": targets, "damping": damping, "walls": walls or "", "disorder": disorder,
                     "error": run.failure()} | tag]
        files = sorted(f for f in glob.glob(str(run.out / "data" / "*.h5")) if "topology" not in f)
        rows = []
        y0 = None
        h = doc["particles"]["spacing"] * doc.get("kernel", {}).get("support", 3.0)
        for f in files:
            t, err, vmax, top, level, speckle = bulk_parts(f, h=h, kernel=doc.get("kernel", {}).get("name", "wendland_c2"))
            y0 = top if y0 is None else y0
            rows.append({"targets": targets, "damping": damping, "walls": walls or "", "disorder": disorder,
                         "spacing": doc["particles"]["spacing"],
                         "wall_layers": wall_layers or round(0.15 / doc["particles"]["spacing"]), "t": t, "bulk_error": err,
                         "v_max": vmax, "surface_change": top - y0, "bulk_level": level, "bulk_particle_scale": speckle} | tag)
        return rows


PARTS = ("bulk_level", "bulk_particle_scale")


def _percent(v, signed):
    return "" if not isinstance(v, float) or v != v else (f"{100 * v:+.2f} %" if signed else f"{100 * v:.2f} %")


def markdown(rows):
    from parsph.reporting import table
    out = []
    walls = any(r.get("walls") for r in rows)
    split = any(r.get(k) not in (None, "") for r in rows for k in PARTS)     # CSVs written before the split: none
    for r in rows:
        if "error" in r:
            out.append([r["targets"], r.get("damping", 0), r.get("spacing", ""), r.get("wall_layers", ""), "", r["error"][:80]]
                       + [""] * (len(PARTS) if split else 0) + ["", ""])
        else:
            parts = [_percent(r.get(k), k == "bulk_level") for k in PARTS] if split else []
            out.append([r["targets"], f"{r.get('damping', 0):g}", f"{r.get('spacing', 0.05):g}", r.get("wall_layers", round(0.15 / r.get("spacing", 0.05))),
                        f"{r['t']:.2f}", f"{100 * r['bulk_error']:.2f} %"] + parts + [f"{r['v_max']:.2e}",
                        f"{r['surface_change']:+.1e}"])
    if walls:
        out = [[r.get("walls") or "volume"] + o for r, o in zip(rows, out)]
    tension = any(r.get("fluid_tension") not in (None, "") for r in rows)
    if tension:
        out = [[str(r.get("fluid_tension", "")).lower()] + o for r, o in zip(rows, out)]
    rtol = any(r.get("volume_rtol") not in (None, "") for r in rows)
    if rtol:
        out = [[f"{float(r['volume_rtol']):g}" if r.get("volume_rtol") not in (None, "") else ""] + o
               for r, o in zip(rows, out)]
    disorder = any(r.get("disorder") not in (None, "", 0, 0.0) for r in rows)
    if disorder:
        out = [[f"{float(r.get('disorder') or 0):g}"] + o for r, o in zip(rows, out)]
    return table((["disorder [dx]"] if disorder else []) + (["volume_rtol"] if rtol else []) + (["walls"] if walls else [])
                 + (["fluid_tension"] if tension else []) + ["targets", "damping", "dx [m]", "wall layers", "t [s]", "bulk pressure error"]
                 + (["of it: level", "of it: particle scale"] if split else []) + ["max \\|v\\| [m/s]", "surface height change [m]"], out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--t-end", type=float, default=10.0)
    ap.add_argument("--targets", nargs="+", default=["initial", "reference"])
    ap.add_argument("--every", type=int, default=2000, help="output every this many steps")
    ap.add_argument("--spacing", type=float, default=None, help="the particle spacing (m; the case's 0.05: 20 x 20)")
    ap.add_argument("--wall-layers", type=int, default=None, help="walls this many spacings thick (the case: 0.15 m)")
    ap.add_argument("--damping", type=float, nargs="+", default=[0.0],
                    help="[closure] damping values (each target rule runs with each)")
    ap.add_argument("--walls", nargs="+", default=[None], metavar="MODEL",
                    help="boundary models ([walls] model), one run each (default: the case's)")
    ap.add_argument("--disorder", type=float, nargs="+", default=[0.0],
                    help="[[fluid]] disorder of the column (fraction of dx), one run each")
    ap.add_argument("--fluid-tension", nargs="+", default=[None], choices=["true", "false"],
                    help="[free_surface] fluid_tension, one run each (default: the case's)")
    ap.add_argument("--volume-rtol", type=float, nargs="+", default=[None],
                    help="-pressure_volume_rtol values, one run each (default: the closure's)")
    ap.add_argument("--marker", default="HYDROSTATIC", help="the markers of --markdown to write between")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--markdown", default=None, help="write the table between the HYDROSTATIC markers of this file")
    ap.add_argument("--replot", nargs="+", default=None, metavar="CSV", help="no runs: the table from earlier --csv files")
    args = ap.parse_args(argv)
    from parsph.reporting import publish, read_csv
    if args.replot:
        rows = [r for path in args.replot for r in read_csv(path)]
    else:
        rows = [r for tg in args.targets for b in args.damping for w in args.walls for d in args.disorder
                for ft in args.fluid_tension for vr in args.volume_rtol
                for r in run(tg, args.t_end, args.every, args.spacing, args.wall_layers, b, w, d,
                             None if ft is None else ft == "true", vr)]
    publish(markdown(rows), rows, args.csv, args.markdown, args.marker, "parsph.benchmarks.hydrostatic", argv)
    return rows


if __name__ == "__main__":
    main()
