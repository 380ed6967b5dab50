"""A quick look at a run without ParaView: particles of chosen output steps coloured by a
field, to PNG, and an animation of the whole run.

    python -m parsph.plot OUT [--field pressure|speed|vorticity|surface|density|volume|kind]
        [--steps first,last | all | S1,S2,...] [--png-dir DIR] [--animate FILE.gif|.mp4]
        [--axes 0,1] [--vmin V] [--vmax V] [--size INCHES]
    python -m parsph.plot OUT --probe NAME[,NAME...]     # probes.csv: pressure and wet share against t

OUT is a run's output directory (OUT/data/NAME_STEP.h5, as `python -m parsph` writes it on any
number of ranks: the files hold every particle in global-id order). The vorticity is the SPH
estimate with the first-order correction (exact for a linear field, at walls and free surfaces
too), from the fluid particles and the kernel and support of OUT/run.json, periodic images
included; in 3D its magnitude. PNGs go to OUT/plots/FIELD_STEP.png unless --png-dir is given.
MP4 needs ffmpeg; GIF is written by Pillow, which matplotlib brings.
"""
import argparse
import glob
import json
import os
import re
import sys

import numpy as np
from parsph.core.kinds import KIND_FLUID

from parsph.output_fields import FIELDS as REGISTRY

# the scalar fields of the output-field registry (parsph.output_fields); speed and vorticity are
# computed here when a run did not write them
_FIRST = ("pressure", "speed", "vorticity")
FIELDS = _FIRST + tuple(k for k, f in REGISTRY.items() if f.shape == "scalar" and k not in _FIRST + ("id", "mass"))
UNITS = {k: REGISTRY[k].unit for k in FIELDS} | {"kind": "0 fluid, 1 wall, 2 moving wall"}


class PlotError(Exception):
    """Bad input to the plot command (one message, exit status 2)."""


def output_steps(out):
    """[(step, path)] of the output files in OUT/data, by step."""
    files = [f for f in glob.glob(os.path.join(out, "data", "*.h5")) if not f.endswith("topology.h5")]
    steps = []
    for f in files:
        m = re.search(r"_(\d{8})\.h5$", f)
        if m:
            steps.append((int(m.group(1)), f))
    return sorted(steps)


def read_step(path):
    """The datasets and attributes of one output file: dict of arrays, 'time', 'step';
    PlotError if it cannot be read (truncated, not an output step)."""
    import h5py
    try:
        with h5py.File(path, "r") as f:
            data = {k: f[k][...] for k in f.keys()}
            data["time"], data["step"] = float(f.attrs["time"]), int(f.attrs["step"])
    except (OSError, KeyError) as exc:
        raise PlotError(f"{path}: cannot be read as an output step of parsph ({exc})") from None
    for k in ("position", "kind"):
        if k not in data:
            raise PlotError(f"{path}: has no dataset '{k}': not an output step of parsph")
    return data


CASE_KEYS = ("dimension", "spacing", "support_radius", "kernel", "lower", "upper", "periodic")


def run_case(out):
    """The resolved case of OUT/run.json (a dict), or None without a run.json; PlotError if it
    lacks what the plots read (a run.json of another program or version)."""
    try:
        with open(os.path.join(out, "run.json")) as f:
            case = json.load(f).get("case")
    except OSError:
        return None
    except ValueError as exc:
        raise PlotError(f"{os.path.join(out, 'run.json')}: not valid JSON ({exc})") from None
    missing = [k for k in CASE_KEYS if not isinstance(case, dict) or k not in case]
    if missing:
        raise PlotError(f"{os.path.join(out, 'run.json')}: its case has no {', '.join(missing)} (written by "
                        "another version of parsph?)")
    return case


def _periodic_images(x, lower, upper, periodic, reach):
    """(positions with periodic images within `reach` of each periodic side appended, index of
    the original particle of every row)."""
    idx = np.arange(len(x))
    for ax, per in enumerate(periodic):
        if not per:
            continue
        L = upper[ax] - lower[ax]
        lo, hi = x[:, ax] < lower[ax] + reach, x[:, ax] > upper[ax] - reach
        shift_lo, shift_hi = x[lo].copy(), x[hi].copy()
        shift_lo[:, ax] += L
        shift_hi[:, ax] -= L
        x = np.concatenate([x, shift_lo, shift_hi])
        idx = np.concatenate([idx, idx[lo], idx[hi]])
    return x, idx


