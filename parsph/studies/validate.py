"""Validation against exact solutions: each case at several resolutions, errors and orders.

    mpirun -n 2 python -m parsph.studies.validate [--cases taylor_green gresho taylor_green_re100]
        [--resolutions 16 32 64] [--t-end taylor_green=0.5 ...] [--out out/validation]
        [--docs docs/validation.md]
    python -m parsph.studies.validate --replot CSV SERIES --docs docs/validation.md   # no runs

Per run it records the relative velocity L2 error against the exact field at the particles,
the pressure L2 error after removing the mean (relative to the exact field's RMS), the
kinetic-energy change dE_k/E_k(0) (inviscid cases), and for the viscous Taylor-Green the
error of the fitted decay rate of E_k against 16 pi^2 nu; wall time and particle-steps/s.
Writes validation.csv and validation_series.csv (the error and E_k histories), the figures,
and (with --docs) the generated section of docs/validation.md, headed by the --replot command
that renders it again from the two CSVs.
"""
import argparse
import os
import sys
import time

import numpy as np

from parsph.exact import exact


def markers(tag=""):
    """The comment lines around a generated section of docs/validation.md."""
    t = f" {tag}" if tag else ""
    return f"<!-- BEGIN GENERATED{t} -->", f"<!-- END GENERATED{t} -->"


def errors(comm, case, particles, t):
    """(velocity L2, pressure L2, profile error) of the fluid particles against the case's
    exact solution at t (collective): relative L2 norms weighted by m/rho0, the pressure's with
    both means removed (NaN where the exact pressure is uniform); the profile error is
    max |u - u_exact| / u_peak (Poiseuille: u_peak its steady centre-line speed; NaN else)."""
    from parsph.exact import poiseuille_peak
    from parsph.parallel import allmax, allsum
    from parsph.particles import KIND_FLUID
    n = particles.n_owned
    fl = particles.kind[:n] == KIND_FLUID
    x, v, p, m = (a[:n][fl] for a in (particles.position, particles.velocity, particles.pressure, particles.mass))
    ve, pe = exact(case, x, t)
    vol = m / case.physics.rho0
    ref = allsum(comm, vol * (ve ** 2).sum(1))
    eu = np.sqrt(allsum(comm, vol * ((v - ve) ** 2).sum(1)) / ref) if ref > 0 else float("nan")
    V = allsum(comm, vol)
    pm, pem = allsum(comm, vol * p) / V, allsum(comm, vol * pe) / V
    pref = allsum(comm, vol * (pe - pem) ** 2)
    ep = np.sqrt(allsum(comm, vol * ((p - pm) - (pe - pem)) ** 2) / pref) if pref > 0 else float("nan")
    prof = float("nan")
    if case.exact.solution == "poiseuille":
        prof = max(allmax(comm, np.abs(v - ve).max(axis=1)), 0.0) / poiseuille_peak(case)
    return float(eu), float(ep), float(prof)


