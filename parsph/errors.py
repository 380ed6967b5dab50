"""Exceptions that parsph reports to the user as one message (no traceback)."""


class ParsphError(Exception):
    """An error with a message meant for the user; exit status `status`."""

    status = 1


class InputError(ParsphError):
    """Bad input (case file, command line): exit status 2, nothing written."""

    status = 2


class CaseError(InputError):
    """A case file is invalid. The message names the file, the key and what is allowed."""

    def __init__(self, file, key, problem):
        self.file, self.key, self.problem = str(file), key, problem
        where = f"{self.file}: " if file is not None else ""
        keypart = f"[{key}] " if key else ""
        super().__init__(f"{where}{keypart}{problem}")


class RunError(ParsphError):
    """Raised on every rank at once, after a collective decision (a blow-up, a signal): the
    message is printed once and every rank exits with `status`, without MPI Abort."""

    collective = True


class BlowUp(RunError):
    """The run became unphysical or unsolvable (docs/errors.md, "Blow-up diagnosis")."""

    status = 4


class Interrupted(RunError):
    """SIGTERM or SIGINT: the run stopped after a step and wrote a checkpoint."""

    def __init__(self, message, signum):
        super().__init__(message)
        self.status = 128 + int(signum)


class StackError(ParsphError):
    """The numerical stack (petsc4py, mpi4py, h5py...) is missing or broken."""

    status = 3


class OutputError(RunError):
    """An output, index, diagnostics or checkpoint write cannot be done (the disk is full or
    not writable): decided on every rank at once, nothing half-written left; exit status 5."""

    status = 5