def vorticity(x, v, vol, H, kernel, lower=None, upper=None, periodic=None):
    """SPH vorticity at every particle (parsph.core.vorticity): (n,) in 2D, |curl v| in 3D,
    1/s; x, v: (n, d); vol: (n,); periodic images are used where `periodic` says."""
    from parsph.core.vorticity import vorticity as at_points
    n = len(x)
    if periodic is not None and any(periodic):
        xa, src = _periodic_images(x, np.asarray(lower, float), np.asarray(upper, float), periodic, H)
    else:
        xa, src = x, np.arange(n)
    return at_points(xa, v[src], vol[src], n, H, kernel)


def field_of(data, name, case):
    """(values (n,), mask of the particles it is defined on) of field `name` in one step."""
    kind = data["kind"]
    fluid = kind == KIND_FLUID
    on = fluid if REGISTRY[name].fluid_only or name in ("pressure", "density", "volume") else np.ones(len(kind), bool)
    if name in data and name not in ("kind", "surface"):       # a field the run wrote
        return data[name], on
    if name == "speed":
        v = data["velocity"]
        return np.sqrt((v * v).sum(axis=1)), np.ones(len(kind), bool)
    if name == "kind":
        return kind.astype(float), np.ones(len(kind), bool)
    if name == "surface":
        if "surface" not in data:
            raise PlotError("--field surface: this run has no free-surface weight (its scene has no "
                            "[free_surface] detect = true); allowed here: " + ", ".join(f for f in FIELDS if f != "surface"))
        return data["surface"], fluid
    if name == "vorticity":
        from parsph.core.kernels import get_kernel
        d = int(case["dimension"]) if case else data["position"].shape[1]
        x, v, vol = data["position"][:, :d], data["velocity"][:, :d], data["volume"]
        dx = float(case["spacing"]) if case else float(np.median(vol)) ** (1.0 / d)
        H = float(case["support_radius"]) if case else 3.0 * dx
        kern = get_kernel(case["kernel"] if case else "wendland_c2")
        om = np.zeros(len(kind))
        om[fluid] = vorticity(x[fluid], v[fluid], vol[fluid], H, kern,
                              case and case["lower"], case and case["upper"], case and case["periodic"])
        return om, fluid
    if name not in data:
        raise PlotError(f"--field {name}: this run did not write it (a case asks for it with [output] fields = "
                        f"[\"{name}\"])")
    return data[name], on


def choose_steps(steps, spec):
    """The (step, path) pairs named by --steps: 'first', 'last', 'all' or step numbers."""
    if spec == "all":
        return steps
    by = dict(steps)
    chosen = []
    for s in spec.split(","):
        s = s.strip()
        if s == "first":
            chosen.append(steps[0])
        elif s == "last":
            chosen.append(steps[-1])
        elif s.isdigit() and int(s) in by:
            chosen.append((int(s), by[int(s)]))
        else:
            raise PlotError(f"--steps {spec}: '{s}' is not an output step; allowed: first, last, all or one of "
                            f"{', '.join(str(k) for k, _ in steps[:8])}{' ...' if len(steps) > 8 else ''}")
    return list(dict.fromkeys(chosen))


def _draw(ax, data, name, case, axes, vmin, vmax, cmap):
    vals, mask = field_of(data, name, case)
    x = data["position"]
    others = ~mask
    if others.any():                                  # walls in grey under a fluid field
        ax.scatter(x[others, axes[0]], x[others, axes[1]], s=_dot(len(x), ax), c="0.6", linewidths=0)
    sc = ax.scatter(x[mask, axes[0]], x[mask, axes[1]], s=_dot(len(x), ax), c=vals[mask], cmap=cmap,
                    vmin=vmin, vmax=vmax, linewidths=0)
    ax.set_aspect("equal")
    ax.set_xlabel("xyz"[axes[0]] + " [m]")
    ax.set_ylabel("xyz"[axes[1]] + " [m]")
    ax.set_title(f"{name} at t = {data['time']:.4g} s (step {data['step']})", fontsize=9)
    return sc


def _dot(n, ax):
    """Marker area (points^2) that tiles the axes with n particles."""
    w, h = ax.figure.get_size_inches() * 72 * 0.7
    return max(0.2, 0.9 * w * h / max(n, 1))


