"""C1 boundary detection (|lam| h above a threshold) against the C0 free-surface criterion
(div r below d - 0.5), both against the geometric boundary of an initial scene:

    python -m parsph.benchmarks.boundary [--cases elliptic_drop dam_break_2d] [--evolved] [--csv FILE]

The geometric truth is the outer layer of fluid particles on the free sides: a particle is
on the boundary if a lattice site at dx from it (in one of the 2d axis directions) is empty
and inside the domain but not a wall. One rank, p = 0 (the scene as generated).

--evolved also scores the last state of a C0 run of each case to its t_end (disordered,
deformed): there the truth is the alpha shape of radius 1.5 dx, a particle being on the
boundary if a disc of that radius touching it (centre along one of 64 directions) holds no
other particle or wall. On the initial scenes it equals the lattice truth (so does radius
dx, but that flags 612 of the 1264 particles of the stretched drop, whose particles are 2.2 dx
apart along its axis; 2 dx misses the lattice's staircase corners).
"""
import argparse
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


def _alpha_truth(x, fluid_x, wall_x, dx, directions=64, alpha=1.5):
    from scipy.spatial import cKDTree
    tree = cKDTree(np.vstack([fluid_x, wall_x]) if len(wall_x) else fluid_x)
    out = np.zeros(len(x), bool)
    for t in np.linspace(0.0, 2 * np.pi, directions, endpoint=False):
        centre = x + alpha * dx * np.array([np.cos(t), np.sin(t)])
        # the particle itself sits on the circle; any other point strictly inside fills the disc
        inside = np.array([len(i) for i in tree.query_ball_point(centre, 0.999 * alpha * dx)])
        out |= inside == 0
    return out


def _evolved_positions(name, workdir):
    """Owned positions (N, d) in id order at the last output of a C0 run of the case."""
    import glob
    import subprocess
    import h5py
    out = f"{workdir}/{name}"
    subprocess.run([sys.executable, "-m", "parsph", name, "--out", out], check=True, capture_output=True)
    last = sorted(f for f in glob.glob(f"{out}/data/*.h5") if "topology" not in f)[-1]
    with h5py.File(last) as f:
        ids, x = f["id"][...], f["position"][...]
    return x[np.argsort(ids)]          # 3 components in 2D too (ParaView): the caller trims


def measure(name, thresholds=(2.0, 5.0, 10.0, 49.9), evolved=None, alpha=1.5):
    """Rows of precision / recall per method; evolved: positions (N, d) in id order to score
    instead of the initial scene (alpha-shape truth of radius alpha dx)."""
    from mpi4py import MPI
    from parsph.case import find_case, load_case
    from parsph.core import c1
    from parsph.models.c0 import divergence_of_position
    from parsph.particles import KIND_FLUID
    from parsph.testing import Setup
    case = load_case(find_case(name))
    s = Setup(case, MPI.COMM_SELF)
    if evolved is not None:
        s.rebuild(evolved[np.argsort(np.argsort(s.owned["id"])), :case.dimension])
    n = s.n
    kind = s.p.kind[:n]
    fluid = kind == KIND_FLUID
    x = s.p.position[:n]
    if evolved is None:
        truth = _truth(x[fluid], x[fluid], x[~fluid], case.particles.spacing)
    else:
        truth = _alpha_truth(x[fluid], x[fluid], x[~fluid], case.particles.spacing, alpha=alpha)
    p = np.zeros(s.p.n)
    lam, _, bounded, _ = c1.solve_lambda(s.pairs, s.pk, p, s.p.density, case.physics.c, case.support_radius)
    lamh = np.sqrt((lam ** 2).sum(1))[fluid] * case.support_radius
    divr = divergence_of_position(s.pairs, s.pk, s.p.mass, s.p.density)[fluid]
    rows = []

    def score(flag, method):
        tp, fp, fn = int((flag & truth).sum()), int((flag & ~truth).sum()), int((~flag & truth).sum())
        rows.append({"case": name + (f" (evolved, alpha {alpha:g} dx)" if evolved is not None else ""), "method": method, "boundary": int(truth.sum()), "fluid": int(fluid.sum()),
                     "flagged": int(flag.sum()), "precision": tp / max(tp + fp, 1), "recall": tp / max(tp + fn, 1)})
    score(divr < case.free_surface.threshold, f"C0 div r < {case.free_surface.threshold:g}")
    for t in thresholds:
        score(lamh >= t, f"C1 |lam| h >= {t:g}")
    score(bounded[fluid], "C1 lam at the cap (bounded)")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", nargs="+", default=["elliptic_drop", "dam_break_2d"])
    ap.add_argument("--evolved", action="store_true", help="also score the last state of a C0 run of each case")
    ap.add_argument("--csv", default=None)
    args = ap.parse_args(argv)
    rows = [r for name in args.cases for r in measure(name)]
    if args.evolved:
        import tempfile
        with tempfile.TemporaryDirectory() as tmp:
            for name in args.cases:
                x = _evolved_positions(name, tmp)
                rows += [r for alpha in (1.0, 1.5) for r in measure(name, evolved=x, alpha=alpha)]
    print(f"{'case':<36} {'method':<30} {'boundary':>8} {'flagged':>8} {'precision':>9} {'recall':>7}")
    for r in rows:
        print(f"{r['case']:<36} {r['method']:<30} {r['boundary']:>8} {r['flagged']:>8} {r['precision']:>9.3f} {r['recall']:>7.3f}")
    if args.csv:
        from parsph.reporting import write_csv
        write_csv(args.csv, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
