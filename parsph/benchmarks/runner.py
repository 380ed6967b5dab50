"""Run parsph on a generated case file and read back what it measured: the runner every
benchmark of parsph.benchmarks shares (a subprocess per run, `python -m parsph`, under
mpirun for more than one rank; phases from -log_view).

best_of: repeated runs of one configuration, interleaved with the others' by the caller,
the fastest kept with the spread (this machine's timings move by 10-20 % between runs).
"""
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[2]
PETSC_EVENTS = ("SNESSolve", "SNESFunctionEval", "KSPSolve", "PCSetUp", "PCApply", "MatMult")


# the formulation the benchmark workloads run: "plain" (the Lagrangian model, what issues 7 and
# 20 measured and target) or "standard" (the shipped cases as they are, the standard
# regularisation from the defaults); parsph.benchmarks.performance --formulation sets it
FORMULATION = {"name": "plain"}


def case_text(base, spacing, extra=""):
    """A case file from cases/<base>.toml with the spacing replaced, c = 10 (the periodic cases'
    peak speed is 1 m/s) and lines in its [kernel] table (e.g. a skin), as the plain model unless
    FORMULATION says "standard"."""
    text = (ROOT / "cases" / f"{base}.toml").read_text()
    text = re.sub(r"(?m)^spacing = .*$", f"spacing = {spacing!r}", text)
    # the throughput and memory workload keeps the c it has been measured at since issue 7 (10 U),
    # whatever c the shipped case's flow uses: a step's cost depends on c through dt
    text = re.sub(r"(?m)^c = .*$", "c = 10.0", text)
    if extra:
        text = text.replace("[kernel]\n", "[kernel]\n" + extra + "\n") if "[kernel]\n" in text \
            else text + "\n[kernel]\n" + extra + "\n"
    if FORMULATION["name"] == "plain":
        text += '\n[model]\nregularisation = "none"\n'
    return text


def run(text, ranks=1, steps=20, args=(), env=None, oversubscribe=False, timeout=7200, tree=None):
    """Run parsph on a case text; returns a dict of what it measured (or 'error'). tree: a
    directory holding another parsph checkout to run instead of this one (a baseline)."""
    from parsph.studies.harness import launch
    env = dict(env or {}, **({"PYTHONPATH": str(tree)} if tree else {}))
    extra = ["--steps", str(steps), "--output-every", str(10 * steps), "--progress-every", str(10 * steps),
             "-log_view", ":{scratch}/log_view.txt", *args]
    with launch(text, name="bench", ranks=ranks, args=extra, timeout=timeout, env=env, cwd=tree,
                oversubscribe=oversubscribe, prefix="parsph-bench-") as r:
        if not r.ok:
            return {"error": (r.proc.stdout + r.proc.stderr).strip().splitlines()[-1:] or ["?"], "wall": r.wall}
        res = {"wall": r.wall, "steps": steps, "ranks": ranks}
        s = r.summary()
        res.update(N=s["particles"], rate=s["particle_steps_per_s"], rebuilds=s["rebuilds"],
                   ghost_owned=s["ghost_owned"], peak_mb=s["peak_mb"], halo_updates=s["halo_updates"],
                   halo_kib=s["halo_kib"], newton=s["newton_per_step"], ksp=s["ksp_per_step"],
                   max_volume_error=s["max_volume_error"], amg_setups=s.get("amg_setups", ""))
        res["phases"] = _events((r.out.parent / "log_view.txt").read_text(), steps + 1)
        return res


def summary(out):
    """OUT/summary.json of a finished run (what its closing lines say, for programs)."""
    import json
    with open(pathlib.Path(out) / "summary.json") as f:
        return json.load(f)


def _events(text, evaluations):
    """Seconds per evaluation of the parsph phases and some PETSc events (max over ranks)."""
    out = {}
    for line in text.splitlines():
        parts = line.split()
        if len(parts) > 3 and (parts[0].startswith("parsph:") or parts[0] in PETSC_EVENTS):
            try:
                out[parts[0].replace("parsph:", "")] = float(parts[3]) / evaluations
            except ValueError:
                pass
    return out


def flat(res, **labels):
    """One CSV row: labels, scalar results, phases as phase_<name> (s per evaluation)."""
    row = dict(labels)
    row.update({k: v for k, v in res.items() if k not in ("phases", "error")})
    if "error" in res:
        row["error"] = " ".join(res["error"])
    row.update({f"phase_{k}": v for k, v in res.get("phases", {}).items()})
    return row


def best_of(results):
    """The fastest of repeated runs of one configuration (dicts of run()), with repeats and
    rate_min, the slowest's rate; the first failure if every run failed."""
    ok = [r for r in results if "rate" in r]
    if not ok:
        return results[0]
    best = dict(max(ok, key=lambda r: r["rate"]))
    best.update(repeats=len(ok), rate_min=min(r["rate"] for r in ok))
    return best
