"""Dam-break validation against published experiments: the surge front.

    python -m parsph.studies.dambreak OUTPUT_DIR [--a 0.5] [--csv CSV] [--png front.png] [--snapshots snap.png] [--markdown FILE]
    python -m parsph.studies.dambreak --replot CSV [--png front.png] [--markdown FILE]
    python -m parsph.studies.dambreak --study-csv CSV [--markdown FILE]

Reads the HDF5 steps a run of `dam_break_2d` wrote, takes the front as the largest x of
a fluid particle plus half a spacing (the particle's own extent), and compares
Z = z_front / a against T = t sqrt(2 g / a) with Martin & Moyce (1952) and Koshizuka &
Oka (1996) (parsph/studies/data). Prints the table and the
RMS difference over the data's T range.
"""
import argparse
import csv
import glob
import json
import os

import numpy as np
from parsph.core.kinds import KIND_FLUID

DATA = os.path.join(os.path.dirname(__file__), "data")


def reference():
    """{'Martin & Moyce 1952': (T, Z), 'Koshizuka & Oka 1996': (T, Z)} surge-front data."""
    mm = [r for r in csv.reader(open(os.path.join(DATA, "martin_moyce_1952.csv"))) if r and r[0] == "front"]
    ko = [r for r in csv.reader(open(os.path.join(DATA, "koshizuka_oka_1996.csv"))) if r and not r[0].startswith("#")]
    return {"Martin & Moyce 1952": (np.array([float(r[1]) for r in mm]), np.array([float(r[2]) for r in mm])),
            "Koshizuka & Oka 1996": (np.array([float(r[0]) for r in ko]), np.array([float(r[1]) for r in ko]))}


def front_history(directory):
    """(t (s), front x (m)) of a run's output steps."""
    import h5py
    run = json.load(open(os.path.join(directory, "run.json")))
    dx = run["case"]["spacing"]
    out = []
    for f in sorted(g for g in glob.glob(os.path.join(directory, "data", "*.h5")) if "topology" not in g):
        with h5py.File(f, "r") as h:
            fluid = h["kind"][:] == KIND_FLUID
            out.append((float(h.attrs["time"]), float(h["position"][:, 0][fluid].max()) + 0.5 * dx))
    return np.array(out)


def compare(directory, a, g=9.81):
    """Rows (source, T, Z_data, Z_parsph) for every data point inside the run's time span."""
    hist = front_history(directory)
    T = hist[:, 0] * np.sqrt(2 * g / a)
    Z = hist[:, 1] / a
    rows = []
    for name, (Td, Zd) in reference().items():
        for t, z in zip(Td, Zd):
            if T[0] <= t <= T[-1]:
                rows.append((name, t, z, float(np.interp(t, T, Z))))
    return rows, (T, Z)


def _num(row, key, fmt=".3f"):
    """A study row's number formatted, or "" where the run stopped before it was measured."""
    return format(float(row[key]), fmt) if row.get(key) not in (None, "") else ""


def neighbour_mean(x, q, V, h, kernel):
    """(n,) the Shepard mean of q over each particle's neighbours within h but itself,
    sum_j V_j q_j W_ij / sum_j V_j W_ij (NaN without neighbours): what p minus it leaves is
    the particle-scale part. x (n, d) m, q (n,), V (n,) m^d, kernel: a parsph kernel."""
    from parsph.core.neighbours import find_pairs
    pairs = find_pairs(np.ascontiguousarray(x), len(x), h)
    other = pairs.a != pairs.b
    a, b = pairs.a[other], pairs.b[other]
    w = V[b] * kernel.value(pairs.r[other], h, x.shape[1])
    den = np.bincount(a, weights=w, minlength=len(x))
    num = np.bincount(a, weights=w * q[b], minlength=len(x))
    return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


