"""Where Taylor-Green's pressure error lives: at the flow's scale or at the particles'. Runs the
viscous Taylor-Green vortex (cases/taylor_green_re100.toml with each variant's knobs, through
parsph.studies.study) with every step written, and splits the pressure error e = (p - <p>) - (p_exact
- <p_exact>) of each output step into

  - its relative L2 (the table's "pressure L2"),
  - the fraction of |e|^2 in the Fourier modes |k_x|, |k_y| <= 6 (in 2 pi of the unit box: the
    flow's scale; the exact pressure is the mode (2, 0) + (0, 2)),
  - the amplitude of the domain-scale modes (1, 0) and (0, 1), which the exact field lacks,
  - the L2 of the Shepard-smoothed pressure over the support (what is left without the
    particle-scale part).

    python -m parsph.benchmarks.pressure_modes [--n 50] [--t-end 0.3] [--variants fast,damped,damped_filter]
           [--csv FILE] [--png FILE] [--snapshots PNG] [--markdown FILE] [--marker NAME] [--replot CSV]

The variants are parsph.benchmarks.convergence's candidates. One core, one run after another.
"""
import argparse
import csv
import glob
import pathlib
import tomllib

import numpy as np

FIELDS = ("variant", "n", "step", "t", "pressure_L2", "low_mode_fraction", "domain_mode", "shepard_L2")


def split(x, p, t, nu, support_radius, kernel):
    """The error measures of one output step; x (N, 2) in the unit box [-0.5, 0.5)^2, p (N,);
    kernel: the case's (parsph.core.kernels), for the Shepard average. The pairs come from a
    periodic k-d tree: parsph's own pair search sees periodic images only through ghosts."""
    from scipy.spatial import cKDTree
    from parsph.fields import taylor_green_pressure
    pe = taylor_green_pressure(x) * np.exp(-16 * np.pi ** 2 * nu * t)
    dpe = pe - pe.mean()
    e = (p - p.mean()) - dpe
    u = (x + 0.5) % 1.0
    K = 6
    k = np.arange(-K, K + 1)
    ex, ey = np.exp(-2j * np.pi * np.outer(u[:, 0], k)), np.exp(-2j * np.pi * np.outer(u[:, 1], k))
    coef = (ex * e[:, None]).T @ ey / len(e)          # (2K+1, 2K+1): c_{kx, ky}
    low = (np.abs(coef) ** 2).sum() - abs(coef[K, K]) ** 2
    domain = 2 * np.sqrt(abs(coef[K + 1, K]) ** 2 + abs(coef[K, K + 1]) ** 2)
    tree = cKDTree(u, boxsize=1.0)
    pairs = tree.query_pairs(support_radius, output_type="ndarray")
    d = u[pairs[:, 0]] - u[pairs[:, 1]]
    d -= np.round(d)
    w = kernel.value(np.hypot(d[:, 0], d[:, 1]), support_radius, 2)
    w0 = float(kernel.value(np.zeros(1), support_radius, 2)[0])      # the self term
    num, den = w0 * p, np.full(len(p), w0)
    for a, b in ((0, 1), (1, 0)):
        np.add.at(num, pairs[:, a], w * p[pairs[:, b]])
        np.add.at(den, pairs[:, a], w)
    ps = num / den
    return {"pressure_L2": float(np.sqrt((e ** 2).sum() / (dpe ** 2).sum())),
            "low_mode_fraction": float(low / (e ** 2).mean()),
            "domain_mode": float(domain / np.sqrt((dpe ** 2).mean())),
            "shepard_L2": float(np.sqrt((((ps - ps.mean()) - dpe) ** 2).sum() / (dpe ** 2).sum()))}


def run(n, t_end, variants, snapshots=None):
    """Rows of every output step of every variant; snapshots: a dict to fill with the last
    step's (t, x, p, exact p) per variant, or None."""
    import h5py
    from parsph.benchmarks.convergence import knobs_of
    from parsph.case import find_case, load_case
    from parsph.core.kernels import get_kernel
    from parsph.studies.harness import launch
    from parsph.studies.knobs import apply_knobs
    base = tomllib.loads(pathlib.Path(find_case("taylor_green_re100")).read_text())
    rows = []
    for name in variants:
        doc, args = apply_knobs(base, knobs_of(name, n))
        with launch(doc, name="taylor_green_re100", args=["--t-end", str(t_end), "--output-every", "1",
                                                          "--progress-every", "1000000", *args],
                    prefix="parsph-pmodes-") as run:
            if not run.ok:
                raise SystemExit(f"pressure_modes: {name} failed:\n{run.proc.stderr[-2000:]}")
            f, out = run.case_file, run.out
            case = load_case(f)
            for step, h5 in enumerate(sorted(g for g in glob.glob(str(out / "data" / "*.h5"))
                                             if not g.endswith("topology.h5"))):
                with h5py.File(h5) as d:
                    t, x, p = float(d.attrs["time"]), d["position"][:, :2], d["pressure"][...]
                rows.append({"variant": name, "n": n, "step": step, "t": t,
                             **split(x, p, t, case.physics.viscosity, case.support_radius, get_kernel(case.kernel.name))})
            if snapshots is not None:
                from parsph.fields import taylor_green_pressure
                snapshots[name] = (t, x, p - p.mean(), taylor_green_pressure(x) * np.exp(-16 * np.pi ** 2
                                                                                        * case.physics.viscosity * t))
        last = [r for r in rows if r["variant"] == name]
        print(name, summary(last), flush=True)
    return rows


