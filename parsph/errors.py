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


class StackError(ParsphError):
    """The numerical stack (petsc4py, mpi4py, h5py...) is missing or broken."""

    status = 3
