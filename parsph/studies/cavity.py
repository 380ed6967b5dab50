"""Lid-driven cavity validation against Ghia, Ghia & Shin (1982): centre-line velocities.

    python -m parsph.studies.cavity OUTPUT_DIR [--re 100] [--png centrelines.png] [--csv SUMMARY.csv]

Reads the last HDF5 step of a `cavity` run, interpolates the velocity onto Ghia's points
(u on the vertical centre line x = 0.5, v on the horizontal one y = 0.5) by a Shepard sum
of the case's kernel over fluid and wall particles (walls carry their prescribed velocity,
so the lid's u = 1 is seen at y = 1), and prints the table, the RMS and largest
differences (in units of the lid speed), and how steady the run is (the RMS change of the
interpolated profiles between the last two output steps). --csv adds (or replaces) the run's
summary row, keyed by the case name, in a CSV that `python -m parsph.benchmarks.table` renders
(docs/validation.md's cavity table).
"""
import argparse
import csv
import glob
import json
import os

import numpy as np
from parsph.core.kinds import KIND_FLUID

DATA = os.path.join(os.path.dirname(__file__), "data")


def reference(re):
    """{'u_vertical': (y, u), 'v_horizontal': (x, v)} of Ghia et al. at Re = 100 or 1000."""
    col = {100: 2, 1000: 3}[int(re)]
    rows = [r for r in csv.reader(open(os.path.join(DATA, "ghia_1982_re100_re1000.csv"))) if r and not r[0].startswith("#")]
    out = {}
    for line in ("u_vertical", "v_horizontal"):
        sel = [r for r in rows if r[0] == line]
        out[line] = (np.array([float(r[1]) for r in sel]), np.array([float(r[col]) for r in sel]))
    return out


def _steps(directory):
    return sorted(g for g in glob.glob(os.path.join(directory, "data", "*.h5")) if "topology" not in g)


def profiles(h5file, run, L=1.0, U=1.0, coords=None):
    """Interpolated {'u_vertical': (y, u/U), 'v_horizontal': (x, v/U)} and the step's time;
    at Ghia's coordinates unless `coords` ({line: (k,) coordinates / L}) is given."""
    import h5py
    from scipy.spatial import cKDTree
    from parsph.core.kernels import get_kernel
    case = run["case"]
    h, dim = case["support_radius"], case["dimension"]
    W = get_kernel(case["kernel"])
    with h5py.File(h5file, "r") as f:
        x, v, t = f["position"][:, :dim], f["velocity"][:, :dim], float(f.attrs["time"])
    tree = cKDTree(x)
    out = {}
    where = coords or {line: s for line, (s, _) in reference(100).items()}
    for line, s in where.items():
        pts = np.stack([np.full_like(s, 0.5 * L), s * L], 1) if line == "u_vertical" else np.stack([s * L, np.full_like(s, 0.5 * L)], 1)
        comp = 0 if line == "u_vertical" else 1
        vals = []
        for q, nb in zip(pts, tree.query_ball_point(pts, h)):
            # moving least squares, linear: exact for a linear field, so that the steep
            # layer under the lid is not averaged away as a Shepard sum would (0.1 U at y = 0.98)
            nb = np.array(nb, int)
            w = W.value(np.sqrt(((x[nb] - q) ** 2).sum(1)), h, dim)
            B = np.hstack([np.ones((len(nb), 1)), x[nb] - q])
            coef = np.linalg.solve(B.T @ (w[:, None] * B), B.T @ (w * v[nb, comp]))
            vals.append(coef[0] / U)
        out[line] = (s, np.array(vals))
    return out, t


def compare(directory, re):
    """Rows (line, coordinate, Ghia, parsph), the last step's time, and the RMS change of the
    profiles since the output step before it (a measure of steadiness, units of U)."""
    run = json.load(open(os.path.join(directory, "run.json")))
    files = _steps(directory)
    last, t = profiles(files[-1], run)
    prev, _ = profiles(files[-2], run)
    ref = reference(re)
    rows = [(line, float(s), float(g), float(p)) for line in ref for s, g, p in zip(ref[line][0], ref[line][1], last[line][1])]
    change = np.sqrt(np.mean(np.concatenate([(last[k][1] - prev[k][1]) ** 2 for k in last])))
    return rows, t, float(change)


def summarise(rows, t, change, run, re, fluid=""):
    """One CSV row: case, particles, Re, t, steadiness, and per centre line the RMS and largest
    difference from Ghia et al. over the interior points (units of the lid speed)."""
    out = {"case": run["case"]["name"], "re": re, "fluid": fluid, "spacing": run["case"]["spacing"],
           "t": round(t, 6), "steadiness": change}
    for line in ("u_vertical", "v_horizontal"):
        d = np.array([p - g for ln, s, g, p in rows if ln == line and 0.0 < s < 1.0])
        out |= {line + "_rms": float(np.sqrt((d ** 2).mean())), line + "_max": float(np.abs(d).max()),
                line + "_points": len(d)}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("directory")
    ap.add_argument("--re", type=int, default=100, choices=(100, 1000))
    ap.add_argument("--png", default=None, help="figure of both centre lines against Ghia et al.")
    ap.add_argument("--csv", default=None, help="add this run's summary row to this CSV (replacing one of the same case)")
    args = ap.parse_args(argv)
    rows, t, change = compare(args.directory, args.re)
    dense = np.linspace(0.0, 1.0, 101)
    curve, _ = profiles(_steps(args.directory)[-1], json.load(open(os.path.join(args.directory, "run.json"))),
                        coords={"u_vertical": dense, "v_horizontal": dense})
    print(f"t = {t:g} s; RMS change since the previous output step: {change:.2e} U")
    print("| line | coordinate | Ghia et al. | parsph | difference |\n|---|---|---|---|---|")
    for line, s, g, p in rows:
        print(f"| {line} | {s:.4f} | {g:+.4f} | {p:+.4f} | {p - g:+.4f} |")
    import h5py
    with h5py.File(_steps(args.directory)[-1], "r") as f:
        fluid = int((f["kind"][:] == KIND_FLUID).sum())
    summary = summarise(rows, t, change, json.load(open(os.path.join(args.directory, "run.json"))), args.re, fluid)
    for line in ("u_vertical", "v_horizontal"):
        print(f"{line}: RMS difference {summary[line + '_rms']:.3f} U, max {summary[line + '_max']:.3f} U "
              f"over {summary[line + '_points']} interior points")
    if args.csv:
        from parsph.reporting import read_csv, write_csv
        old = [r for r in read_csv(args.csv) if r.get("case") != summary["case"]] if os.path.exists(args.csv) else []
        write_csv(args.csv, old + [summary])
    if args.png:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 4))
        for ax, line, lab in ((a1, "u_vertical", ("u/U", "y/L")), (a2, "v_horizontal", ("x/L", "v/U"))):
            s = np.array([r[1] for r in rows if r[0] == line])
            g = np.array([r[2] for r in rows if r[0] == line])
            s_line, p = curve[line]
            if line == "u_vertical":
                ax.plot(g, s, "o", label="Ghia et al. 1982")
                ax.plot(p, s_line, "k-", label="parsph")
            else:
                ax.plot(s, g, "o", label="Ghia et al. 1982")
                ax.plot(s_line, p, "k-", label="parsph")
            ax.set_xlabel(lab[0])
            ax.set_ylabel(lab[1])
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle(f"Lid-driven cavity, Re = {args.re}, t = {t:g} s", fontsize=10)
        fig.tight_layout()
        fig.savefig(args.png, dpi=90)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
