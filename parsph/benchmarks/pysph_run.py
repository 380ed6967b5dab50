"""One run of a PySPH 1.0b2 example, for the benchmarks that put parsph beside it: `pysph run
EXAMPLE ARGS -d DIR` in a temporary directory (one core), what the run printed and wrote,
and PySPH's own Python for post-processing its output there.

    with pysph_run(pysph, "dam_break.db_2d_buchner", ["--dx", "0.04"], "pysph-buchner-") as run:
        if run.failed():
            return {"error": run.error()}
        wall = run.wall_s()              # its own "Run took", start-up outside it
        data = run.post(SCRIPT, out)     # SCRIPT run by PySPH's python in the run's directory
"""
import contextlib
import os
import pathlib
import re
import shutil
import subprocess
import tempfile
import time


class PySPHRun:
    """A finished PySPH run: dir (its output directory), proc (the CompletedProcess), wall
    (s, the whole process), python (PySPH's interpreter)."""

    def __init__(self, directory, proc, wall, python):
        self.dir, self.proc, self.wall, self.python = directory, proc, wall, python

    def took(self):
        """The time loop PySPH reports ("Run took: S" in its log, else its output), s; None
        when it did not finish."""
        logs = list(pathlib.Path(self.dir).glob("*.log"))
        m = re.search(r"Run took: ([0-9.]+)", logs[0].read_text() if logs else self.proc.stdout)
        return float(m.group(1)) if m else None

    def wall_s(self):
        """took(), or the whole process's time when PySPH reports none (s)."""
        took = self.took()
        return took if took is not None else self.wall

    def failed(self):
        """True when PySPH exited with an error status."""
        return self.proc.returncode != 0

    def error(self, extra=""):
        """"exit N: the last line it printed" (extra: more output to take the line from)."""
        last = (self.proc.stdout + self.proc.stderr + extra).strip().splitlines()[-1:] or [""]
        return f"exit {self.proc.returncode}: {last[0]}"

    def search(self, pattern):
        """The first group of `pattern` in what PySPH printed, or None."""
        m = re.search(pattern, self.proc.stdout)
        return m.group(1) if m else None

    def last_iteration(self):
        """The iteration of the last output file it wrote (they are named by it), or ""."""
        return max((int(f.stem.rsplit("_", 1)[1]) for f in pathlib.Path(self.dir).glob("*_[0-9]*.npz")), default="")

    def post(self, script, *args):
        """Run `script` with PySPH's python in the run's directory: the CompletedProcess."""
        return subprocess.run([self.python, "-c", script, *map(str, args)], capture_output=True, text=True,
                              cwd=self.dir)


@contextlib.contextmanager
def pysph_run(pysph, example, args, prefix="pysph-"):
    """Run `pysph run example *args` in a temporary directory (removed after the block) and
    yield the PySPHRun. pysph: the `pysph` command (a path, or a name on PATH)."""
    pysph = os.path.abspath(shutil.which(pysph) or pysph)      # it runs in the temporary directory
    python = os.path.join(os.path.dirname(pysph), "python")
    with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
        t0 = time.perf_counter()
        proc = subprocess.run([pysph, "run", example, *map(str, args), "-d", tmp], capture_output=True, text=True,
                              cwd=tmp)
        yield PySPHRun(tmp, proc, time.perf_counter() - t0, python)