def pressure_history(directory, height, g=9.81, far_wall=None):
    """Per output step of a run: (t (s), particle-scale pressure noise, max wall pressure,
    front x (m), the noise's parts on the free-surface rows, the fluid by the walls and the
    rest, the share of its mean square carried by the 10 particles of largest deviation, and
    that largest one's pressure, surface weight and number of fluid neighbours), the
    pressures / (rho0 g height); (n_outputs, 11).

    The noise is the RMS over fluid particles of p_i minus the Shepard average of p over
    fluid neighbours within the support, sum_j V_j p_j W_ij / sum_j V_j W_ij (j != i): what a
    user colouring particles by pressure sees as speckle, not as a field. Its parts split
    the same mean square by where a particle is: a surface row (weight > 0), else within one
    support of a wall particle, else the bulk; each part is sqrt(sum over the part / N), so
    the three squared add up to the noise squared. The wall maximum is over wall particles
    (their closure pressures)."""
    import h5py
    from parsph.core.kernels import get_kernel
    run = json.load(open(os.path.join(directory, "run.json")))
    case = run["case"]
    h, rho0, dim = case["support_radius"], case["rho0"], case["dimension"]
    kernel = get_kernel(case["kernel"])
    scale = rho0 * g * height
    out = []
    for f in sorted(q for q in glob.glob(os.path.join(directory, "data", "*.h5")) if "topology" not in q):
        with h5py.File(f, "r") as d:
            kind, x, p, V = d["kind"][:], d["position"][:, :dim], d["pressure"][:], d["volume"][:]
            surface = d["surface"][:] if "surface" in d else np.zeros(len(kind))
            t = float(d.attrs["time"])
        fl = np.flatnonzero(kind == KIND_FLUID)
        xf, pf = x[fl], p[fl]
        mean = neighbour_mean(xf, pf, V[fl], h, kernel)
        ok = np.isfinite(mean)
        dev2 = np.where(ok, pf - np.where(ok, mean, 0.0), 0.0) ** 2
        count = max(int(ok.sum()), 1)
        noise = float(np.sqrt(dev2.sum() / count)) / scale
        wall = kind != KIND_FLUID
        on_surface = surface[fl] > 0
        by_wall = ~on_surface & _near(xf, x[wall], h)
        parts = [float(np.sqrt(dev2[m].sum() / count)) / scale for m in (on_surface, by_wall, ~on_surface & ~by_wall)]
        order = np.argsort(-dev2)
        top = float(dev2[order[:10]].sum() / dev2.sum()) if dev2.sum() > 0 else 0.0
        worst = order[0]
        crowd = int(np.count_nonzero(((xf - xf[worst]) ** 2).sum(axis=1) < h * h)) - 1
        out.append((t, noise, float(p[wall].max()) / scale if wall.any() else 0.0, float(xf[:, 0].max()), *parts,
                    top, float(pf[worst]) / scale, float(surface[fl][worst]), crowd))
    return np.array(out)


def _near(x, y, h):
    """(len(x),) bool: a point of y within h of each point of x (m)."""
    if len(y) == 0:
        return np.zeros(len(x), bool)
    from scipy.spatial import cKDTree
    return np.isfinite(cKDTree(y).query(x, k=1, distance_upper_bound=h)[0])


