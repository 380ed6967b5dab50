"""Tolerance presets: `--tolerances loose|medium|tight` sets the time step (CFL number) and the
closure's solver tolerances together, and nothing else.

A preset trades cost for time-step and solver error only. What the error of a run comes from,
its spacing, kernel support, c, viscosity and regularisation, is the case's and no preset
touches it (docs/accuracy-tradeoffs.md, "Tolerance presets": the measured differences between
the presets are small and mixed, `tight` is not more accurate than `loose` on every case).
A preset fills only keys the case file does not set, and PETSc options the case and the
command line do not set (precedence: command line > case file > preset > schema default).
"""
PRESETS = {
    # CFL 0.75 and a closure solved to 1e-8 (RMS volume error) with inexact linear solves
    # and the AMG set-up kept for 30 solves; not CFL 1, which cost accuracy on the dam break
    # and Taylor-Green's pressure (docs/accuracy-tradeoffs.md, "Tolerance presets")
    "loose": {("time", "cfl"): 0.75,
             ("closure", "petsc"): {"volume_tol": 1e-8, "ksp_rtol": 1e-4, "pc_setup_every": 30}},
    # CFL 0.5 and the default closure (volume_tol 1e-10, ksp_rtol 1e-8, AMG set-up every 10)
    "medium": {("time", "cfl"): 0.5},
    # the schema's CFL 0.25, the closure to 1e-12 (the absolute test alone: no relative stop)
    # with tight linear solves, AMG every solve
    "tight": {("time", "cfl"): 0.25,
              ("closure", "petsc"): {"volume_tol": 1e-12, "volume_rtol": 0.0, "ksp_rtol": 1e-10, "pc_setup_every": 1}},
}


def apply_preset(raw, name):
    """(raw with the preset's values where raw has none, ["section.key = value", ...] set).

    raw: the parsed case-file document (not modified). name: a preset or None."""
    if name is None:
        return raw, []
    if name not in PRESETS:
        from parsph.errors import InputError
        raise InputError(f"--tolerances {name}: allowed: {', '.join(PRESETS)}")
    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in raw.items()}
    applied = []
    for (sec, key), value in PRESETS[name].items():
        table = raw.setdefault(sec, {})
        if not isinstance(table, dict):
            continue       # the validator reports the malformed section
        if isinstance(value, dict):
            given = dict(table.get(key) or {})
            for k, v in value.items():
                if k not in given:
                    given[k] = v
                    applied.append(f"{sec}.{key}.{k} = {v}")
            table[key] = given
        elif key not in table:
            table[key] = value
            applied.append(f"{sec}.{key} = {value}")
    return raw, applied
