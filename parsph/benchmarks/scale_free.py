"""Is the model free of scales of its own? The same dimensionless flow posed in other units
(lengths x s, speeds x u, nu x s u so that Re stays, times x s / u, pressures x u^2) must give
the same dimensionless fields x / L, v / U, p / (rho0 U^2) at the same step.

    python -m parsph.benchmarks.scale_free [--steps 12] [--csv FILE] [--markdown FILE] [--replot CSV]

The flow is the Taylor-Green vortex at Re = 100 as cases/taylor_green_re100.toml poses it
(physics only: the numerics are the standard regularisation's defaults, its disordered start
included), 16^2, written with [constants] L and U and expressions. Each row is one unit system
against (s, u) = (1, 1): the largest difference of each field over its largest value.
"""
import argparse

import numpy as np

CASE = """
[case]
name = "scaled"
dimension = 2
[constants]
L = {L!r}
U = {U!r}
[domain]
lower = [{lo!r}, {lo!r}]
upper = [{hi!r}, {hi!r}]
periodic = [true, true]
[particles]
spacing = {dx!r}
[[fluid]]
lower = [{lo!r}, {lo!r}]
upper = [{hi!r}, {hi!r}]
velocity = ["U*sin(2*pi*x/L)*cos(2*pi*y/L)", "-U*cos(2*pi*x/L)*sin(2*pi*y/L)"]
pressure = "rho0*U**2*(cos(4*pi*x/L) + cos(4*pi*y/L))/4"
[physics]
c = {c!r}
viscosity = {nu!r}
[time]
t_end = {t_end!r}
[output]
every = 1000
"""
SYSTEMS = ((2.0, 0.5), (0.25, 8.0), (3.0, 0.7), (10.0, 0.1))


def case_text(s, u):
    """The case in the unit system (s, u): box side L = s, peak speed U = u, c = 3.5 U,
    nu = 0.01 L U (Re = 100), to t = 2 L / U."""
    L, U = float(s), float(u)
    return CASE.format(L=L, U=U, lo=-0.5 * L, hi=0.5 * L, dx=L / 16, c=3.5 * U, nu=0.01 * L * U, t_end=2.0 * L / U)


def dimensionless_fields(s, u, steps):
    """{x, v, p (arrays), t} of the run in the system (s, u) after `steps` steps, made
    dimensionless by its L, U and rho0 = 1."""
    import h5py
    from parsph.studies.harness import launch
    with launch(case_text(s, u), name="scaled", args=["--steps", str(steps)]) as run:
        if not run.ok:
            raise RuntimeError(run.failure())
        with h5py.File(run.out / "data" / f"scaled_{steps:08d}.h5", "r") as f:
            L, U = float(s), float(u)
            return {"x": f["position"][:, :2] / L, "v": f["velocity"][:, :2] / U,
                    "p": f["pressure"][()] / U ** 2, "t": float(f.attrs["time"]) * U / L}


def differences(a, b):
    """The largest |a - b| of each field over the largest |a| (0: bitwise equal)."""
    return {k: float(np.abs(np.asarray(a[k]) - np.asarray(b[k])).max() / max(np.abs(np.asarray(a[k])).max(), 1e-300))
            for k in a}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--csv", default=None)
    ap.add_argument("--markdown", default=None, help="write the table between the SCALE FREE markers of this file")
    ap.add_argument("--replot", default=None, metavar="CSV")
    args = ap.parse_args(argv)
    from parsph.reporting import needs_csv, publish, read_csv, table
    if args.replot:
        rows = read_csv(args.replot)
    else:
        needs_csv(ap, args)
        ref = dimensionless_fields(1.0, 1.0, args.steps)
        rows = []
        for s, u in SYSTEMS:
            d = differences(ref, dimensionless_fields(s, u, args.steps))
            rows.append({"s": s, "u": u, "powers_of_two": bool(np.log2(s) % 1 == 0 and np.log2(u) % 1 == 0),
                         "steps": args.steps, **{f"diff_{k}": v for k, v in d.items()}})
    text = table(["lengths x", "speeds x", "powers of two", "steps", "x / L", "v / U", "p / (rho0 U²)", "t U / L"],
                 [[f"{r['s']:g}", f"{r['u']:g}", "yes" if str(r["powers_of_two"]).lower() == "true" else "no", r["steps"],
                   *(f"{float(r[f'diff_{k}']):.1e}" for k in ("x", "v", "p", "t"))] for r in rows])
    publish(text, rows, None if args.replot else args.csv, args.markdown, "SCALE FREE", "parsph.benchmarks.scale_free",
            argv, render=f"--replot {args.replot or args.csv}" + (f" --markdown {args.markdown}" if args.markdown else ""))
    return rows


if __name__ == "__main__":
    main()