def _limits(datas, name, case, vmin, vmax):
    """Colour limits over all drawn steps (so that an animation's colours mean one thing)."""
    if vmin is not None and vmax is not None:
        return vmin, vmax
    lo, hi = np.inf, -np.inf
    for d in datas:
        vals, mask = field_of(d, name, case)
        if mask.any():
            q = np.percentile(vals[mask], [1, 99])
            lo, hi = min(lo, q[0]), max(hi, q[1])
    if name == "vorticity" and np.isfinite(lo):
        hi = max(abs(lo), abs(hi))
        lo = -hi if (case or {}).get("dimension", 2) == 2 else 0.0
    return (lo if vmin is None else vmin), (hi if vmax is None else vmax)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", help="a run's output directory")
    ap.add_argument("--field", default="pressure", help=f"one of {', '.join(FIELDS)} (default pressure)")
    ap.add_argument("--steps", default="first,last", help="first, last, all, or output step numbers, comma-separated")
    ap.add_argument("--png-dir", default=None, help="where the PNGs go (default OUT/plots)")
    ap.add_argument("--animate", default=None, metavar="FILE", help="also write every output step as a GIF or MP4")
    ap.add_argument("--axes", default=None, help="the two axes drawn, e.g. 0,2 (default 0,1; 0,2 in 3D)")
    ap.add_argument("--vmin", type=float, default=None)
    ap.add_argument("--vmax", type=float, default=None)
    ap.add_argument("--size", type=float, default=5.0, help="figure height in inches")
    ap.add_argument("--probe", default=None, metavar="NAMES",
                    help="instead of particles: the time series of these [[probe]] points of OUT/probes.csv")
    args = ap.parse_args(argv)
    try:
        return _probes(args) if args.probe else _run(args)
    except PlotError as exc:
        print(f"parsph.plot: {exc}", file=sys.stderr)
        return 2


def _probes(args):
    """OUT/plots/probe_NAME.png per probe: its pressure and wet share against t."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from parsph.io.probes import at_names, read_probes
    path = os.path.join(args.out, "probes.csv")
    try:
        data = read_probes(path)
    except OSError as exc:
        raise PlotError(f"--probe: cannot read {path} ({exc.strerror}); a run writes it when its case has [[probe]]")
    except ValueError as exc:
        raise PlotError(f"--probe: {exc}") from None
    have = sorted(at_names(list(data)))
    png_dir = args.png_dir or os.path.join(args.out, "plots")
    _check_outputs(args, png_dir)
    for name in args.probe.split(","):
        if name not in have:
            raise PlotError(f"--probe {name}: {path} has " + (f"the probes {', '.join(have)}" if have else "no probe"))
        fig, ax = plt.subplots(figsize=(1.6 * args.size, args.size))
        ax.plot(data["t"], data[f"{name}_p"], "k-", lw=0.8, label="p")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{name}: pressure [Pa]")
        wet = ax.twinx()
        wet.plot(data["t"], data[f"{name}_wet"], "C0-", lw=0.6)
        wet.set_ylabel("wet share", color="C0")
        wet.set_ylim(0, 1.05)
        fig.tight_layout()
        out = os.path.join(png_dir, f"probe_{name}.png")
        _save(lambda tmp: fig.savefig(tmp, dpi=110, format="png"), out)
        plt.close(fig)
        print(out)
    return 0


def _run(args):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    if args.field not in FIELDS:
        raise PlotError(f"--field {args.field}: allowed: {', '.join(FIELDS)}")
    steps = output_steps(args.out)
    if not steps:
        raise PlotError(f"{args.out}: no output steps (expected {os.path.join(args.out, 'data', 'NAME_STEP.h5')}, "
                        "as python -m parsph writes them)")
    case = run_case(args.out)
    dim = int(case["dimension"]) if case else read_step(steps[0][1])["position"].shape[1]
    axes = _axes(args.axes, dim)
    png_dir = args.png_dir or os.path.join(args.out, "plots")
    _check_outputs(args, png_dir)
    chosen = choose_steps(steps, args.steps)
    datas = [read_step(p) for _, p in chosen]
    cmap = {"vorticity": "RdBu_r", "kind": "tab10", "surface": "viridis"}.get(args.field, "viridis")
    vmin, vmax = _limits(datas, args.field, case, args.vmin, args.vmax)
    lower = np.min([d["position"].min(axis=0) for d in datas], axis=0)
    upper = np.max([d["position"].max(axis=0) for d in datas], axis=0)
    aspect = (upper[axes[0]] - lower[axes[0]]) / max(upper[axes[1]] - lower[axes[1]], 1e-12)
    figsize = (min(max(args.size * aspect + 1.5, 3.0), 4 * args.size), args.size)
    written = []
    for data in datas:
        fig, ax = plt.subplots(figsize=figsize)
        sc = _draw(ax, data, args.field, case, axes, vmin, vmax, cmap)
        fig.colorbar(sc, ax=ax, label=f"{args.field} [{UNITS[args.field]}]" if UNITS[args.field] else args.field)
        fig.tight_layout()
        path = os.path.join(png_dir, f"{args.field}_{data['step']:08d}.png")
        _save(lambda tmp: fig.savefig(tmp, dpi=110, format="png"), path)
        plt.close(fig)
        written.append(path)
        print(path)
    if args.animate:
        _animate(args, steps, case, axes, figsize, cmap)
        print(args.animate)
    return 0


def _animate(args, steps, case, axes, figsize, cmap):
    import matplotlib.pyplot as plt
    from matplotlib import animation
    datas = [read_step(p) for _, p in steps]
    vmin, vmax = _limits(datas, args.field, case, args.vmin, args.vmax)
    fig, ax = plt.subplots(figsize=figsize)
    lo = np.min([d["position"].min(axis=0) for d in datas], axis=0)
    hi = np.max([d["position"].max(axis=0) for d in datas], axis=0)

    def frame(k):
        ax.clear()
        sc = _draw(ax, datas[k], args.field, case, axes, vmin, vmax, cmap)
        ax.set_xlim(lo[axes[0]], hi[axes[0]])
        ax.set_ylim(lo[axes[1]], hi[axes[1]])
        return (sc,)

    sc = frame(0)[0]
    fig.colorbar(sc, ax=ax, label=args.field)
    fig.tight_layout()
    anim = animation.FuncAnimation(fig, frame, frames=len(datas), blit=False)
    writer = "pillow" if args.animate.lower().endswith(".gif") else "ffmpeg"
    ext = os.path.splitext(args.animate)[1]
    _save(lambda tmp: anim.save(tmp, writer=writer, fps=max(2, min(12, len(datas) // 4 or 2))), args.animate,
          suffix=ext)
    plt.close(fig)


def _axes(spec, dim):
    """The two axes drawn (--axes), checked against the run's dimension."""
    spec = spec or ("0,1" if dim == 2 else "0,2")
    try:
        axes = tuple(int(a) for a in spec.split(","))
    except ValueError:
        axes = ()
    if len(axes) != 2 or any(a < 0 or a >= dim for a in axes) or axes[0] == axes[1]:
        raise PlotError(f"--axes {spec}: give two different axes out of {', '.join(str(a) for a in range(dim))} "
                        f"(the run is {dim}D)")
    return axes


