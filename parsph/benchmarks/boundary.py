"""C1 boundary detection (|lam| h above a threshold) against the C0 free-surface criterion
(div r below d - 0.5), both against the geometric boundary of an initial scene:

    python -m parsph.benchmarks.boundary [--cases elliptic_drop dam_break_2d] [--csv FILE]

The geometric truth is the outer layer of fluid particles on the free sides: a particle is
on the boundary if a lattice site at dx from it (in one of the 2d axis directions) is empty
and inside the domain but not a wall. One rank, p = 0 (the scene as generated).
"""
import argparse
import csv
import sys

import numpy as np


def _truth(x, fluid_x, wall_x, dx):
    from scipy.spatial import cKDTree
    occupied = cKDTree(np.vstack([fluid_x, wall_x]) if len(wall_x) else fluid_x)
    d = x.shape[1]
    out = np.zeros(len(x), bool)
    for a in range(d):
        for sgn in (-1.0, 1.0):
            probe = x.copy()
            probe[:, a] += sgn * dx
            dist, _ = occupied.query(probe)
            out |= dist > 0.25 * dx
    return out


def measure(name, thresholds=(2.0, 5.0, 10.0, 49.9)):
    from mpi4py import MPI
    from parsph.case import find_case, load_case
    from parsph.core import c1
    from parsph.models.c0 import divergence_of_position
    from parsph.particles import KIND_FLUID
    from parsph.testing import Setup
    case = load_case(find_case(name))
    s = Setup(case, MPI.COMM_SELF)
    n = s.n
    kind = s.p.kind[:n]
    fluid = kind == KIND_FLUID
    x = s.p.position[:n]
    truth = _truth(x[fluid], x[fluid], x[~fluid], case.spacing)
    p = np.zeros(s.p.n)
    lam, _, bounded, _ = c1.solve_lambda(s.pairs, s.pk, p, s.p.density, case.c, case.support_radius)
    lamh = np.sqrt((lam ** 2).sum(1))[fluid] * case.support_radius
    divr = divergence_of_position(s.pairs, s.pk, s.p.mass, s.p.density)[fluid]
    rows = []

    def score(flag, method):
        tp, fp, fn = int((flag & truth).sum()), int((flag & ~truth).sum()), int((~flag & truth).sum())
        rows.append({"case": name, "method": method, "boundary": int(truth.sum()), "fluid": int(fluid.sum()),
                     "flagged": int(flag.sum()), "precision": tp / max(tp + fp, 1), "recall": tp / max(tp + fn, 1)})
    score(divr < case.surface_threshold, f"C0 div r < {case.surface_threshold:g}")
    for t in thresholds:
        score(lamh >= t, f"C1 |lam| h >= {t:g}")
    score(bounded[fluid], "C1 lam at the cap (bounded)")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", nargs="+", default=["elliptic_drop", "dam_break_2d"])
    ap.add_argument("--csv", default=None)
    args = ap.parse_args(argv)
    rows = [r for name in args.cases for r in measure(name)]
    print(f"{'case':<14} {'method':<30} {'boundary':>8} {'flagged':>8} {'precision':>9} {'recall':>7}")
    for r in rows:
        print(f"{r['case']:<14} {r['method']:<30} {r['boundary']:>8} {r['flagged']:>8} {r['precision']:>9.3f} {r['recall']:>7.3f}")
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
