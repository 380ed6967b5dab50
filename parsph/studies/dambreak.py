"""Dam-break validation against published experiments: the surge front.

    python -m parsph.studies.dambreak OUTPUT_DIR [--a 0.5] [--png front.png] [--snapshots snap.png] [--markdown FILE]
    python -m parsph.studies.dambreak --study-csv CSV [--markdown FILE]

Reads the HDF5 steps a run of `dam_break_2d` wrote, takes the front as the largest x of
a fluid particle plus half a spacing (the particle's own extent), and compares
Z = z_front / a against T = t sqrt(2 g / a) with Martin & Moyce (1952) and Koshizuka &
Oka (1996) (../shared/reference-data, copied to parsph/studies/data). Prints the table and the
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


def pressure_history(directory, height, g=9.81, far_wall=None):
    """Per output step of a run: (t (s), particle-scale pressure noise, max wall pressure,
    front x (m)), the pressures / (rho0 g height).

    The noise is the RMS over fluid particles of p_i minus the Shepard average of p over
    fluid neighbours within the support, sum_j V_j p_j W_ij / sum_j V_j W_ij (j != i): what a
    user colouring particles by pressure sees as speckle, not as a field. The wall maximum is
    over wall particles (their closure pressures)."""
    import h5py
    from parsph.core import c0
    from parsph.core.kernels import get_kernel
    from parsph.core.neighbours import find_pairs
    run = json.load(open(os.path.join(directory, "run.json")))
    case = run["case"]
    h, rho0, dim = case["support_radius"], case["rho0"], case["dimension"]
    kernel = get_kernel(case["kernel"])
    scale = rho0 * g * height
    out = []
    for f in sorted(q for q in glob.glob(os.path.join(directory, "data", "*.h5")) if "topology" not in q):
        with h5py.File(f, "r") as d:
            kind, x, p, V = d["kind"][:], d["position"][:, :dim], d["pressure"][:], d["volume"][:]
            t = float(d.attrs["time"])
        fl = np.flatnonzero(kind == KIND_FLUID)
        xf, pf, Vf = x[fl], p[fl], V[fl]
        pairs = find_pairs(np.ascontiguousarray(xf), len(xf), h)
        other = pairs.a != pairs.b
        a, b = pairs.a[other], pairs.b[other]
        w = Vf[b] * kernel.value(pairs.r[other], h, dim)
        den = np.bincount(a, weights=w, minlength=len(xf))
        num = np.bincount(a, weights=w * pf[b], minlength=len(xf))
        ok = den > 0
        noise = float(np.sqrt(np.mean((pf[ok] - num[ok] / den[ok]) ** 2))) / scale if ok.any() else 0.0
        wall = kind != KIND_FLUID
        out.append((t, noise, float(p[wall].max()) / scale if wall.any() else 0.0, float(xf[:, 0].max())))
    return np.array(out)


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
    args = ap.parse_args(argv)
    if args.study_csv:
        import sys
        from parsph.benchmarks.report import table, write_generated
        rows = list(csv.DictReader(open(args.study_csv)))
        knobs = [k for k in ("filter",) if k in rows[0] and any(r[k] != "" for r in rows)]
        text = table(["dx [m]"] + knobs + ["fluid + wall particles", "steps", "front RMS vs Martin & Moyce",
                                           "vs Koshizuka & Oka", "Newton / KSP per step", "time loop [s]"],
                     [[r["dx"]] + [r[k] for k in knobs] + [r["N"], r["steps"], f"{float(r['front_rms_MM']):.3f}",
                       f"{float(r['front_rms_KO']):.3f}", f"{float(r['newton']):.2f} / {float(r['ksp']):.1f}",
                       f"{float(r['loop_s']):.1f}"] for r in rows])
        print(text)
        if args.markdown:
            write_generated(args.markdown, "DAMBREAK_FILTER" if knobs else "DAMBREAK_SPACING", text,
                            "python -m parsph.studies.dambreak " + " ".join(argv or sys.argv[1:]))
        return 0
    if args.directory is None:
        ap.error("give the output directory of a run (or --study-csv)")
    rows, (T, Z) = compare(args.directory, args.a)
    lines = ["| source | T | Z data | Z parsph | difference |", "|---|---|---|---|---|"]
    for name, t, zd, zp in rows:
        lines.append(f"| {name} | {t:.2f} | {zd:.3f} | {zp:.3f} | {zp - zd:+.3f} |")
    lines += ["", "| data | front RMS difference | max | points |", "|---|---|---|---|"]
    for name in reference():
        d = np.array([zp - zd for n, t, zd, zp in rows if n == name])
        if len(d):
            lines.append(f"| {name} | {np.sqrt((d ** 2).mean()):.3f} | {np.abs(d).max():.3f} | {len(d)} |")
    # pressures in units of rho0 g (column height 2a), to T = 3
    hist = pressure_history(args.directory, 2 * args.a)
    Th = hist[:, 0] * np.sqrt(2 * 9.81 / args.a)
    upto = Th <= 3.0 + 1e-9
    reach = hist[:, 3] >= 5 * args.a - 0.05 * args.a       # the surge at the far wall (5a)
    before = upto & ~reach
    lines += ["", "| pressure / (ρ₀ g 2a), to T = 3 | value | at T |", "|---|---|---|",
              f"| particle-scale noise at T = 0 | {hist[0, 1]:.3f} | 0 |",
              f"| particle-scale noise, max | {hist[upto, 1].max():.3f} | {Th[upto][hist[upto, 1].argmax()]:.2f} |",
              f"| wall pressure, max before the surge reaches the far wall | {hist[before, 2].max():.2f} | "
              f"{Th[before][hist[before, 2].argmax()]:.2f} |"]
    text = "\n".join(lines)
    print(text)
    if args.markdown:
        import sys
        from parsph.benchmarks.report import write_generated
        write_generated(args.markdown, "DAMBREAK", text, "python -m parsph.studies.dambreak " + " ".join(argv or sys.argv[1:]))
    if args.png:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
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
        fig.savefig(args.png, dpi=90)
    if args.snapshots:
        snapshots(args.directory, args.snapshots)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