def snapshots(directory, png):
    """Three output steps (a quarter, half, end): fluid coloured by pressure, walls grey,
    free-surface particles (weight >= 0.5) circled."""
    import h5py
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    files = sorted(g for g in glob.glob(os.path.join(directory, "data", "*.h5")) if "topology" not in g)
    pick = [files[len(files) // 4], files[len(files) // 2], files[-1]]
    fig, axes = plt.subplots(3, 1, figsize=(5.6, 7.2), constrained_layout=True)
    for ax, f in zip(axes, pick):
        with h5py.File(f, "r") as h:
            x, p, k = h["position"][:], h["pressure"][:], h["kind"][:]
            s = h["surface"][:] if "surface" in h else np.zeros(len(k))
            t = float(h.attrs["time"])
        wall, fluid = k != 0, k == 0
        ax.scatter(x[wall, 0], x[wall, 1], s=3, c="0.6")
        sc = ax.scatter(x[fluid, 0], x[fluid, 1], s=5, c=p[fluid], cmap="viridis", vmin=0, vmax=np.percentile(p[fluid], 99))
        top = fluid & (s >= 0.5)
        ax.scatter(x[top, 0], x[top, 1], s=14, facecolors="none", edgecolors="r", linewidths=0.6)
        ax.set_title(f"t = {t:.3f} s (free surface s >= 0.5 circled)", fontsize=9)
        ax.set_aspect("equal")
    fig.colorbar(sc, ax=axes, shrink=0.6, label="p [Pa]")
    fig.savefig(png, dpi=70)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("directory", nargs="?", default=None)
    ap.add_argument("--study-csv", default=None, metavar="CSV",
                    help="instead of a run: the spacing table of a `parsph.studies.study dam_break_2d --sweep spacing=...` "
                         "CSV (DAMBREAK_SPACING markers with --markdown)")
    ap.add_argument("--a", type=float, default=0.5, help="initial column width (m)")
    ap.add_argument("--png", default=None, help="figure of the front against the data")
    ap.add_argument("--snapshots", default=None, help="figure of three output steps")
    ap.add_argument("--markdown", default=None, help="write the tables between the DAMBREAK markers of this file")
    ap.add_argument("--csv", default=None, help="the comparison's records (what --replot renders)")
    ap.add_argument("--replot", default=None, metavar="CSV", help="no run directory: the tables and figure from --csv")
    args = ap.parse_args(argv)
    if args.study_csv:
        import sys
        from parsph.reporting import table, write_generated
        rows = list(csv.DictReader(open(args.study_csv)))
        knobs = [k for k in ("filter", "walls", "slip", "c", "cfl", "wall_lag", "fluid_tension", "artificial_viscosity",
                                    "damping", "hyperviscosity", "ksp_rtol", "petsc.volume_tol", "petsc.volume_rtol")
                 if k in rows[0] and any(r[k] != "" for r in rows)]
        extra = [(k, head) for k, head in (("wall_p_max_before", "max wall p / (ρ₀gH) before the far wall"),
                                           ("noise_max", "max noise p / (ρ₀gH)"),
                                           ("budget_max", "max \\|budget\\| / energy moved"),
                                           ("surface_work_max", "max \\|free-surface + dry-wall + target work\\| / energy moved"))
                 if k in rows[0] and any(r[k] != "" for r in rows)]
        split = "noise_surface" in rows[0] and any(r["noise_surface"] != "" for r in rows)
        text = table(["dx [m]"] + knobs + ["fluid + wall particles", "steps", "front RMS vs Martin & Moyce",
                                           "vs Koshizuka & Oka"] + [h for _, h in extra] +
                     (["max noise's surface / by-wall / bulk parts"] if split else []) +
                     ["Newton / KSP per step", "time loop [s]"],
                     [[r["dx"]] + [r[k] for k in knobs] + [r.get("N", ""), r["steps"] or r.get("outcome", ""), _num(r, "front_rms_MM"),
                       _num(r, "front_rms_KO")] + [_num(r, k, ".1e" if k in ("budget_max", "surface_work_max") else ".3f")
                                                   for k, _ in extra] +
                      ([" / ".join(_num(r, k) for k in ("noise_surface", "noise_walls", "noise_bulk"))
                        if r.get("noise_surface") else ""] if split else []) +
                      [f"{float(r['newton']):.2f} / {float(r['ksp']):.1f}" if r.get("newton") else "", _num(r, "loop_s", ".1f")]
                      for r in rows])
        print(text)
        if args.markdown:
            marker = ("DAMBREAK_LAG" if "wall_lag" in knobs else "DAMBREAK_TENSION" if "fluid_tension" in knobs
                      else "DAMBREAK_RTOL" if "petsc.volume_rtol" in knobs
                      else "DAMBREAK_TOLERANCE" if {"ksp_rtol", "petsc.volume_tol"} & set(knobs)
                      else "DAMBREAK_WALLS" if {"walls", "slip"} & set(knobs)
                      else "DAMBREAK_STEP" if {"c", "cfl"} & set(knobs)
                      else "DAMBREAK_HYPER" if "hyperviscosity" in knobs
                      else "DAMBREAK_DAMPING" if {"damping", "artificial_viscosity"} & set(knobs)
                      else "DAMBREAK_FILTER" if knobs else "DAMBREAK_SPACING")
            write_generated(args.markdown, marker, text,
                            "python -m parsph.studies.dambreak " + " ".join(argv or sys.argv[1:]))
        return 0
    if args.replot:
        from parsph.reporting import read_csv
        records = read_csv(args.replot)
    elif args.directory is None:
        ap.error("give the output directory of a run (or --replot CSV, or --study-csv)")
    else:
        if args.markdown and not args.csv:
            ap.error("--markdown needs --csv: the table in the docs is rendered from that CSV (--replot)")
        records = measure(args.directory, args.a)
        if args.csv:
            from parsph.reporting import write_csv
            write_csv(args.csv, records)
    text = tables(records)
    print(text)
    if args.markdown:
        from parsph.reporting import write_generated
        png = f" --png {args.png}" if args.png else ""
        write_generated(args.markdown, "DAMBREAK", text, f"python -m parsph.studies.dambreak --replot "
                        f"{args.replot or args.csv}{png} --markdown {args.markdown}")
    if args.png:
        front_figure(records, args.png)
    if args.snapshots:
        if not args.directory:
            ap.error("--snapshots needs the run's directory")
        snapshots(args.directory, args.snapshots)
    return 0


def measure(directory, a):
    """The records of a run's comparison (for the CSV): every data point inside the run
    ("point": source, T, Z_data, Z_parsph), the run's front ("curve": T, Z_parsph) and the
    pressure facts ("pressure": quantity, value, T), pressures / (rho0 g 2a), to T = 3."""
    rows, (T, Z) = compare(directory, a)
    records = [{"kind": "point", "source": n, "T": t, "Z_data": zd, "Z_parsph": zp} for n, t, zd, zp in rows]
    records += [{"kind": "curve", "T": t, "Z_parsph": z} for t, z in zip(T, Z)]
    hist = pressure_history(directory, 2 * a)
    Th = hist[:, 0] * np.sqrt(2 * 9.81 / a)
    upto = Th <= 3.0 + 1e-9
    reach = hist[:, 3] >= 5 * a - 0.05 * a       # the surge at the far wall (5a)
    before = upto & ~reach
    for q, vals, at in (("noise at T = 0", hist[:1, 1], Th[:1]), ("noise max", hist[upto, 1], Th[upto]),
                        ("wall max before the far wall", hist[before, 2], Th[before])):
        k = int(np.argmax(vals))
        records.append({"kind": "pressure", "quantity": q, "value": float(vals[k]), "T": float(at[k])})
    return records


def tables(records):
    """The markdown of the comparison from its records (measure)."""
    pts = [r for r in records if r["kind"] == "point"]
    lines = ["| source | T | Z data | Z parsph | difference |", "|---|---|---|---|---|"]
    for r in pts:
        lines.append(f"| {r['source']} | {r['T']:.2f} | {r['Z_data']:.3f} | {r['Z_parsph']:.3f} | "
                     f"{r['Z_parsph'] - r['Z_data']:+.3f} |")
    lines += ["", "| data | front RMS difference | max | points |", "|---|---|---|---|"]
    for name in reference():
        d = np.array([r["Z_parsph"] - r["Z_data"] for r in pts if r["source"] == name])
        if len(d):
            lines.append(f"| {name} | {np.sqrt((d ** 2).mean()):.3f} | {np.abs(d).max():.3f} | {len(d)} |")
    pr = {r["quantity"]: r for r in records if r["kind"] == "pressure"}
    lines += ["", "| pressure / (ρ₀ g 2a), to T = 3 | value | at T |", "|---|---|---|",
              f"| particle-scale noise at T = 0 | {pr['noise at T = 0']['value']:.3f} | 0 |",
              f"| particle-scale noise, max | {pr['noise max']['value']:.3f} | {pr['noise max']['T']:.2f} |",
              f"| wall pressure, max before the surge reaches the far wall | "
              f"{pr['wall max before the far wall']['value']:.2f} | {pr['wall max before the far wall']['T']:.2f} |"]
    return "\n".join(lines)


def front_figure(records, png):
    """The run's front Z(T) against the data."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    curve = [r for r in records if r["kind"] == "curve"]
    T, Z = np.array([r["T"] for r in curve]), np.array([r["Z_parsph"] for r in curve])
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(T, Z, "k-", label="parsph")
    for name, (Td, Zd) in reference().items():
        ax.plot(Td, Zd, "o", label=name)
    ax.set_xlabel("T = t sqrt(2g/a)")
    ax.set_ylabel("Z = z/a")
    ax.set_xlim(0, T[-1])
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
