"""Fail collectively: an exception on any rank ends the whole job with its message.

A rank that raises cannot tell the others, which may be waiting in a collective; so the
guard prints the message (with the rank) and calls MPI Abort, which ends every rank.
Errors that every rank reaches identically before any communication (bad input) are
returned as an exit status instead, printed once by rank 0.
"""
import sys
import traceback

from parsph.errors import InputError, ParsphError


def report(comm, message, all_ranks=False):
    """Print a message to stderr from rank 0 (or from every rank, prefixed)."""
    if all_ranks and comm.size > 1:
        message = f"[rank {comm.rank}] {message}"
    if all_ranks or comm.rank == 0:
        print(message, file=sys.stderr, flush=True)


def abort(comm, status, message, on_abort=()):
    """Print `message` from this rank, run the clean-up callbacks, then end every rank."""
    print(f"parsph: rank {comm.rank} of {comm.size}: {message}", file=sys.stderr, flush=True)
    for fn in on_abort:
        try:
            fn()
        except Exception:
            pass
    sys.stdout.flush()
    sys.stderr.flush()
    comm.Abort(status)


def run_collectively(comm, fn, on_abort=(), collective_input_errors=True):
    """Run fn(); return its exit status. Never returns after an unexpected exception.

    InputError (deterministic, identical on every rank, raised before any collective) is
    printed once and returned as its status when collective_input_errors is true. Any
    other exception on any rank aborts the whole job with that rank's message.
    """
    try:
        return fn() or 0
    except InputError as exc:
        if not collective_input_errors:
            abort(comm, exc.status, f"error: {exc}", on_abort)
        report(comm, f"parsph: error: {exc}")
        return exc.status
    except ParsphError as exc:
        if getattr(exc, "collective", False):
            report(comm, f"parsph: error: {exc}")
            return exc.status
        abort(comm, exc.status, f"error: {exc}", on_abort)
    except KeyboardInterrupt:
        abort(comm, 130, "interrupted", on_abort)
    except BaseException as exc:  # SystemExit included: a rank must not leave alone
        if isinstance(exc, SystemExit) and comm.size == 1:
            raise
        tb = traceback.format_exc()
        print(tb, file=sys.stderr, flush=True)
        abort(comm, 1, f"unhandled {type(exc).__name__}: {exc}", on_abort)