def summary(rows, after=0.1):
    """Means over t >= after (the first oscillations excluded) and the last step's values."""
    late = [r for r in rows if float(r["t"]) >= after] or rows
    mean = {k: float(np.mean([float(r[k]) for r in late])) for k in FIELDS[4:]}
    return {"variant": rows[0]["variant"], "n": int(rows[0]["n"]), "steps": len(rows) - 1,
            "t_end": float(rows[-1]["t"]), **{f"mean_{k}": v for k, v in mean.items()},
            "max_domain_mode": max(float(r["domain_mode"]) for r in late),
            "final_pressure_L2": float(rows[-1]["pressure_L2"])}


def markdown(rows):
    """The summary table (one row per variant) as markdown."""
    from parsph.reporting import table
    header = ["variant", "n", "steps", "t_end", "pressure L2 (mean, t >= 0.1)", "fraction of the error at wave numbers up to 6 (the flow's scale)",
              "domain-scale modes / exact rms (max)", "Shepard-smoothed L2 (mean)", "pressure L2 at t_end"]
    body = []
    for v in dict.fromkeys(r["variant"] for r in rows):
        s = summary([r for r in rows if r["variant"] == v])
        body.append([v, s["n"], s["steps"], f"{s['t_end']:.3g}", f"{s['mean_pressure_L2']:.3f}",
                     f"{s['mean_low_mode_fraction']:.3f}", f"{s['max_domain_mode']:.3f}",
                     f"{s['mean_shepard_L2']:.3f}", f"{s['final_pressure_L2']:.3f}"])
    return table(header, body)


def figure(rows, png):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    for v in dict.fromkeys(r["variant"] for r in rows):
        rs = [r for r in rows if r["variant"] == v]
        t = [float(r["t"]) for r in rs]
        ax[0].semilogy(t, [float(r["pressure_L2"]) for r in rs], label=v)
        ax[1].plot(t, [float(r["low_mode_fraction"]) for r in rs], label=v)
    ax[0].set(xlabel="t", ylabel="pressure L2", title="Taylor-Green Re = 100: pressure error")
    ax[1].set(xlabel="t", ylabel="fraction of e^2 at wave numbers <= 6", title="error at the flow's scale")
    ax[0].legend()
    fig.tight_layout()
    fig.savefig(png, dpi=120)


def snapshot_figure(snaps, png):
    """The particles of each variant's last step coloured by p - <p>, beside the exact field."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = list(snaps)
    fig, ax = plt.subplots(1, len(names) + 1, figsize=(3.6 * (len(names) + 1), 3.6))
    t, x, _, pe = snaps[names[0]]
    lim = np.abs(pe).max()
    for a, (title, xx, pp) in zip(ax, [("exact", x, pe - pe.mean())] + [(k, snaps[k][1], snaps[k][2]) for k in names]):
        sc = a.scatter(xx[:, 0], xx[:, 1], c=pp, s=4, cmap="RdBu_r", vmin=-lim, vmax=lim)
        a.set(title=f"{title}, t = {t:.2g}", aspect="equal", xticks=[], yticks=[])
    fig.colorbar(sc, ax=ax, shrink=0.8, label="p - <p>")
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--t-end", type=float, default=0.3)
    ap.add_argument("--variants", default="fast,damped,damped_filter")
    ap.add_argument("--csv")
    ap.add_argument("--png")
    ap.add_argument("--markdown")
    ap.add_argument("--marker", default="PRESSURE_MODES")
    ap.add_argument("--replot", metavar="CSV")
    ap.add_argument("--snapshots", metavar="PNG", help="the last step's particles coloured by pressure (not with --replot)")
    a = ap.parse_args(argv)
    if a.markdown and not (a.replot or a.csv):
        ap.error("--markdown needs --csv: the table in the docs is rendered from that CSV (--replot)")
    if a.replot:
        rows = list(csv.DictReader(open(a.replot)))
    else:
        snaps = {} if a.snapshots else None
        rows = run(a.n, a.t_end, a.variants.split(","), snaps)
        if a.snapshots:
            snapshot_figure(snaps, a.snapshots)
        if a.csv:
            from parsph.reporting import record_measurement
            record_measurement(a.csv)
            with open(a.csv, "w", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=FIELDS)
                w.writeheader()
                w.writerows(rows)
    if a.png:
        figure(rows, a.png)
    text = markdown(rows)
    if a.markdown:
        from parsph.reporting import write_generated
        png = f" --png {a.png}" if a.png else ""
        write_generated(a.markdown, a.marker, text, f"python -m parsph.benchmarks.pressure_modes --replot "
                        f"{a.replot or a.csv}{png} --markdown {a.markdown} --marker {a.marker}")
    print(text)


if __name__ == "__main__":
    main()
