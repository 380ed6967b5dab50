"""PETSc option dicts under a mandatory prefix (after DOLFINx/Firedrake).

Defaults are written into the options database only where the user (command line or
case file) has not set the option, so `-pressure_ksp_type gmres` always wins; then the
solver calls setFromOptions().
"""
from petsc4py import PETSc


def _text(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def apply_options(prefix, options, override=False):
    """Insert {name: value} as -<prefix><name> value; keep existing ones unless override."""
    if not prefix or not prefix.endswith("_"):
        raise ValueError(f"an options prefix must end in '_': {prefix!r}")
    db = PETSc.Options()
    for k, v in options.items():
        name = prefix + k
        if override or not db.hasName(name):
            db.setValue(name, None if v is None else _text(v))


def get_option(prefix, name, default, kind=str):
    """Read -<prefix><name> with a default (kind: str, int, float or bool)."""
    db = PETSc.Options()
    full = prefix + name
    if not db.hasName(full):
        return default
    getter = {str: db.getString, int: db.getInt, float: db.getReal, bool: db.getBool}[kind]
    return getter(full, default)
