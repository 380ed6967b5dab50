"""One run of `python -m parsph` for the research commands: a case (a TOML text or a case
document) written into a scratch directory, run there on the ranks asked for, and what it
wrote read back while the directory lives; the run's numbers come from its OUT/summary.json,
not from its printed lines.

    with launch(doc, name="dam_break_2d", ranks=2, args=["--t-end", "0.2"]) as run:
        if run.ok:
            rows = run.summary()["steps"], ...   # and any file in run.out

The studies and the benchmarks all run through it (parsph/benchmarks/runner.py adds the
PETSc log and the repeats).
"""
import contextlib
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass


def mpi_env(env=None):
    """The environment a run gets: this one, OpenMPI allowed to run as root (it refuses
    without being told), no diagnostics.png (PARSPH_FIGURES=0: the run's directory is scratch,
    and drawing the figure takes longer than a short run), and `env` on top."""
    out = dict(os.environ)
    out.setdefault("PARSPH_FIGURES", "0")
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        out.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
        out.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    out.update(env or {})
    return out


@dataclass
class Launched:
    """A finished run: its process, wall time (s, the whole process), output directory,
    case file (both inside the scratch directory, gone after the `with`)."""

    proc: subprocess.CompletedProcess
    wall: float
    out: pathlib.Path
    case_file: pathlib.Path

    @property
    def ok(self):
        return self.proc.returncode == 0

    def failure(self):
        """What the failed run said (parsph.reporting.run_failure)."""
        from parsph.reporting import run_failure
        return run_failure(self.proc)

    def summary(self):
        """OUT/summary.json: steps, t, particles, ranks, loop_s, particle_steps_per_s, peak_mb,
        energy and closure totals (parsph/run.py)."""
        with open(self.out / "summary.json") as f:
            return json.load(f)


@contextlib.contextmanager
def launch(case, name="case", ranks=1, args=(), timeout=None, env=None, cwd=None, oversubscribe=True, prefix="parsph-run-"):
    """Run parsph on `case` (a TOML text, a case document, or the name or path of a case file
    used as it is) on `ranks` ranks with the extra command-line `args` ("{scratch}" in one is
    the scratch directory, e.g. a -log_view file there); yields a Launched."""
    from parsph.studies.knobs import toml_dump
    with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
        tmp = pathlib.Path(tmp)
        if isinstance(case, dict) or (isinstance(case, str) and "\n" in case):
            case_file = tmp / f"{name}.toml"
            case_file.write_text(toml_dump(case) if isinstance(case, dict) else case)
            target = str(case_file)
        else:
            case_file, target = pathlib.Path(str(case)), str(case)
        out = tmp / "out"
        cmd = [sys.executable, "-m", "parsph", target, "--out", str(out),
               *[str(a).replace("{scratch}", str(tmp)) for a in args]]
        if ranks > 1:
            cmd = ["mpirun", "-n", str(ranks)] + (["--oversubscribe"] if oversubscribe else []) + cmd
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=mpi_env(env), cwd=cwd,
                              stdin=subprocess.DEVNULL)
        yield Launched(proc, time.perf_counter() - t0, out, case_file)