def _check_outputs(args, png_dir):
    """Every option that decides what is written, checked before anything is drawn."""
    import math
    if not (math.isfinite(args.size) and 0.5 <= args.size <= 100):
        raise PlotError(f"--size {args.size:g}: allowed: a figure height from 0.5 to 100 inches")
    for name, value in (("--vmin", args.vmin), ("--vmax", args.vmax)):
        if value is not None and not math.isfinite(value):
            raise PlotError(f"{name} {value}: must be a finite number")
    if args.vmin is not None and args.vmax is not None and not args.vmin < args.vmax:
        raise PlotError(f"--vmin {args.vmin:g} --vmax {args.vmax:g}: vmin must be below vmax")
    targets = [("--png-dir", png_dir)]
    if args.animate:
        if os.path.splitext(args.animate)[1].lower() not in (".gif", ".mp4"):
            raise PlotError(f"--animate {args.animate}: allowed: a .gif or .mp4 file")
        from matplotlib import animation
        if args.animate.lower().endswith(".mp4") and not animation.writers.is_available("ffmpeg"):
            raise PlotError(f"--animate {args.animate}: MP4 needs ffmpeg, which is not installed; write a .gif")
        targets.append(("--animate", os.path.dirname(os.path.abspath(args.animate))))
    for name, d in targets:
        try:
            os.makedirs(d, exist_ok=True)
            probe = os.path.join(d, ".parsph-plot-test")
            open(probe, "w").close()
            os.remove(probe)
        except OSError as exc:
            raise PlotError(f"{name}: cannot write into {d} ({exc.strerror or exc})") from None


def _save(write, path, suffix=".png"):
    """write(tmp) then rename it to path: a file is there whole or not at all."""
    tmp = path + ".tmp" + suffix
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


if __name__ == "__main__":
    raise SystemExit(main())
