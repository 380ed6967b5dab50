"""Elliptic-drop validation (Monaghan 1994): semi-axes against the exact ODE.

    python -m parsph.drop OUTPUT_DIR [--png axes.png]

The drop stays an ellipse with semi-axes a (x) and b = 1/a (y) (unit initial radius):
dA/dt = A^2 (a^4 - 1)/(a^4 + 1), da/dt = -a A, A(0) = A0 = 100 1/s, a(0) = 1
(../shared/reference-data/analytic.md). The measured semi-axes are those of the ellipse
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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("directory")
    ap.add_argument("--png", default=None)
    ap.add_argument("--every", type=int, default=1, help="print every k-th output step")
    args = ap.parse_args(argv)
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