def run_one(comm, name, n, t_end, out, shifting=None):
    """One validation run (the run of parsph.run.assemble without particle output); returns
    a dict of metrics (rank 0 meaningful)."""
    from parsph.case import find_case, load_case
    from parsph.errors import ParsphError
    from parsph.run import assemble

    case = load_case(find_case(name))
    # n particles across the channel of a Poiseuille case, across the periodic box else
    L = case.exact.channel[1] - case.exact.channel[0] if case.exact.channel else case.domain.upper[0] - case.domain.lower[0]
    dx = L / n
    case = case.replace(**{"particles.spacing": dx, "time.t_end": t_end or case.time.t_end,
                           "output.directory": os.path.join(out, f"{name}_{n}")})
    if shifting is not None:
        case = case.replace(**{"shifting.coefficient": float(shifting)})
    if comm.rank == 0:
        os.makedirs(case.output.directory, exist_ok=True)
    comm.Barrier()
    history = []

    def track(sim):
        if sim.step % 20 == 0 or sim.done():
            history.append((sim.t,) + errors(comm, case, sim.particles, sim.t))      # t, L2, p L2, profile

    run = assemble(case, comm, output=False, callbacks=[track])
    sim, diag, N = run.sim, run.diagnostics, run.sim.n_global
    t0 = time.perf_counter()
    failure = ""
    try:
        run.execute()
    except ParsphError as exc:      # raised on every rank alike: a result, recorded as such
        failure = str(exc)
        sim.model.close()          # collective: at the same point on every rank
    wall = comm.allreduce(time.perf_counter() - t0, op=__import__("mpi4py").MPI.MAX)
    diag.finish(sim)
    eu, ep, prof = errors(comm, case, sim.particles, sim.t)
    K = np.array([r["kinetic"] for r in diag.rows])
    t = np.array([r["t"] for r in diag.rows])
    K_ref = kinetic_scale(K)
    row = {"case": name, "exact": case.exact.solution, "n": n, "N": N, "t_end": sim.t, "steps": sim.step, "c": case.physics.c, "failure": failure,
           "velocity_L2": eu, "pressure_L2": ep, "dEk_over_Ek0": (K[-1] - K[0]) / K_ref,
           "energy_drift": max(abs(r["total"] - diag.rows[0]["total"]) for r in diag.rows) / K_ref,
           "wall_s": wall, "particle_steps_per_s": N * sim.step / wall, "ranks": comm.size,
           "shifting": case.shifting.coefficient,
           # over the run: the largest profile error of the sampled steps
           "profile_error": max([h[3] for h in history] + [prof]) if case.exact.solution == "poiseuille"
           else float("nan")}
    if case.exact.solution == "taylor_green" and case.physics.viscosity > 0:
        rate = -np.polyfit(t, np.log(K), 1)[0]
        exact_rate = 16 * np.pi ** 2 * case.physics.viscosity
        row["decay_rate_error"] = (rate - exact_rate) / exact_rate
    else:
        row["decay_rate_error"] = float("nan")
    row["viscosity"] = case.physics.viscosity
    row["history"] = history
    row["K_history"] = (t, K)
    return row


def kinetic_scale(K):
    """What a run's energies are relative to: E_k(0), or the largest E_k of a flow started at
    rest."""
    return K[0] if K[0] > 0 else max(float(np.max(K)), 1e-300)


def observed_orders(rows):
    """{(case, n): order} between consecutive resolutions of the velocity error (none where
    either run stopped: its error is at another time)."""
    out = {}
    for name in sorted({r["case"] for r in rows}):
        rs = sorted((r for r in rows if r["case"] == name), key=lambda r: r["n"])
        for a, b in zip(rs[:-1], rs[1:]):
            if not (a["failure"] or b["failure"]):
                out[(name, b["n"])] = np.log(a["velocity_L2"] / b["velocity_L2"]) / np.log(b["n"] / a["n"])
    return out


def figures(rows, figdir, prefix=""):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    os.makedirs(figdir, exist_ok=True)
    names = sorted({r["case"] for r in rows})
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for name in names:
        rs = sorted((r for r in rows if r["case"] == name), key=lambda r: r["n"])
        h = [1.0 / r["n"] for r in rs]
        ax[0].loglog(h, [r["velocity_L2"] for r in rs], "o-", label=name)
        ax[1].loglog(h, [r["pressure_L2"] for r in rs], "o-", label=name)
    for a, what in zip(ax, ("velocity L2 error", "pressure L2 error (mean removed)")):
        a.set_xlabel("dx / L")
        a.set_title(what + " at t_end")
        a.legend()
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(figdir, prefix + "errors_vs_resolution.png"), dpi=90)
    plt.close(fig)
    def per_case(png, title, draw):
        """One panel per case, one curve per resolution: draw(axes, row)."""
        fig, ax = plt.subplots(1, len(names), figsize=(5 * len(names), 4), squeeze=False)
        for a, name in zip(ax[0], names):
            rs = sorted((r for r in rows if r["case"] == name), key=lambda r: r["n"])
            for r in rs:
                draw(a, r)
            if rs[0].get("exact") == "taylor_green" and rs[0]["viscosity"] > 0:
                tt = np.linspace(0, rs[-1]["t_end"], 100)
                a.plot(tt, np.exp(-16 * np.pi ** 2 * rs[0]["viscosity"] * tt), "k--", label="exact E_k")
            a.set_title(f"{name}: {title}")
            a.set_xlabel("t [s]")
            a.legend()
        fig.tight_layout()
        fig.savefig(os.path.join(figdir, png), dpi=90)
        plt.close(fig)

    per_case(prefix + "error_histories.png", "velocity error vs time",
             lambda a, r: a.semilogy(*np.array(r["history"])[:, :2].T, label=f"{r['n']}^2"))
    per_case(prefix + "energy_histories.png", "E_k / E_k(0)",
             lambda a, r: a.plot(r["K_history"][0], r["K_history"][1] / kinetic_scale(r["K_history"][1]),
                                 label=f"{r['n']}^2"))

