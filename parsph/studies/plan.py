"""A study's plan, checked before its first run: the grid of knob values, the files it will
write, and what it will cost (parsph.studies.study). A bad plan is a StudyError: one message,
exit status 2, nothing run and nothing written.
"""
import math
import os

# particle-steps per second per rank assumed by the estimate: the 2D throughput target the
# project measures itself against (docs/status.md); small runs are slower per particle
RATE = 1e5
MAX_RUNS, MAX_SECONDS = 100, 3600.0       # above either, a study asks for --yes


class StudyError(Exception):
    """Bad input to the study command (one message, exit status 2)."""


def points(sweeps, sets, one_at_a_time, known, parse):
    """The knob dicts of the runs: the Cartesian product of the --sweep values (or each swept
    value alone, the others at the case's), each with the --set knobs. `known(name)`: whether
    a knob exists; parse: text -> value."""
    def pairs(spec, flag):
        k, eq, vals = spec.partition("=")
        if not eq or not k:
            raise StudyError(f"{flag} {spec!r}: give KNOB=v1,v2,... (e.g. {flag} cfl=0.5,1)")
        if not known(k):
            raise StudyError(f"{flag} {spec!r}: unknown knob {k!r} (python -m parsph.studies.study --help lists them)")
        values = [v for v in vals.split(",")]
        if not values or any(v.strip() == "" for v in values):
            raise StudyError(f"{flag} {spec!r}: a value is empty")
        out = [(k, parse(v.strip())) for v in values]
        for _, v in out:
            _check_value(flag, k, v)
        return out
    grid = [pairs(s, "--sweep") for s in sweeps]
    fixed = {}
    for s in sets:
        (k, v), *more = pairs(s, "--set")
        if more:
            raise StudyError(f"--set {s!r}: one value only (a swept knob is --sweep)")
        fixed[k] = v
    import itertools
    combos = [[kv] for axis in grid for kv in axis] if one_at_a_time else list(itertools.product(*grid))
    return [fixed | dict(c) for c in combos]


def _check_value(flag, k, v):
    numeric = isinstance(v, (int, float)) and not isinstance(v, bool)
    if k == "resolution" and not (isinstance(v, int) and not isinstance(v, bool) and v >= 2):
        raise StudyError(f"{flag} {k}={v}: a resolution is a whole number of particles per side, at least 2")
    if k in ("spacing", "dt", "c", "support", "cfl") and not (numeric and math.isfinite(v) and v > 0):
        raise StudyError(f"{flag} {k}={v}: must be a finite number > 0")


def check_writable(paths):
    """Each file the study will write can be written (its directory exists and takes a file)."""
    for flag, path in paths:
        if not path:
            continue
        d = os.path.dirname(os.path.abspath(path))
        if os.path.isdir(path):
            raise StudyError(f"{flag} {path}: is a directory; give a file")
        probe = os.path.join(d, f".parsph-study-test-{os.getpid()}")
        try:
            open(probe, "w").close()
            os.remove(probe)
        except OSError as exc:
            raise StudyError(f"{flag} {path}: cannot write into {d} ({exc.strerror or exc})") from None


def estimate(case):
    """Seconds the run of a resolved Case takes at RATE (its particles times its steps)."""
    from parsph.scene import count_particles
    steps = case.time.t_end / case.time.dt if case.time.dt else case.time.t_end * case.physics.c / (case.time.cfl * case.particles.spacing)
    return count_particles(case) * steps / RATE
