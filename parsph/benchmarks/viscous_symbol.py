"""How fast the laminar viscous term damps Taylor-Green's mode on a perfect lattice, against
the exact rate: the ratio of the SPH operator's symbol to -|k|^2 for k = (2 pi, 2 pi) / L.

    python -m parsph.benchmarks.viscous_symbol [--sides 25 50 100] [--csv FILE]

The Morris term a_i = 2 nu sum_j V (r_ij . grad W_ij) / (r_ij^2 + eta^2) (v_i - v_j) applied
to v = e^{i k.x} is -nu sigma(k) v with sigma(k) = -2 sum_j V r_j W'(r_j) / (r_j^2 + eta^2)
(1 - cos k.r_j). Its ratio to |k|^2 is the factor by which the decay rate of the viscous
Taylor-Green vortex is right on a lattice (1: exact; 0.95: the kinetic energy at t = 2,
Re = 100, is e^{0.05 x 3.16} = 1.17 times the exact). A ratio that does not tend to 1 as the
lattice is refined is an error floor (docs/theory.md, "Viscosity").
"""
import argparse

import numpy as np

from parsph.core.kernels import get_kernel

ETAS = (0.1, 0.03, 0.01, 0.0)


def decay_ratio(kernel, side, support, eta, L=1.0):
    """sigma(k) / |k|^2 for k = (2 pi, 2 pi)/L on the square lattice of side `side`; eta as a
    fraction of the support radius."""
    K = get_kernel(kernel)
    dx = L / side
    H = support * dx
    n = int(np.ceil(support)) + 1
    g = np.arange(-n, n + 1) * dx
    X, Y = np.meshgrid(g, g, indexing="ij")
    r = np.sqrt(X ** 2 + Y ** 2)
    m = (r > 0) & (r < H)
    x, y, rr = X[m], Y[m], r[m]
    k = 2 * np.pi / L
    sigma = -2 * np.sum(dx * dx * rr * K.derivative(rr, H, 2) / (rr ** 2 + (eta * H) ** 2) * (1 - np.cos(k * x + k * y)))
    return float(sigma / (2 * k * k))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sides", type=int, nargs="+", default=[25, 50, 100, 200])
    ap.add_argument("--kernels", nargs="+", default=["wendland_c2", "wendland_c4"])
    ap.add_argument("--supports", type=float, nargs="+", default=[3.0, 4.0])
    ap.add_argument("--csv", default=None)
    ap.add_argument("--markdown", default=None, help="write the table between the VISCOUS SYMBOL markers of this file")
    ap.add_argument("--replot", default=None, metavar="CSV", help="no computation: the table from an earlier --csv")
    args = ap.parse_args(argv)
    from parsph.reporting import needs_csv, read_csv, table, write_csv
    if args.replot:
        rows = read_csv(args.replot, floats=("support_dx", "eta_H", "decay_ratio"))
        args.kernels = list(dict.fromkeys(r["kernel"] for r in rows))
        args.supports = list(dict.fromkeys(r["support_dx"] for r in rows))
        args.sides = list(dict.fromkeys(r["side"] for r in rows))
    else:
        needs_csv(ap, args)
        rows = [{"kernel": kn, "support_dx": s, "eta_H": eta, "side": n, "decay_ratio": decay_ratio(kn, n, s, eta)}
                for kn in args.kernels for s in args.supports for eta in ETAS for n in args.sides]
    text = (table(["kernel", "support [dx]", "eta [h]"] + [f"{n}²" for n in args.sides],
                [[kn, f"{s:g}", f"{eta:g}"] + [f"{r['decay_ratio']:.4f}" for r in rows
                                               if (r["kernel"], r["support_dx"], r["eta_H"]) == (kn, s, eta)]
                 for kn in args.kernels for s in args.supports for eta in ETAS]))
    print(text)
    if args.csv and not args.replot:
        write_csv(args.csv, rows)
    if args.markdown:
        from parsph.reporting import write_generated
        write_generated(args.markdown, "VISCOUS SYMBOL", text, "python -m parsph.benchmarks.viscous_symbol "
                        f"--replot {args.replot or args.csv} --markdown {args.markdown}")
    return rows


if __name__ == "__main__":
    main()
