"""PETSc calls that petsc4py does not wrap in every version parsph runs on (3.18 lacks
SNESSetLagPreconditioner), made through ctypes on the library petsc4py itself loaded.
Each returns False when the call cannot be made, so that the caller can do without it."""
import ctypes

import numpy as np
from petsc4py import PETSc


def _function(name):
    try:
        lib = ctypes.CDLL(PETSc.__file__)     # resolves through the PETSc library it links
    except OSError:
        return None
    return getattr(lib, name, None)


def snes_set_lag_preconditioner(snes, lag):
    """SNESSetLagPreconditioner(snes, lag): -1 never rebuilds the preconditioner (the
    options database refuses -1), 1 rebuilds it at every Jacobian (PETSc's default).
    Returns whether it was set."""
    method = getattr(snes, "setLagPreconditioner", None)
    if method is not None:
        method(lag)
        return True
    f = _function("SNESSetLagPreconditioner")
    if f is None:
        return False
    f.argtypes = [ctypes.c_void_p, ctypes.c_int64 if np.dtype(PETSc.IntType).itemsize == 8 else ctypes.c_int32]
    f.restype = ctypes.c_int
    return f(ctypes.c_void_p(snes.handle), int(lag)) == 0
