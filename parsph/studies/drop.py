"""Elliptic-drop validation (Monaghan 1994): semi-axes against the exact ODE.

    python -m parsph.studies.drop OUTPUT_DIR [--png axes.png]
    python -m parsph.studies.drop --spacings 0.05 0.025 [--csv FILE] [--markdown FILE]   (runs the case)
    python -m parsph.studies.drop --replot CSV [--markdown FILE]

The drop stays an ellipse with semi-axes a (x) and b = 1/a (y) (unit initial radius):
dA/dt = A^2 (a^4 - 1)/(a^4 + 1), da/dt = -a A, A(0) = A0 = 100 1/s, a(0) = 1
(parsph/studies/data/analytic.md). The measured semi-axes are those of the ellipse
with the particles' second moments, a = 2 sqrt(<x^2>), b = 2 sqrt(<y^2>) (exact for a
uniform ellipse), divided by their value at t = 0 so that the lattice disc counts as the
unit circle.
"""
import argparse
import glob
import os

import numpy as np


def exact(t, A0=100.0):
    """(a, b) at times t (s) from the ODE, integrated to rtol 1e-12."""
    from scipy.integrate import solve_ivp

    def rhs(_, y):
        A, a = y
        return [A * A * (a ** 4 - 1) / (a ** 4 + 1), -a * A]
    t = np.asarray(t, float)
    sol = solve_ivp(rhs, (0.0, float(t.max())), [A0, 1.0], t_eval=t, rtol=1e-12, atol=1e-14, method="DOP853")
    return sol.y[1], 1.0 / sol.y[1]


def measured(directory):
    """(t, a, b) of every output step."""
    import h5py
    rows = []
    for f in sorted(g for g in glob.glob(os.path.join(directory, "data", "*.h5")) if "topology" not in g):
        with h5py.File(f, "r") as h:
            x, m = h["position"][:], h["mass"][:]
            c = (m[:, None] * x).sum(0) / m.sum()
            mom = (m[:, None] * (x - c) ** 2).sum(0) / m.sum()
            rows.append((float(h.attrs["time"]), 2 * np.sqrt(mom[0]), 2 * np.sqrt(mom[1])))
    r = np.array(rows)
    r[:, 1:] /= np.sqrt(r[0, 1] * r[0, 2])
    return r


def compare(directory):
    """Rows (t, a exact, a parsph, b exact, b parsph) of every output step."""
    r = measured(directory)
    a, b = exact(r[:, 0])
    return [(float(t), float(ae), float(am), float(be), float(bm)) for (t, am, bm), ae, be in zip(r, a, b)]


def energy_history(directory):
    """(t, (E - E0) / E_k(0)) of a run's diagnostics.csv."""
    import csv
    rows = list(csv.DictReader(open(os.path.join(directory, "diagnostics.csv"))))
    t = np.array([float(r["t"]) for r in rows])
    E = np.array([float(r["total"]) for r in rows])
    return t, (E - E[0]) / float(rows[0]["kinetic"])


def study_row(directory, dx, n_particles):
    """One line of the refinement table: semi-axis errors at t = 0.002 and at the end, the
    largest, and the energy: the last t with |E - E0| <= 1e-3 E_k(0), the largest |E - E0| up
    to then and the final change (all / E_k(0))."""
    r = measured(directory)
    t = r[:, 0]
    ae, be = exact(t)
    ea, eb = (r[:, 1] - ae) / ae, (r[:, 2] - be) / be
    te, dE = energy_history(directory)
    bad = np.flatnonzero(np.abs(dE) > 1e-3)
    until = bad[0] - 1 if len(bad) else len(te) - 1
    return {"dx": dx, "across": int(round(2.0 / dx)), "N": n_particles,
            "a_err_0002": float(np.interp(0.002, t, ea)), "b_err_0002": float(np.interp(0.002, t, eb)),
            "t_end": float(t[-1]), "a_end": float(r[-1, 1]), "a_exact": float(ae[-1]), "b_end": float(r[-1, 2]),
            "b_exact": float(be[-1]), "max_err": float(max(np.abs(ea).max(), np.abs(eb).max())),
            "energy_1e3_until": float(te[until]), "energy_max_before": float(np.abs(dE[:until + 1]).max()),
            "energy_end": float(dE[-1])}


