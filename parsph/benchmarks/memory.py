"""Where the bytes of a run go: the arrays alive at the closure's solution (the peak of an
evaluation: pairs, kernel values, the closure's rows, PETSc's matrices and hypre's
hierarchy all exist together) by structure, and the resident memory after every phase.

    python -m parsph.benchmarks.memory CASE [--n-side N] [--steps 3] [--csv FILE]
                                       [--formulation plain|standard] [-petsc_option ...]

One rank, in this process (the accounting reads the objects of the run). The numpy arrays
are found by walking the simulation's objects; PETSc's matrices report their own size
(MatGetInfo); what is left of the resident set (hypre's hierarchy, the Krylov vectors,
numba and Python) is the difference to the measured RSS.
"""
import argparse
import contextlib
import pathlib
import re
import subprocess
import sys
import tempfile

import numpy as np

from parsph.reporting import read_csv, table as markdown_table

ROOT = pathlib.Path(__file__).resolve().parents[2]

# structure of an array, from the attribute path it was found at
GROUPS = (
    ("candidates (Verlet list)", r"_candidates\."),
    ("pairs: indices, distances (offsets when read)", r"\.pairs\.(_?a|b|_rab|_r|start|self_index|x)$"),
    ("pairs: kernel values (log W; W, W'/r, grad W when read)", r"\.pk\."),
    ("closure: Q on the pairs (values of the matrix-free product)", r"mf_ctx\."),
    ("closure: CSR rows (order, columns)", r"closure\.(order|cols|indptr|R_\w+)$"),
    ("closure: per-row arrays", r"closure\.\w+$"),
    ("particles (owned + ghost rows)", r"particles\."),
    ("halo plan", r"halo\."),
)


def rss_mb():
    """(resident, peak resident) of this process in MB."""
    with open("/proc/self/status") as f:
        text = f.read()
    get = (lambda key: float(re.search(rf"{key}:\s+(\d+)", text).group(1)) / 1024.0)
    return get("VmRSS"), get("VmHWM")


def arrays(obj, path="sim", seen=None, out=None, depth=0):
    """[(bytes, path)] of the numpy arrays reachable from obj through parsph objects,
    dataclasses, dicts, lists and tuples (each buffer counted once)."""
    seen = set() if seen is None else seen
    out = [] if out is None else out
    if id(obj) in seen or depth > 8:
        return out
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        base = obj
        while isinstance(base.base, np.ndarray):
            base = base.base
        if base is obj or id(base) not in seen:
            seen.add(id(base))
            out.append((base.nbytes, path))
        return out
    if isinstance(obj, dict):
        items = obj.items()
    elif isinstance(obj, (list, tuple)):
        items = enumerate(obj)
    elif hasattr(obj, "__dataclass_fields__"):
        items = ((k, getattr(obj, k)) for k in obj.__dataclass_fields__)
    elif hasattr(obj, "__dict__") and type(obj).__module__.startswith("parsph"):
        items = vars(obj).items()
    else:
        return out
    for k, v in items:
        arrays(v, f"{path}.{k}" if not isinstance(k, int) else f"{path}[{k}]", seen, out, depth + 1)
    return out


def petsc_bytes(closure):
    """{name: bytes} of the closure's PETSc matrices: their allocated nonzeros (a value and
    a column index each) and row offsets (MatGetInfo; PETSc 3.18 reports no memory field)."""
    from petsc4py import PETSc
    per_nz = 8 + PETSc.IntType(0).itemsize
    out = {}
    holder = closure.problem if closure.problem is not None else closure      # during a solve: its problem's
    for name in ("Q", "R", "RR", "C", "P"):
        mat = getattr(holder, name, None)
        if mat is not None and mat.getType() != "python":
            info = mat.getInfo(PETSc.Mat.InfoType.LOCAL)
            out[name] = float(info["nz_allocated"]) * per_nz + 8.0 * mat.getLocalSize()[0]
    return out


def account(sim, n, closure=None):
    """Rows (structure, MB, bytes per particle) of what is alive now; closure: the
    PressureClosure whose PETSc matrices are counted (None: none)."""
    found = arrays(sim)
    sums = {g: 0.0 for g, _ in GROUPS}
    other = 0.0
    for b, path in found:
        for g, pattern in GROUPS:
            if re.search(pattern, path):
                sums[g] += b
                break
        else:
            other += b
    sums["other numpy arrays"] = other
    for name, b in (petsc_bytes(closure) if closure is not None else {}).items():
        sums[f"PETSc matrix {name}"] = b
    rss, _ = rss_mb()
    known = sum(sums.values())
    sums["rest of the resident set (hypre, Krylov vectors, numba, Python)"] = rss * 1048576.0 - known
    return [{"structure": k, "MB": v / 1048576.0, "bytes_per_particle": v / n} for k, v in sums.items()]