COLUMNS = ["case", "exact", "n", "N", "t_end", "steps", "c", "shifting", "failure", "velocity_L2", "pressure_L2",
           "profile_error", "dEk_over_Ek0", "energy_drift", "decay_rate_error", "wall_s", "particle_steps_per_s",
           "ranks", "viscosity"]


def write(rows, csv_path, series_path):
    """The rows (COLUMNS) and their histories (case, n, quantity, t, value) as two CSVs."""
    from parsph.reporting import write_csv
    write_csv(csv_path, [{k: r[k] for k in COLUMNS} for r in rows])
    series = []
    for r in rows:
        series += [{"case": r["case"], "n": r["n"], "quantity": "velocity_L2", "t": h[0], "value": h[1]}
                   for h in r["history"]]
        series += [{"case": r["case"], "n": r["n"], "quantity": "kinetic", "t": t, "value": k}
                   for t, k in zip(*r["K_history"])]
    write_csv(series_path, series)


def read(csv_path, series_path):
    """The rows write() wrote, their histories attached."""
    from parsph.reporting import read_csv
    rows = read_csv(csv_path, floats=("t_end", "velocity_L2", "pressure_L2", "profile_error", "dEk_over_Ek0",
                                      "energy_drift", "decay_rate_error", "wall_s", "viscosity"))
    series = read_csv(series_path, floats=("t", "value"))
    for r in rows:
        r["failure"] = str(r.get("failure", ""))
        for k in ("decay_rate_error", "profile_error", "pressure_L2"):
            r.setdefault(k, float("nan"))
        mine = [s for s in series if s["case"] == r["case"] and s["n"] == r["n"]]
        r["history"] = [(s["t"], s["value"]) for s in mine if s["quantity"] == "velocity_L2"]
        k = [(s["t"], s["value"]) for s in mine if s["quantity"] == "kinetic"]
        r["K_history"] = (np.array([a for a, _ in k]), np.array([b for _, b in k]))
    return rows


