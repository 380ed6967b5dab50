"""parsph side by side with PySPH on PySPH's Taylor-Green example (Re = 100, U = 1, L = 1,
c = 10 U, periodic unit square, to t = 2), same particle count, same final time, same
session: wall time and the L1 velocity error each reaches.

    python -m parsph.benchmarks.pysph_compare --pysph /path/to/venv/bin/pysph [--nx 100]
           [--variants "c=10,cfl=0.25,shift=2;c=10,cfl=0.5,shift=2"] [--csv FILE]

PySPH is not a dependency of parsph: install it in a separate environment
(`python3 -m venv /tmp/pysph && /tmp/pysph/bin/pip install pysph`). Its run is
`pysph run taylor_green --nx NX --scheme edac` (its default time step, 0.25 h / (c + U)
with h = dx; quintic spline); its wall time is its own "Run took" (without the
first-use compilation of its kernels); its error is the one its post-processing writes to
results.npz: L1 = mean |(|v| - |v_exact|)| / mean |v_exact|. parsph's error is the same
formula on its last output step (parsph.validate.exact gives the decaying exact field).
The two runs go one after the other, each on one core.
"""
import argparse
import glob
import os
import pathlib
import re
import subprocess
import sys
import tempfile
import time

import h5py
import numpy as np

from parsph.benchmarks.performance import ROOT, table, write_csv


def speed_l1(x, v, t, nu):
    """PySPH's Taylor-Green error: mean | |v| - |v_e| | / mean |v_e| (x, v: (n, 2))."""
    X, Y = 2 * np.pi * x[:, 0], 2 * np.pi * x[:, 1]
    f = np.exp(-8 * np.pi ** 2 * nu * t)
    ve = np.stack([np.sin(X) * np.cos(Y), -np.cos(X) * np.sin(Y)], axis=1) * f
    s, se = np.linalg.norm(v, axis=1), np.linalg.norm(ve, axis=1)
    return float(np.mean(np.abs(s - se)) / np.mean(se))


def run_parsph(nx, t_end, c, cfl, shift, ranks=1):
    text = (ROOT / "cases" / "taylor_green_re100.toml").read_text()
    text = re.sub(r"(?m)^spacing = .*$", f"spacing = {1.0 / nx!r}", text)
    text = re.sub(r"(?m)^c = .*$", f"c = {c!r}", text)
    text = re.sub(r"(?m)^\[time\]$", f"[time]\ncfl = {cfl!r}", text)
    text = re.sub(r"(?m)^t_end = .*$", f"t_end = {t_end!r}", text)
    if shift:
        text += f"\n[shifting]\ncoefficient = {shift!r}\n"
    with tempfile.TemporaryDirectory(prefix="parsph-vs-pysph-") as tmp:
        case = pathlib.Path(tmp) / "tg.toml"
        case.write_text(text)
        out = pathlib.Path(tmp) / "out"
        cmd = [sys.executable, "-m", "parsph", str(case), "--out", str(out), "--output-every", "1000000",
               "--progress-every", "1000"]
        if ranks > 1:
            cmd = ["mpirun", "-n", str(ranks)] + cmd
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            return {"code": "parsph", "error": (proc.stdout + proc.stderr).strip().splitlines()[-1], "wall_s": wall}
        last = sorted(f for f in glob.glob(str(out / "data" / "*.h5")) if not f.endswith("topology.h5"))[-1]
        with h5py.File(last) as f:
            t = float(f.attrs["time"]) if "time" in f.attrs else t_end
            x, v = f["position"][:, :2], f["velocity"][:, :2]     # written with 3 components
        steps = int(re.search(r"done: (\d+) steps", proc.stdout).group(1))
        dt = t_end / steps
        return {"code": "parsph", "scheme": f"C0, shifting A={shift:g}" if shift else "C0", "N": len(x),
                "c": c, "dt": dt, "steps": steps, "t": t, "wall_s": wall, "L1": speed_l1(x, v, t, 0.01),
                "particle_steps_per_s": len(x) * steps / wall}


def run_pysph(pysph, nx, scheme="edac"):
    with tempfile.TemporaryDirectory(prefix="pysph-tg-") as tmp:
        cmd = [pysph, "run", "taylor_green", "--nx", str(nx), "--scheme", scheme, "-d", tmp, "--pfreq", "100000"]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
        wall = time.perf_counter() - t0
        res = os.path.join(tmp, "results.npz")
        if not os.path.exists(res):
            return {"code": "PySPH", "error": (proc.stdout + proc.stderr).strip().splitlines()[-1], "wall_s": wall}
        d = np.load(res)
        log = pathlib.Path(tmp) / "taylor_green.log"
        took = re.search(r"Run took: ([0-9.]+)", log.read_text() if log.exists() else proc.stdout)
        if took:
            wall = float(took.group(1))     # the time stepping alone, without the kernels' compilation
        m = re.search(r"nfluid = (\d+), dt = ([0-9.e-]+)", proc.stdout)
        N, dt = int(m.group(1)), float(m.group(2))
        steps = int(round(2.0 / dt))
        return {"code": "PySPH", "scheme": scheme.upper(), "N": N, "c": 10.0, "dt": dt, "steps": steps,
                "t": float(d["t"][-1]), "wall_s": wall, "L1": float(d["l1"][-1]),
                "particle_steps_per_s": N * steps / wall}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pysph", default=None, help="the pysph command of a PySPH install (skip PySPH without)")
    ap.add_argument("--nx", type=int, default=100)
    ap.add_argument("--t-end", type=float, default=2.0)
    ap.add_argument("--variants", default="c=10,cfl=0.25,shift=2",
                    help="parsph runs: ';'-separated lists of c=..,cfl=..,shift=..")
    ap.add_argument("--csv", default=None)
    args = ap.parse_args(argv)
    rows = []
    if args.pysph:
        rows.append(run_pysph(args.pysph, args.nx))
        print(rows[-1], flush=True)
    for spec in args.variants.split(";"):
        kv = dict(item.split("=") for item in spec.split(","))
        rows.append(run_parsph(args.nx, args.t_end, float(kv.get("c", 10)), float(kv.get("cfl", 0.25)),
                               float(kv.get("shift", 0))))
        print(rows[-1], flush=True)
    print(table(["code", "scheme", "N", "c", "dt", "steps", "t", "wall [s]", "particle-steps/s", "L1 |v| error"],
                [[r["code"], r.get("scheme", ""), r.get("N", ""), r.get("c", ""), f"{r['dt']:.3g}" if "dt" in r else "",
                  r.get("steps", ""), r.get("t", ""), f"{r['wall_s']:.0f}",
                  f"{r['particle_steps_per_s']:.3g}" if "particle_steps_per_s" in r else "",
                  f"{r['L1']:.4f}" if "L1" in r else r.get("error", "")] for r in rows]))
    if args.csv:
        write_csv(args.csv, rows)
    return rows


if __name__ == "__main__":
    main()