def measure(base, n_side, steps=3, petsc_args=()):
    """Run cases/<base>.toml at spacing 1/n_side for `steps` steps on one rank; returns
    (accounting rows at the last closure solution, [(phase, resident MB at its end)] of the
    last step, peak resident MB, N)."""
    import petsc4py
    petsc4py.init(["memory"] + list(petsc_args))
    from parsph._stack import release_freed_memory
    release_freed_memory()
    from mpi4py import MPI
    import parsph.profiling as profiling
    from parsph.case.loader import load_case
    from parsph.run import assemble
    from parsph.solvers import pressure

    phases = []              # (step, phase, resident MB at its end)
    original = profiling.phase
    state = {}

    @contextlib.contextmanager
    def phase(name):
        with original(name):
            yield
        if "sim" in state:
            rss, hwm = rss_mb()
            if hwm > state.get("hwm", 0.0) + 1.0:
                state.setdefault("raised", []).append((state["sim"].step, name, hwm))
                state["hwm"] = hwm
            phases.append((state["sim"].step, name, rss))
    for mod in list(sys.modules.values()):
        if getattr(mod, "__name__", "").startswith("parsph") and getattr(mod, "phase", None) is original:
            mod.phase = phase
    gauge = pressure.PressureClosure._gauge_and_record

    def at_solution(self, *a, **k):
        out = gauge(self, *a, **k)
        if "sim" in state:
            state["rows"] = account(state["sim"], state["N"], self)
        return out
    pressure.PressureClosure._gauge_and_record = at_solution
    from parsph.benchmarks.runner import case_text
    text = case_text(base, 1.0 / n_side)
    with tempfile.TemporaryDirectory(prefix="parsph-mem-") as tmp:
        (pathlib.Path(tmp) / "case.toml").write_text(text)
        case = load_case(pathlib.Path(tmp) / "case.toml").replace(**{"output.directory": str(pathlib.Path(tmp) / "out")})
        run = assemble(case, MPI.COMM_SELF, n_steps=steps, output=False)
        state.update(sim=run.sim, N=run.sim.n_global)
        run.execute()
    pressure.PressureClosure._gauge_and_record = gauge
    last = max(s for s, _, _ in phases) - 1     # the phases of the last step, its evaluation included
    print("the peak rose in: " + ", ".join(f"step {s} {k} ({v:.0f} MB)" for s, k, v in state.get("raised", [])))
    return state.get("rows", []), [(k, v) for s, k, v in phases if s >= last], rss_mb()[1], state["N"]


MEMORY_CASES = (("taylor_green_3d", 46), ("taylor_green", 316), ("taylor_green", 1000))


def sections(steps, quick):
    """The per-structure accounting of parsph.benchmarks.memory for each MEMORY_CASES run
    (each in its own process, so that each peak is its own), in the workloads' formulation
    (parsph.benchmarks.runner.FORMULATION)."""
    from parsph.benchmarks.runner import FORMULATION
    rows = []
    for base, n in MEMORY_CASES[:2] if quick else MEMORY_CASES:
        with tempfile.TemporaryDirectory(prefix="parsph-mem-") as tmp:
            csv_path = pathlib.Path(tmp) / "memory.csv"
            proc = subprocess.run([sys.executable, "-m", "parsph.benchmarks.memory", base, "--n-side", str(n),
                                   "--steps", str(min(steps, 3)), "--csv", str(csv_path),
                                   "--formulation", FORMULATION["name"]],
                                  capture_output=True, text=True, timeout=7200)
            if proc.returncode != 0:
                rows.append({"case": base, "n_side": n, "error": (proc.stdout + proc.stderr).strip()[-300:]})
                continue
            print(proc.stdout, flush=True)
            rows += [dict(r, n_side=n) for r in read_csv(csv_path)]
    return rows


def table(rows):
    """Structure x case table (bytes per particle) with the peak as the last row."""
    cases = []
    for r in rows:
        key = (r["case"], r.get("N"))
        if "error" not in r and key not in cases:
            cases.append(key)
    names = []
    for r in rows:
        if "error" not in r and r["structure"] not in names:
            names.append(r["structure"])
    get = {(r["case"], r.get("N"), r["structure"]): r for r in rows if "error" not in r}
    body = [[name] + [f"{get[(c, N, name)]['bytes_per_particle']:,.0f}" if (c, N, name) in get else ""
                      for c, N in cases] for name in names]
    peak = {(r["case"], r.get("N")): r["peak_MB"] * 1048576.0 / r["N"] for r in rows if "error" not in r}
    body.append(["**peak resident set (VmHWM)**"] + [f"**{peak[k]:,.0f}**" for k in cases])
    return markdown_table(["bytes per particle"] + [f"{'3D' if c.endswith('3d') else '2D'} N = {N:,}" for c, N in cases], body)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m parsph.benchmarks.memory", description=__doc__.splitlines()[0])
    ap.add_argument("case", help="a case of cases/ (its name)")
    ap.add_argument("--n-side", type=int, default=46, help="particles per unit length (spacing 1/N)")
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--csv", default=None)
    ap.add_argument("--formulation", choices=("plain", "standard"), default="plain",
                    help="the workload's formulation (parsph.benchmarks.runner.case_text)")
    args, petsc_args = ap.parse_known_args(argv)
    from parsph.benchmarks.runner import FORMULATION
    FORMULATION["name"] = args.formulation
    rows, phases, peak, N = measure(args.case, args.n_side, args.steps, petsc_args)
    print(f"{args.case} at 1/{args.n_side}: {N} particles, peak resident {peak:.0f} MB = "
          f"{peak * 1048576.0 / N:.0f} bytes per particle")
    print("alive at the last closure solution:")
    for r in rows:
        print(f"  {r['structure']:<66s} {r['MB']:9.1f} MB {r['bytes_per_particle']:9.0f} B/particle")
    print("resident at the end of each phase of the last step: " + ", ".join(f"{k} {v:.0f}" for k, v in phases)
          + " MB")
    if args.csv:
        from parsph.reporting import write_csv
        write_csv(args.csv, [dict(r, case=args.case, N=N, peak_MB=peak) for r in rows])


if __name__ == "__main__":
    main()