def study(spacings):
    import pathlib
    import tomllib
    from parsph.case import find_case
    from parsph.studies.harness import launch
    from parsph.studies.knobs import apply_knobs
    rows = []
    for dx in spacings:
        doc, _ = apply_knobs(tomllib.loads(pathlib.Path(find_case("elliptic_drop")).read_text()), {"spacing": dx})
        doc["output"] = dict(doc.get("output", {}), every=max(1, round(50 * 0.05 / dx)), progress_every=10 ** 8)
        with launch(doc, name="elliptic_drop", prefix="parsph-drop-") as run:
            if not run.ok:
                rows.append({"dx": dx, "error": run.failure()})
                continue
            rows.append(study_row(str(run.out), dx, run.summary()["particles"]))
        print(rows[-1], flush=True)
    return rows


def study_table(rows):
    from parsph.reporting import table
    body = []
    for r in rows:
        if "error" in r:
            body.append([f"dx = {r['dx']:g}", r["error"][:60], "", "", "", ""])
            continue
        body.append([f"{int(r['across'])} (dx = {r['dx']:g}, {int(r['N']):,} particles)",
                     f"{r['a_err_0002']:+.2%}, {r['b_err_0002']:+.2%}",
                     f"{r['a_end']:.4f} ({(r['a_end'] - r['a_exact']) / r['a_exact']:+.1%})",
                     f"{r['b_end']:.4f} ({(r['b_end'] - r['b_exact']) / r['b_exact']:+.2%})",
                     f"{r['max_err']:.1%}",
                     f"within {r['energy_max_before']:.1e} E_k(0) to t = {r['energy_1e3_until']:.4f}, "
                     f"{r['energy_end']:+.1%} by {r['t_end']:g}"])
    a, b = exact(np.array([0.0, 0.01]))
    return table(["particles across", "t = 0.002: a, b error", f"t = 0.01: a (exact {a[-1]:.4f})",
                  f"b (exact {b[-1]:.4f})", "largest error", "E conserved"], body)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("directory", nargs="?", default=None)
    ap.add_argument("--spacings", type=float, nargs="+", default=None, help="run cases/elliptic_drop.toml at these")
    ap.add_argument("--replot", default=None, metavar="CSV")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--markdown", default=None, help="the refinement table between the DROP markers of this file")
    ap.add_argument("--png", default=None)
    ap.add_argument("--every", type=int, default=1, help="print every k-th output step")
    args = ap.parse_args(argv)
    if args.spacings or args.replot:
        from parsph.reporting import publish, read_csv
        rows = read_csv(args.replot) if args.replot else study(args.spacings)
        publish(study_table(rows), rows, args.csv, args.markdown, "DROP", "parsph.studies.drop", argv)
        return 0
    if args.directory is None:
        ap.error("give the output directory of a run, or --spacings, or --replot")
    rows = compare(args.directory)
    print("| t (s) | a exact | a parsph | b exact | b parsph | b error |\n|---|---|---|---|---|---|")
    for i, (t, ae, am, be, bm) in enumerate(rows):
        if i % args.every == 0 or i == len(rows) - 1:
            print(f"| {t:.4f} | {ae:.4f} | {am:.4f} | {be:.4f} | {bm:.4f} | {(bm - be) / be:+.2%} |")
    err = max(max(abs(am - ae) / ae, abs(bm - be) / be) for _, ae, am, be, bm in rows)
    print(f"largest relative semi-axis error {err:.2%} up to t = {rows[-1][0]:.4g} s")
    if args.png:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        t = np.array([r[0] for r in rows])
        tt = np.linspace(0, t.max(), 200)
        ae, be = exact(tt)
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(tt, ae, "k-", lw=1, label="exact")
        ax.plot(tt, be, "k-", lw=1)
        ax.plot(t, [r[2] for r in rows], "o", ms=4, label="parsph a (x)")
        ax.plot(t, [r[4] for r in rows], "s", ms=4, label="parsph b (y)")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("semi-axis [m]")
        ax.legend()
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(args.png, dpi=90)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
