"""Stiffness of the C0 and C1 closures: the largest frequency of the linearised dynamics
and the closure Jacobian's response to long waves, on Taylor-Green's lattice (periodic,
L = 1 m, c = 10 m/s, its initial pressure):

    python -m parsph.benchmarks.stiffness [--sides 16 32] [--supports 2.5 3 4] [--csv FILE]

omega_max: power iteration on K = -dA/dx (A the accelerations with the closure re-solved
at every position, central differences of 1e-6 dx), to a relative change of 1e-4.
Leapfrog is stable for dt < 2 / omega_max. J(k): Rayleigh quotient of the closure
Jacobian (dimensionless residual per dimensionless pressure) for p = cos(2 pi k x / L) on
the perfect lattice at p = 0: C0's goes as k^2 at small k, C1's as k^4
(docs/theory.md, "Stiffness of the C1 closure"). One rank.
"""
import argparse
import pathlib
import sys
import tempfile

import numpy as np


def _case(side, support, closure):
    from parsph.case import find_case, load_case
    text = pathlib.Path(find_case("taylor_green")).read_text()
    text = text.replace("spacing = 0.03125", f"spacing = {1.0 / side!r}").replace("support = 3.0", f"support = {support!r}")
    path = pathlib.Path(tempfile.mkdtemp()) / "taylor_green.toml"
    path.write_text(text + f'\n[model]\nclosure = "{closure}"\n')
    return load_case(path)


def omega_max(case, max_it=80, rtol=1e-4):
    """(omega_max (1/s), iterations) of the case's initial state."""
    from mpi4py import MPI
    from parsph.models import make_model
    from parsph.testing import Setup
    s = Setup(case, MPI.COMM_SELF)
    model = make_model(case, MPI.COMM_SELF)
    x0 = s.owned["position"].copy()

    def acc(x):
        s.rebuild(x)
        model.evaluate(s.p, s.halo, 0)
        return s.p.acceleration[:s.n].copy()
    v = np.random.default_rng(1).normal(size=x0.shape)
    v /= np.linalg.norm(v)
    eps, rayleigh, it = 1e-6 * case.particles.spacing, 0.0, 0
    for it in range(1, max_it + 1):
        Kv = -(acc(x0 + eps * v) - acc(x0 - eps * v)) / (2 * eps)
        new = float(v.ravel() @ Kv.ravel())
        v = Kv / np.linalg.norm(Kv)
        if it > 5 and abs(new - rayleigh) < rtol * abs(new):
            break
        rayleigh = new
    model.close()
    return float(np.sqrt(abs(new))), it


def long_wave_response(side, support, ks=(1, 2, 4)):
    """{closure: [J(k) for k in ks]} on the perfect lattice at p = 0."""
    from mpi4py import MPI
    from petsc4py import PETSc
    from parsph.models.c0 import target_volumes
    from parsph.models.c1 import C1Shapes
    from parsph.solvers.pressure import PressureClosure
    from parsph.testing import Setup
    comm = MPI.COMM_SELF
    case = _case(side, support, "C0")
    s = Setup(case, comm)
    V0 = target_volumes(comm, s.p.mass[:s.n], s.p.density[:s.n], case.physics.rho0)
    x = s.p.position[:s.n, 0]
    out = {}
    for name in ("C0", "C1"):
        extra = {"shapes": C1Shapes(case.support_radius, case.dimension)} if name == "C1" else {}
        cl = PressureClosure(comm, case.physics.c, case.physics.rho0, jacobian="matrix_free", dim=case.dimension, **extra)
        prob = cl.problem_for(s.pairs, s.pk, s.p.mass, s.p.density, s.halo, V0)
        prob.fields(np.zeros(s.n))
        prob.matrices()
        J = PETSc.Mat().createPython(prob.sizes, prob.mf_ctx, comm=comm)
        J.setUp()
        X, Y = J.createVecRight(), J.createVecLeft()
        vals = []
        for k in ks:
            v = np.cos(2 * np.pi * k * (x - case.domain.lower[0]) / (case.domain.upper[0] - case.domain.lower[0]))
            X.setArray(v)
            J.mult(X, Y)
            vals.append(float(v @ Y.getArray() / (v @ v)))
        out[name] = vals
        for obj in (X, Y, J):
            obj.destroy()
        cl.close()
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sides", type=int, nargs="+", default=[16, 32])
    ap.add_argument("--supports", type=float, nargs="+", default=[3.0])
    ap.add_argument("--csv")
    a = ap.parse_args(argv)
    rows = []
    print("| side | support (dx) | L/h | C0 omega dx/c | C1 omega dx/c | C1/C0 | C1 limit dt c/dx (2/omega) "
          "| 0.6 h^2/(c L) c/dx | C0 J(1), J(2), J(4) | C1 J(1), J(2), J(4) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for side in a.sides:
        for support in a.supports:
            w = {cl: omega_max(_case(side, support, cl))[0] for cl in ("C0", "C1")}
            case = _case(side, support, "C0")
            dx, c, h, L = case.particles.spacing, case.physics.c, case.support_radius, case.domain.upper[0] - case.domain.lower[0]
            J = long_wave_response(side, support)
            row = dict(side=side, support=support, L_over_h=L / h, C0_omega_dx_c=w["C0"] * dx / c,
                       C1_omega_dx_c=w["C1"] * dx / c, ratio=w["C1"] / w["C0"],
                       C1_limit_cfl=2.0 / w["C1"] * c / dx, rule_cfl=0.6 * h * h / (c * L) * c / dx,
                       C0_J=J["C0"], C1_J=J["C1"])
            rows.append(row)
            print(f"| {side} | {support:g} | {L / h:.2f} | {row['C0_omega_dx_c']:.3g} | {row['C1_omega_dx_c']:.3g} | "
                  f"{row['ratio']:.2f} | {row['C1_limit_cfl']:.3g} | {row['rule_cfl']:.3g} | "
                  + ", ".join(f"{v:.3g}" for v in J["C0"]) + " | " + ", ".join(f"{v:.3g}" for v in J["C1"]) + " |",
                  flush=True)
    if a.csv:
        from parsph.reporting import write_csv
        write_csv(a.csv, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
