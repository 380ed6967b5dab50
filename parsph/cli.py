"""Command line: `[mpirun -n N] python -m parsph CASE [options] [PETSc options]`.

Double-dash options are parsph's; single-dash options (`-pressure_snes_monitor`,
`-log_view`, ...) go to the PETSc options database, which is initialised here and only
here (petsc4py.init). Bad input gives one message and exit status 2 on every rank, before
anything is written.
"""
import argparse
import math
import os
import sys

from parsph.preflight import refuse_what_cannot_run
from parsph.errors import InputError, StackError

VALUE_OPTIONS = {"--out", "--steps", "--t-end", "--output-every", "--progress-every", "--checkpoint-every",
                 "--checkpoint-minutes", "--checkpoint-keep"}

EPILOG = """\
PETSc options: any single-dash option is passed to PETSc, e.g. -log_view,
-pressure_snes_monitor, -pressure_ksp_type gmres. Put them after CASE. Options PETSc
did not use are reported at the end of the run.

examples:
  python -m parsph --list
  mpirun -n 2 python -m parsph taylor_green --steps 20 --out /tmp/tg
  ./run_mpi.sh -n 2 cases/taylor_green.toml -log_view
"""


# options PETSc reads without a prefix that are worth passing (logging, debugging, help)
GLOBAL_PETSC_OPTIONS = {
    "log_view", "log_view_memory", "log_trace", "log_all", "log_exclude", "options_left", "options_view",
    "options_monitor", "help", "info", "malloc_debug", "malloc_dump", "malloc_test", "malloc_view",
    "memory_view", "on_error_abort", "on_error_attach_debugger", "start_in_debugger", "no_signal_handler",
    "fp_trap", "objects_dump", "check_pointer_intensity", "version", "history", "saws_port",
}
# prefixes of parsph's PETSc solvers: an option with another prefix would be silently unused
PETSC_PREFIXES = ("pressure_",)


def check_petsc_options(petsc_args):
    """InputError for a PETSc option that no parsph solver and no global PETSc option reads."""
    for a in petsc_args:
        if not a.startswith("-") or _is_number(a):
            continue
        name = a.lstrip("-")
        if name in GLOBAL_PETSC_OPTIONS or name.startswith(PETSC_PREFIXES):
            continue
        raise InputError(f"PETSc option {a}: no parsph solver reads it. Solver options take the prefix "
                         f"{', '.join('-' + p for p in PETSC_PREFIXES)} (e.g. -pressure_ksp_type gmres); "
                         f"global PETSc options allowed: {', '.join('-' + g for g in sorted(GLOBAL_PETSC_OPTIONS))}")


def _is_number(s):
    try:
        float(s)
        return True
    except ValueError:
        return False


def _looks_like_case(s):
    from parsph.case.loader import CASES_DIR
    return (CASES_DIR / f"{s}.toml").is_file() or (s.endswith(".toml") and os.path.isfile(s))


def split_argv(argv):
    """Split argv into (parsph arguments, PETSc options).

    A single-dash token (not a number, not -h/-v) starts a PETSc option; the next token is
    its value unless it looks like an option, or it is the case and no case was given yet.
    """
    ours, petsc = [], []
    seen_positional = False
    i = 0
    while i < len(argv):
        a = argv[i]
        if a.startswith("--"):
            ours.append(a)
            if a in VALUE_OPTIONS and i + 1 < len(argv):
                ours.append(argv[i + 1])
                i += 1
        elif a in ("-h", "-v"):
            ours.append(a)
        elif a.startswith("-") and len(a) > 1 and not _is_number(a):
            petsc.append(a)
            if i + 1 < len(argv):
                nxt = argv[i + 1]
                is_value = not nxt.startswith("-") or _is_number(nxt)
                if is_value and not (not seen_positional and _looks_like_case(nxt)):
                    petsc.append(nxt)
                    i += 1
        else:
            ours.append(a)
            seen_positional = True
        i += 1
    return ours, petsc


