"""PETSc options per solver under a mandatory prefix (after DOLFINx/Firedrake).

A solver holds its options in a SolverOptions: its defaults, then the case's, then the
command line's (`-pressure_ksp_type gmres` always wins). They are put into PETSc's options
database only while the solver reads them (setFromOptions inside `inserted()`) and taken out
again, so nothing a solver sets stays in the global database behind the user's back and two
solvers with the same prefix cannot see each other's settings.
"""
import contextlib

from petsc4py import PETSc


def _text(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


class SolverOptions:
    """The options of one solver: {name (without the prefix): value as text}.

    prefix: e.g. "pressure_"; defaults: the solver's; given: the case's (they override the
    defaults); the command line (the options database under the prefix when this is made)
    overrides both. own: names parsph reads itself (never given to PETSc).
    """

    def __init__(self, prefix, defaults=None, given=None, own=()):
        if not prefix or not prefix.endswith("_"):
            raise ValueError(f"an options prefix must end in '_': {prefix!r}")
        self.prefix, self.own = prefix, frozenset(own)
        db = PETSc.Options()
        # getAll does not mark options as used: an unknown one on the command line is still
        # reported by -options_left
        self.command_line = {k[len(prefix):]: v for k, v in db.getAll().items() if k.startswith(prefix)}
        self.given = {k: (None if v is None else _text(v)) for k, v in (given or {}).items()}
        self.values = {k: (None if v is None else _text(v)) for k, v in (defaults or {}).items()}
        self.values.update(self.given)
        self.values.update(self.command_line)

    def __contains__(self, name):
        return name in self.values

    def get(self, name, default, kind=str):
        """The value of `name` as `kind` (str, int, float or bool), `default` if unset."""
        if name in self.command_line:          # marks it used, for -options_left
            PETSc.Options().getString(self.prefix + name, None)
        if name not in self.values:
            return default
        v = self.values[name]
        if kind is bool:
            return v is None or str(v).lower() in ("1", "true", "yes", "on")
        return kind(v) if v is not None else default

    def full(self):
        """{-less full name: value} of every option, parsph's own included (for run.json)."""
        return {self.prefix + k: v for k, v in self.values.items()}

    @contextlib.contextmanager
    def inserted(self, include_own=False):
        """The options in PETSc's database for the duration (what was there before, the
        command line, is left as it was; what this adds is removed afterwards)."""
        db = PETSc.Options()
        added = []
        try:
            for k, v in self.values.items():
                if (k in self.own and not include_own) or k in self.command_line:
                    continue
                db.setValue(self.prefix + k, v)
                added.append(self.prefix + k)
            yield self
        finally:
            for name in added:
                db.delValue(name)


def get_option(prefix, name, default, kind=str):
    """Read -<prefix><name> with a default (kind: str, int, float or bool)."""
    db = PETSc.Options()
    full = prefix + name
    if not db.hasName(full):
        return default
    getter = {str: db.getString, int: db.getInt, float: db.getReal, bool: db.getBool}[kind]
    return getter(full, default)


# options whose values PETSc parses as numbers, by the end of their name (ksp_rtol,
# snes_max_it, pc_hypre_boomeramg_strong_threshold, ...): checked before any solver exists
_INT_SUFFIXES = ("_max_it", "_max_funcs", "_restart", "_max_levels", "_agg_nl", "_max_iter", "_lag_jacobian",
                 "_lag_preconditioner", "_setup_every", "_grid_sweeps_all")
_REAL_SUFFIXES = ("_rtol", "_atol", "_stol", "_divtol", "_strong_threshold", "_tol", "_damping", "_trunc_factor")
_TYPES = {"ksp_type": "KSP", "pc_type": "PC", "snes_type": "SNES", "snes_linesearch_type": None}


def check_options(prefix, given=None):
    """A message (str) naming the first option under `prefix` in the options database that
    PETSc would reject, or None: an unknown solver type, a value that is not a number where
    one is read, a negative iteration count, an option given without its value. Then a
    throw-away SNES reads the options (setFromOptions, PETSc's own errors silenced) to catch
    what these rules do not know; local, no communication (every rank has the same
    database). `-<prefix>jacobian` and the other parsph settings are checked by the solver.
    given: the option names (without the prefix) the user set, listed in the message."""
    db = PETSc.Options()
    own = {k[len(prefix):]: v for k, v in db.getAll().items() if k.startswith(prefix)}
    for name, value in own.items():
        opt = f"-{prefix}{name}"
        numeric = name.endswith(_INT_SUFFIXES) or name.endswith(_REAL_SUFFIXES)
        if name in _TYPES or numeric:
            if value is None or value == "":
                return f"{opt} is given without its value"
        if name in _TYPES and _TYPES[name] is not None:
            known = {v for k, v in vars(getattr(PETSc, _TYPES[name]).Type).items() if not k.startswith("_")}
            if value not in known:
                return (f"{opt} {value}: not a {_TYPES[name]} type PETSc knows; e.g. "
                        f"{', '.join(sorted(known)[:12])}, ...")
        if numeric:
            try:
                x = float(value)
            except ValueError:
                return f"{opt} {value}: not a number"
            if name.endswith(_INT_SUFFIXES) and (x != int(x) or x < 0):
                return f"{opt} {value}: must be a non-negative integer"
            # PETSc takes a negative tolerance as "its default" (PETSC_DEFAULT is -2) and says nothing
            if name.endswith(_REAL_SUFFIXES) and not (0.0 <= x < float("inf")):
                return f"{opt} {value}: must be a finite number >= 0 (PETSc would use its default instead)"
    snes = PETSc.SNES().create(comm=PETSc.COMM_SELF)
    try:
        snes.setOptionsPrefix(prefix)
        snes.getKSP().setType("gmres")
        PETSc.Sys.pushErrorHandler("ignore")
        try:
            snes.setFromOptions()
        except PETSc.Error as exc:
            shown = {k: v for k, v in own.items() if given is None or k in given}
            return (f"PETSc rejected the options under -{prefix} ({_ERR.get(exc.ierr, f'PETSc error {exc.ierr}')}); "
                    "the options set: " + (", ".join(f"-{prefix}{k} {v if v is not None else ''}".strip()
                                                      for k, v in shown.items()) or "none but parsph's defaults"))
        finally:
            PETSc.Sys.popErrorHandler()
    finally:
        snes.destroy()
    return None


_ERR = {56: "no support for this operation", 62: "a value that does not parse", 63: "a value out of range",
        75: "a wrong argument type", 83: "a value it does not accept (not one of its choices)", 86: "an unknown type"}
