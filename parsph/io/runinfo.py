"""run.json: what was run (resolved case, PETSc options, ranks, version, git commit)."""
import json
import os
import pathlib
import subprocess
import time

import parsph


def atomic_write_text(path, text):
    """Write a whole file or nothing: write a temporary file, flush, fsync, rename."""
    path = pathlib.Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if tmp.exists():          # a full disk: no half-written file left behind
            tmp.unlink()
        raise


def git_commit():
    """The commit of the parsph source tree, with '+dirty' if it has changes; 'unknown' outside git."""
    src = pathlib.Path(parsph.__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "-C", str(src), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(src), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return rev + ("+dirty" if dirty else "")
    except Exception:
        return "unknown"


def write_run_info(path, case, comm_size, petsc_options, extra=None):
    """Write run.json (call on one rank)."""
    info = {
        "parsph_version": parsph.__version__,
        "git_commit": git_commit(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "ranks": comm_size,
        "petsc_options": petsc_options,
        "case": case.to_flat(),
    }
    if extra:
        info.update(extra)
    atomic_write_text(path, json.dumps(info, indent=2, sort_keys=False) + "\n")
    return info