class _Parser(argparse.ArgumentParser):
    """argparse that prints on rank 0 only and raises InputError instead of exiting."""

    def __init__(self, *a, rank=0, **kw):
        self._rank = rank
        super().__init__(*a, **kw)

    def _print_message(self, message, file=None):
        if self._rank == 0 and message:
            (file or sys.stdout).write(message)

    def error(self, message):
        raise InputError(f"{message} (see `python -m parsph --help`)")


def build_parser(rank=0):
    p = _Parser(prog="parsph", rank=rank, description="Information-theoretic SPH on PETSc/MPI.",
                epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("case", nargs="?", help="a case name from cases/ (see --list) or a path to a .toml file")
    p.add_argument("--list", action="store_true", help="list the cases in cases/ and exit")
    p.add_argument("--out", metavar="DIR", help="output directory (default: the case's, out/<name>)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--steps", type=int, metavar="N", help="run to step N (0: write the initial state only); "
                   "with --restart N counts from the start of the original run")
    g.add_argument("--t-end", type=float, metavar="T", help="run to time T (s) instead of the case's t_end")
    p.add_argument("--output-every", type=int, metavar="N", help="write an output step every N steps")
    p.add_argument("--progress-every", type=int, metavar="N", help="print a progress line every N steps")
    p.add_argument("--checkpoint-every", type=int, metavar="N", help="write a checkpoint every N steps")
    p.add_argument("--checkpoint-minutes", type=float, metavar="M", help="write a checkpoint every M minutes of wall time")
    p.add_argument("--checkpoint-keep", type=int, metavar="K", help="keep the newest K checkpoints (default 2)")
    p.add_argument("--restart", nargs="?", const="latest", metavar="CHECKPOINT",
                   help="continue from CHECKPOINT (default: the newest in OUT/checkpoints)")
    p.add_argument("--tolerances", choices=("loose", "medium", "tight"), default=None,
                   help="set the time step (CFL number) and the closure's solver tolerances together; they trade cost "
                        "for time-step and solver error only, not the error of the spacing, support or c "
                        "(docs/accuracy-tradeoffs.md); keys the case file sets and PETSc options on the command line win")
    p.add_argument("--overwrite", action="store_true",
                   help="--out holds another case's run: remove it first (otherwise that is refused)")
    p.add_argument("--fidelity", help=argparse.SUPPRESS)       # renamed: refused with the new name
    p.add_argument("--backend", choices=("numba", "numpy"), default=None,
                   help="pair loops compiled with numba (the default when installed) or numpy's (the reference)")
    p.add_argument("-v", "--verbose", action="store_true", help="every rank reports, not only rank 0")
    p.add_argument("--version", action="store_true", help="print the version and exit")
    return p


def main(argv=None):
    """Entry point of `parsph` and `python -m parsph`; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    from parsph._stack import check_stack
    try:
        check_stack()
    except StackError as exc:
        print(exc, file=sys.stderr)
        return exc.status
    ours, petsc_args = split_argv(argv)
    refused = _refused_before_mpi(ours, petsc_args)
    if refused is not None:
        return refused
    from mpi4py import MPI
    import petsc4py
    # -options_left: PETSc reports, at the end, every option nothing used (a typo, say)
    petsc4py.init([sys.argv[0] or "parsph"] + petsc_args + (["-options_left"] if petsc_args else []))
    from parsph._stack import release_freed_memory
    release_freed_memory()
    from parsph.parallel.failure import run_collectively
    comm = MPI.COMM_WORLD
    return run_collectively(comm, lambda: _main(comm, ours, petsc_args))


def _launcher_rank():
    """This process's rank as the MPI launcher numbers it (0 without one), read before MPI starts."""
    for var in ("OMPI_COMM_WORLD_RANK", "PMIX_RANK", "PMI_RANK", "SLURM_PROCID"):
        if os.environ.get(var, "").isdigit():
            return int(os.environ[var])
    return 0


def _parsed(rank, ours, petsc_args):
    """The parsed command line, its options checked (InputError)."""
    args = build_parser(rank).parse_args(ours)
    if args.fidelity is not None:
        raise InputError(f"--fidelity {args.fidelity}: renamed --tolerances loose|medium|tight (it sets the time step "
                         "and the solver tolerances, not the accuracy of the spacing, support or c)")
    check_petsc_options(petsc_args)
    if not (args.case or args.version or args.list):
        raise InputError("no CASE given: name a case from `python -m parsph --list` or a .toml path"
                         " (PETSc options go after CASE)")
    return args


def _case_of(args):
    """The case the command line names, with its overrides (InputError)."""
    from parsph.case import find_case, load_case
    case = load_case(find_case(args.case), tolerances=args.tolerances)
    if args.backend:
        from parsph.core import backend
        try:
            backend.use(args.backend)
        except ImportError as exc:
            raise InputError(f"--backend {args.backend}: {exc}") from None
    return case.replace(**_overrides(args))


def _refused_before_mpi(ours, petsc_args):
    """The exit status of a command line or case file refused before MPI and PETSc start, or
    None. They read the same on every rank, so each rank refuses them alone (rank 0 saying
    why, as run_collectively would), without the second it takes to start MPI and PETSc;
    what only the ranks can decide is refused after they start."""
    rank = _launcher_rank()
    try:
        args = _parsed(rank, ours, petsc_args)
        if args.case and not (args.version or args.list):
            _case_of(args)
    except InputError as exc:
        if rank == 0:
            print(f"parsph: error: {exc}", file=sys.stderr, flush=True)
        else:
            # without MPI there is no barrier: a rank that left first would have the launcher
            # abort the job, rank 0 with it, before rank 0 has said why; rank 0's own exit
            # ends the others (their status is the same)
            import time
            time.sleep(_REFUSAL_WAIT)
        return exc.status
    return None


_REFUSAL_WAIT = 10.0    # s: how long another rank waits for rank 0 to exit on a refused input


def _main(comm, ours, petsc_args):
    import parsph
    from parsph.case import list_cases

    args = _parsed(comm.rank, ours, petsc_args)
    if args.version:
        if comm.rank == 0:
            print(f"parsph {parsph.__version__}")
        return 0
    if args.list:
        if comm.rank == 0:
            cases = list_cases()
            w = max((len(n) for n, _ in cases), default=4)
            for n, d in cases:
                print(f"{n:<{w}}  {d}")
        return 0
    case = _case_of(args)
    refuse_what_cannot_run(comm, case, args.steps)
    restart, ended = _restart_file(comm, case, args) if args.restart is not None else (None, None)
    if ended:
        if comm.rank == 0:
            print(f"nothing to run: the checkpoint {restart} is at step {ended[0]}, t = {ended[1]:.6g}, already the end "
                  f"of this run ({f'--steps {args.steps}' if args.steps is not None else f't_end = {case.time.t_end:g} s'}); "
                  "give a larger --steps or --t-end to continue it", flush=True)
        return 0
    _check_closure_options(case, petsc_args, comm.size)
    from parsph.io import rundir
    rundir.prepare(comm, case, restart=restart, overwrite=args.overwrite)
    from parsph.run import run_case
    run_case(case, comm, n_steps=args.steps, verbose=args.verbose, petsc_args=petsc_args, restart=restart)
    return 0


def _overrides(args):
    """{Case field: value} of the command line's overrides, each checked (InputError)."""
    for opt, val, lo in (("--steps", args.steps, 0), ("--output-every", args.output_every, 1),
                         ("--progress-every", args.progress_every, 1), ("--checkpoint-every", args.checkpoint_every, 1),
                         ("--checkpoint-keep", args.checkpoint_keep, 1)):
        if val is not None and val < lo:
            raise InputError(f"{opt} {val}: must be an integer >= {lo}")
    for opt, val in (("--t-end", args.t_end), ("--checkpoint-minutes", args.checkpoint_minutes)):
        if val is not None and not (math.isfinite(val) and val > 0):
            raise InputError(f"{opt} {val}: must be a finite number > 0")
    if args.out is not None and not args.out.strip():
        raise InputError("--out '': give a directory (leave --out out to use the case's, out/<name>)")
    changes = {}
    if args.out:
        changes["output.directory"] = args.out
    if args.t_end is not None:
        changes["time.t_end"] = args.t_end
    if args.output_every:
        changes["output.every"] = args.output_every
    if args.progress_every:
        changes["output.progress_every"] = args.progress_every
    for key in ("every", "minutes", "keep"):
        if getattr(args, f"checkpoint_{key}") is not None:
            changes[f"checkpoint.{key}"] = getattr(args, f"checkpoint_{key}")
    return changes


def _restart_file(comm, case, args):
    """The checkpoint --restart names (or the newest in --out), checked against the case
    before anything is written (collective)."""
    from parsph.io.checkpoint import check_checkpoint, list_checkpoints
    if args.restart == "latest":
        found = list_checkpoints(case.output.directory, case.name)
        if not found:
            raise InputError(f"--restart: no checkpoint of case \"{case.name}\" in "
                             f"{os.path.join(case.output.directory, 'checkpoints')}")
        restart = found[-1][1]
    else:
        restart = args.restart
        if os.path.isdir(restart):
            raise InputError(f"--restart {restart}: is a directory; give a checkpoint file (OUT/checkpoints/"
                             "<case>_<step>.h5), or --restart alone for the newest in --out")
        if not os.path.isfile(restart):
            raise InputError(f"--restart {restart}: no such checkpoint file")
    meta = check_checkpoint(restart, case, comm)
    if args.steps is not None and args.steps < int(meta["step"]):
        raise InputError(f"--steps {args.steps} with --restart {restart}: the checkpoint is at step {meta['step']}; "
                         "--steps counts from the start of the original run, so give a larger N (or leave it out "
                         "to run to t_end)")
    at_end = (int(meta["step"]) >= args.steps if args.steps is not None
              else float(meta["t"]) >= case.time.t_end * (1 - 1e-12))
    return restart, (int(meta["step"]), float(meta["t"])) if at_end else None


def _check_closure_options(case, petsc_args, ranks):
    """InputError for a closure option (the case's [closure] petsc or the command line's)
    that PETSc or parsph would reject, before any output; checked whatever the model (a
    typo in a case without a closure is a typo all the same)."""
    from parsph.models.c1 import c1_jacobian_mode
    from parsph.solvers.options import check_options
    from parsph.solvers.closure_options import PREFIX, closure_choices, closure_options, pc_type_problem
    # what the closure will read: its defaults, the case's, the command line winning
    options = closure_options(case.closure.petsc, case.dimension)
    closure_choices(case.closure.jacobian, case.closure.pc_matrix, options)
    problem = pc_type_problem(options, ranks)
    if problem:
        raise InputError(problem)
    c1_jacobian_mode(case)                             # checked with C0 too: a typo is an error anywhere
    given = set(case.closure.petsc) | {a.lstrip("-")[len(PREFIX):] for a in petsc_args
                                        if a.lstrip("-").startswith(PREFIX)}
    with options.inserted(include_own=True):          # only while they are checked
        problem = check_options(PREFIX, given)
    if problem:
        from petsc4py import PETSc
        PETSc.Options().delValue("options_left")       # the one message is ours
        where = [k for k in case.closure.petsc if problem.startswith(f"-{PREFIX}{k} ")]
        raise InputError(f"{problem}" + (f" (from [closure] petsc in {case.file})" if where else ""))