def markdown(rows, tag=""):
    """The table and figure links of the generated section (between its markers)."""
    prefix = f"{tag}_" if tag else ""
    orders = observed_orders(rows)
    profile = any(np.isfinite(r.get("profile_error", float("nan"))) for r in rows)
    out = ["| case | particles | t_end | steps | velocity L2 | order | pressure L2 | "
           + ("max \\|u − u_exact\\|/u_peak | " if profile else "") + "ΔE_k/E_k(0) | "
           "max\\|E-E0\\|/E_k(0) | decay-rate error | wall [s] |",
           "|---|---|---|---|---|---|---|" + ("---|" if profile else "") + "---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["case"], r["n"])):
        o = orders.get((r["case"], r["n"]))
        dr = "" if np.isnan(r["decay_rate_error"]) else f"{r['decay_rate_error']:+.3f}"
        stop = f" (stopped: {r['failure'].split(':')[0]})" if r["failure"] else ""
        pl2 = "" if np.isnan(r["pressure_L2"]) else f"{r['pressure_L2']:.3e}"
        prof = f"{r['profile_error']:.2e} | " if profile else ""
        size = f"{r['n']}" if r.get("exact") == "poiseuille" else f"{r['n']}²"
        out.append(f"| {r['case']} | {size} | {r['t_end']:.3g}{stop} | {r['steps']} | {r['velocity_L2']:.3e} | "
                   f"{'' if o is None else f'{o:.2f}'} | {pl2} | {prof}{r['dEk_over_Ek0']:+.3e} | "
                   f"{r['energy_drift']:.1e} | {dr} | {r['wall_s']:.0f} |")
    out += ["", f"![errors](validation/{prefix}errors_vs_resolution.png)", "",
            f"![error histories](validation/{prefix}error_histories.png)", "",
            f"![energy](validation/{prefix}energy_histories.png)"]
    return "\n".join(out)


def _check_args(args):
    """The first thing wrong with the command line (a message), or None: pure, the same on
    every rank."""
    import math
    from parsph.case import find_case, load_case
    from parsph.errors import CaseError
    if args.replot:
        missing = [f for f in args.replot if not os.path.isfile(f)]
        return f"--replot: no such file {missing[0]}" if missing else None
    for name in args.cases:
        try:
            case = load_case(find_case(name))
        except CaseError as exc:
            return str(exc)
        if not case.exact.declared:
            return f"--cases {name}: the case declares no exact solution ([exact] solution or velocity) to validate against"
    bad = [n for n in args.resolutions if n < 2]
    if bad:
        return f"--resolutions {bad[0]}: a resolution is a whole number of particles across, at least 2"
    for kv in args.t_end:
        name, eq, value = kv.partition("=")
        if not eq:
            return f"--t-end {kv}: give CASE=T (e.g. --t-end taylor_green=1.0)"
        if name not in args.cases:
            return f"--t-end {kv}: {name} is not one of --cases ({', '.join(args.cases)})"
        try:
            t = float(value)
        except ValueError:
            t = float("nan")
        if not (math.isfinite(t) and t > 0):
            return f"--t-end {kv}: the time must be a finite number > 0 (s)"
    if args.shifting is not None and not (math.isfinite(args.shifting) and args.shifting >= 0):
        return f"--shifting {args.shifting}: must be a number >= 0"
    return None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", nargs="+", default=["taylor_green", "gresho", "taylor_green_re100"])
    ap.add_argument("--resolutions", nargs="+", type=int, default=[16, 32, 64])
    ap.add_argument("--t-end", nargs="*", default=[], metavar="CASE=T")
    ap.add_argument("--out", default=os.path.join("out", "validation"))
    ap.add_argument("--shifting", type=float, default=None, metavar="A",
                    help="particle shifting coefficient for every case (0: off; default: the case's)")
    ap.add_argument("--tag", default="", help="name of the generated section and prefix of its files")
    ap.add_argument("--docs", default=None, help="docs/validation.md to update (its generated section)")
    ap.add_argument("--replot", nargs=2, default=None, metavar=("CSV", "SERIES"),
                    help="no runs: the table and figures from an earlier run's two CSVs")
    args, petsc_args = ap.parse_known_args(argv)
    problem = _check_args(args)
    if problem:
        from mpi4py import MPI
        if MPI.COMM_WORLD.rank == 0:
            print(f"parsph.studies.validate: {problem}", file=sys.stderr)
        return 2
    prefix = f"{args.tag}_" if args.tag else ""
    if args.replot:
        return publish(read(*args.replot), args, *args.replot)
    import petsc4py
    petsc4py.init([sys.argv[0]] + petsc_args)
    from parsph._stack import release_freed_memory
    release_freed_memory()
    from mpi4py import MPI
    comm = MPI.COMM_WORLD
    t_end = dict(kv.split("=") for kv in args.t_end)
    rows = []
    for name in args.cases:
        for n in args.resolutions:
            r = run_one(comm, name, n, float(t_end[name]) if name in t_end else None, args.out, args.shifting)
            rows.append(r)
            if comm.rank == 0:
                print(f"{name:<20} {n:>4}^2  t={r['t_end']:.3g} {r['failure']} velocity L2 {r['velocity_L2']:.3e}  pressure L2 "
                      f"{r['pressure_L2']:.3e}  dEk/Ek0 {r['dEk_over_Ek0']:+.3e}  decay-rate err "
                      f"{r['decay_rate_error']:+.3f}  wall {r['wall_s']:.1f}s", flush=True)
    if comm.rank != 0:
        return 0
    figdir = os.path.join(os.path.dirname(args.docs), "validation") if args.docs else args.out
    os.makedirs(figdir, exist_ok=True)
    paths = [os.path.join(figdir, prefix + name) for name in ("validation.csv", "validation_series.csv")]
    write(rows, *paths)
    return publish(rows, args, *paths)


def publish(rows, args, csv_path, series_path):
    """Figures beside the CSVs, and the table into --docs headed by its --replot command."""
    prefix = f"{args.tag}_" if args.tag else ""
    figures(rows, os.path.dirname(csv_path) or ".", prefix)
    tag = f" --tag {args.tag}" if args.tag else ""
    docs = f" --docs {args.docs}" if args.docs else ""
    command = f"python -m parsph.studies.validate --replot {csv_path} {series_path}{tag}{docs}"
    md = markdown(rows, args.tag)
    if args.docs:
        from parsph.reporting import write_generated
        BEGIN, END = markers(args.tag)
        text = open(args.docs).read() if os.path.exists(args.docs) else ""
        if BEGIN not in text or END not in text:
            open(args.docs, "w").write(text + f"\n{BEGIN}\n{END}\n")
        write_generated(args.docs, BEGIN[len("<!-- BEGIN "):-len(" -->")], md, command)
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
