"""The run's output directory: created and checked writable, locked for the run, and never
shared by two runs.

A run's identity is its case: the name and the fingerprint of the resolved case
(io/checkpoint.case_fingerprint: what defines the physics, not t_end or the output settings),
both in run.json. A fresh run into a directory that holds a run of the same identity replaces
its output (the particle steps, the index, diagnostics, probes; its checkpoints are kept, a
restart may want them); a directory holding another case's run is refused unless
`--overwrite`, which removes that run first (only the files parsph writes). A restart
continues the run its checkpoint belongs to and keeps what is there. While a run writes, rank
0 holds an exclusive lock on OUT/.parsph.lock (released when the process ends, whatever
ends it), so two runs started at once into one directory cannot interleave.
"""
import fcntl
import json
import os
import shutil

from parsph.errors import InputError

LOCK = ".parsph.lock"
RUN_FILES = ("run.json", "summary.json", "diagnostics.csv", "diagnostics.png", "probes.csv",
             "probes.csv.before_restart")
RUN_DIRS = ("data", "plots", "blowup")
_held = []          # the lock files this process holds (kept open for the run's lifetime)


def prepare(comm, case, restart=None, overwrite=False):
    """Create, check and lock case.output.directory for this run (collective): the verdict of
    rank 0 is broadcast, so every rank raises the same InputError."""
    path = case.output.directory
    problem, note = None, None
    if comm.rank == 0:
        problem = _usable(path)
        if problem is None:
            problem = _lock(path)
        if problem is None:
            problem, note = _claim(path, case, restart, overwrite)
    problem, note = comm.bcast((problem, note), root=0)
    if problem:
        raise InputError(problem)
    if note and comm.rank == 0:
        print(note, flush=True)


def _usable(path):
    if os.path.islink(path) and not os.path.exists(path):
        return (f"output directory '{path}' is a symbolic link to '{os.readlink(path)}', which does not exist: "
                "create its target or give another --out")
    if os.path.exists(path) and not os.path.isdir(path):
        return f"output directory '{path}' exists and is not a directory: give another --out"
    try:
        os.makedirs(path, exist_ok=True)
        probe = os.path.join(path, ".parsph-write-test")
        with open(probe, "w") as f:
            f.write("ok")
        os.remove(probe)
    except OSError as exc:
        return f"output directory '{path}' is not writable: {exc.strerror or exc}"
    return None


def _lock(path):
    f = open(os.path.join(path, LOCK), "a+")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.seek(0)
        who = f.read().strip() or "another process"
        f.close()
        return (f"output directory '{path}' is in use by another parsph run ({who}): wait for it to end, or "
                "give another --out")
    f.seek(0)
    f.truncate()
    f.write(f"pid {os.getpid()} on {os.uname().nodename}")
    f.flush()
    _held.append(f)
    return None


def _claim(path, case, restart, overwrite):
    """(problem, note): whether this run may write into `path`, after clearing what it replaces."""
    from parsph.io.checkpoint import case_fingerprint
    info = _run_info(path)
    if info is None:
        return None, None
    run_case = info.get("case") if isinstance(info, dict) else None
    theirs = (run_case.get("name") if isinstance(run_case, dict) else None,
              info.get("fingerprint") if isinstance(info, dict) else None)
    ours = (case.name, case_fingerprint(case))
    same = theirs[0] == ours[0] and theirs[1] in (None, ours[1])     # run.json of before fingerprints: by name
    if restart is not None and same:
        return None, None
    if not same and not overwrite:
        what = f"case '{theirs[0]}'" + ("" if theirs[0] != ours[0] else " with other settings")
        return (f"output directory '{path}' holds a run of {what} (fingerprint {theirs[1] or 'not recorded'}); "
                f"this is case '{ours[0]}' (fingerprint {ours[1]}): give another --out, or --overwrite to remove "
                "that run first"), None
    # a restart's own checkpoint may be in there: --overwrite then keeps the checkpoints
    removed = _remove_run(path, theirs[0], keep_checkpoints=same or restart is not None)
    note = None
    if same and os.path.isdir(os.path.join(path, "checkpoints")):
        note = (f"note: {path} held an earlier run of this case; its output is replaced, its checkpoints are kept "
                f"in {os.path.join(path, 'checkpoints')}")
    elif not same:
        note = f"note: --overwrite: removed the run of case '{theirs[0]}' from {path} ({removed} files)"
    return None, note


def _run_info(path):
    try:
        with open(os.path.join(path, "run.json")) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def _remove_run(path, name, keep_checkpoints):
    """Remove the files a run of case `name` wrote into `path`; returns how many."""
    gone = 0
    for f in RUN_FILES + ((f"{name}.xdmf",) if name else ()):
        p = os.path.join(path, f)
        if os.path.isfile(p):
            os.remove(p)
            gone += 1
    for d in RUN_DIRS + (() if keep_checkpoints else ("checkpoints",)):
        p = os.path.join(path, d)
        if os.path.isdir(p):
            gone += sum(len(files) for _, _, files in os.walk(p))
            shutil.rmtree(p)
    return gone
