"""What a study draws: the non-dominated runs (Pareto front) of error against cost, the
outcome of every run on the plane of two knobs, and the outcome labels (parsph.studies.study).
Each figure function returns what it drew, so a test can check the figure's content."""
import numpy as np

from parsph.studies.knobs import KNOB_COLUMNS


def pareto(rows, x, y):
    """Indices of the non-dominated rows (smaller x and smaller y are better)."""
    ok = [i for i, r in enumerate(rows) if isinstance(r.get(x), float) and isinstance(r.get(y), float)
          and np.isfinite(r[x]) and np.isfinite(r[y])]
    return [i for i in ok if not any(rows[j][x] <= rows[i][x] and rows[j][y] <= rows[i][y]
                                     and (rows[j][x], rows[j][y]) != (rows[i][x], rows[i][y]) for j in ok)]


OUTCOMES = (("energy grew", "stop: energy growth"), ("closure failed", "stop: closure failed"),
            ("no neighbour", "stop: isolated particle"), ("coincide", "stop: coincident particles"),
            ("clumped", "stop: clumped"), ("non-finite", "stop: non-finite state"),
            ("left the domain", "stop: left the domain"), ("time step collapsed", "stop: dt collapsed"),
            ("implicit midpoint", "stop: midpoint diverged"), ("volume error", "stop: volume error"))


def outcome(row):
    """'stable', 'stop: <criterion>' (exit status 4 with a diagnosis) or 'FAILED' (anything else)."""
    if row.get("status") == 0:
        return "stable"
    if row.get("status") == 4:
        text = row.get("failure", "")
        return next((label for key, label in OUTCOMES if key in text), "stop: other")
    return "FAILED"


def stability_map(rows, png, kx, ky, title):
    """Outcome of every run on the (kx, ky) plane of two knobs, log axes where numeric.
    Returns what it drew: {outcome: [(x, y), ...]}."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = [r for r in rows if kx in r and ky in r]       # one-at-a-time grids: runs on the plane only
    labels = sorted({outcome(r) for r in rows}, key=lambda o: (o != "stable", o == "FAILED", o))
    style = {"stable": ("o", "C2")} | {o: (m, c) for o, m, c in zip(
        [o for o in labels if o != "stable"], "xsD^v<>P*", ["C1", "C3", "C4", "C5", "C6", "C7", "C8", "C9", "k"])}
    fig, ax = plt.subplots(figsize=(8.4, 4.6))
    drawn = {}
    for o in labels:
        sel = [r for r in rows if outcome(r) == o]
        drawn[o] = [(r[kx], r[ky]) for r in sel]
        m, c = style[o]
        ax.scatter([r[kx] for r in sel], [r[ky] for r in sel], marker=m, c=c, s=70, label=f"{o} ({len(sel)})")
    for r in rows:
        if outcome(r) == "stable" and isinstance(r.get("energy_drift"), float):
            ax.annotate(f"{r['energy_drift']:.0e}", (r[kx], r[ky]), fontsize=6, xytext=(4, 4),
                        textcoords="offset points")
        if {kx, ky} == {"dt", "c"} and isinstance(r.get("dx"), float):
            # the acoustic Courant number of a fixed step: where the leapfrog's limit is
            ax.annotate(f"dt c/dx {r['dt'] * r['c'] / r['dx']:.2g}", (r[kx], r[ky]), fontsize=6,
                        xytext=(4, -9), textcoords="offset points", color="0.35")
    for k, set_scale in ((kx, ax.set_xscale), (ky, ax.set_yscale)):
        vals = [r[k] for r in rows if isinstance(r.get(k), (int, float))]
        if vals and min(vals) > 0 and max(vals) / min(vals) > 20:
            set_scale("log")
    ax.set_xlabel(kx)
    ax.set_ylabel(ky)
    ax.set_title(f"{title}: outcome of {len(rows)} runs (numbers: max |E - E0| / E_k(0))", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return drawn


def pareto_figure(rows, png, title, error=None):
    """The error against wall time and against memory, the non-dominated runs joined.
    Returns what it drew: {x: {"points": [(x, error)], "front": [(x, error)]}} for x in
    wall_s, peak_mb."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    error = error or next((k for k in ("velocity_L2", "front_rms_MM") if any(k in r for r in rows)), "energy_drift")
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    varying = {k for k in (rows[0] if rows else {}) if len({str(r.get(k)) for r in rows}) > 1}
    drawn = {}
    for a, x, label in ((ax[0], "wall_s", "wall time [s]"), (ax[1], "peak_mb", "peak memory per rank [MB]")):
        good = [r for r in rows if isinstance(r.get(error), float) and np.isfinite(r[error])]
        front = set(pareto(good, x, error))
        drawn[x] = {"points": [(r[x], r[error]) for r in good],
                    "front": sorted((good[i][x], good[i][error]) for i in front)}
        groups = sorted({str(r.get("closure", "")) for r in good})
        for g, (m, col) in zip(groups, zip("os^D", ("0.6", "C0", "C2", "C4"))):
            sel = [r for r in good if str(r.get("closure", "")) == g]
            a.scatter([r[x] for r in sel], [r[error] for r in sel], c=col, marker=m,
                      label=f"runs, closure {g}" if len(groups) > 1 else "runs")
        fr = sorted((good[i] for i in front), key=lambda r: r[x])
        a.plot([r[x] for r in fr], [r[error] for r in fr], "o-", c="C3", label="non-dominated")
        for i in front:
            a.annotate(_label(good[i], varying), (good[i][x], good[i][error]), fontsize=6)
        a.set_xlabel(label)
        a.set_ylabel(error)
        if not good:
            # every run failed (or has no error): a figure that says so, with each failure's diagnosis
            a.text(0.5, 0.5, "no run to draw: every run failed\n" + "\n".join(
                f"{_label(r, varying)}: {str(r.get('failure', r.get('outcome', '?')))[:60]}" for r in rows[:8]),
                ha="center", va="center", fontsize=7, transform=a.transAxes)
            continue
        positive = all(r[error] > 0 for r in good) and all(r[x] > 0 for r in good)
        if x == "wall_s" and positive:
            a.set_xscale("log")
        if positive:
            a.set_yscale("log")
        a.legend(fontsize=7)
    failed = sum(1 for r in rows if r.get("status"))
    fig.suptitle(f"{title} ({len(rows)} runs, {failed} failed)")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return drawn


def _label(r, varying=None):
    """The knobs of a row as k=v,... (only those in varying, if given: the swept ones)."""
    return ",".join(f"{k}={r[k]}" for k in r if (k in KNOB_COLUMNS or k.startswith("petsc.")) and r[k] != ""
                    and (varying is None or k in varying))
