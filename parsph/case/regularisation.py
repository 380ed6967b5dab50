"""The default formulation (docs/theory.md, "The standard regularisation"): which numerical
terms a case gets when it sets none of their keys. `[model] regularisation` chooses it:
standard (the terms below), none (the plain Lagrangian model: what the identity and energy
tests need) or auto (the default: standard where its terms are derived and measured, none
elsewhere). A key the file sets wins over the formulation's value, and the formulation's
value over a --tolerances preset's (parsph.case.tolerances)."""
# (section, key): value of the standard regularisation, every one dimensionless in the
# model's own scales (docs/theory.md, "Scale-free parameters")
STANDARD = {
    ("shifting", "coefficient"): 2.0,   # A of dr = -A H |v|max dt grad C, delta+-SPH's strength, energy-neutral
    ("closure", "damping"): 0.2,        # tau = 0.2 h / c on the closure's fast band (dissipative)
    ("kernel", "support"): 3.5,         # dx: the shifted inviscid sheet disorders at 3 dx (docs/theory.md)
    ("time", "cfl"): 1.5,               # the acoustic bound above the damping's, which then decides the step
}
CHOICES = ("auto", "standard", "none")


def why_not_standard(sect, has_walls):
    """The reason `auto` resolves to none for this scene, or None when it resolves to standard:
    the standard terms are derived for a fluid without boundaries (the shift has no
    free-surface or wall treatment) and run with C0 and the leapfrog."""
    if has_walls:
        return "the scene has walls (their boundary models carry their own regularisation)"
    if sect["free_surface"]["detect"]:
        return "the scene has a free surface (the shift has no surface treatment)"
    if sect["model"]["closure"] != "C0":
        return f"model.closure = \"{sect['model']['closure']}\" (the standard terms are C0's)"
    if sect["time"]["integrator"] != "leapfrog":
        return f"time.integrator = \"{sect['time']['integrator']}\" (the shift and the damping act in the leapfrog)"
    if sect["transport"]["background"] > 0:
        return "the case uses the transport velocity (another regularisation)"
    return None


def resolve(sect, raw, has_walls):
    """Fill `sect` (the checked sections, defaults and a --tolerances preset in) with the
    formulation's values for the keys the file `raw` (as written, without the preset) leaves
    unset; returns (the resolved name, "standard" or "none"; the "section.key" names filled)."""
    choice = sect["model"]["regularisation"]
    if choice == "auto":
        choice = "none" if why_not_standard(sect, has_walls) else "standard"
    filled = []
    if choice == "none":
        return choice, filled
    for (section, key), value in STANDARD.items():
        if not (isinstance(raw.get(section), dict) and key in raw[section]):
            sect[section][key] = value
            filled.append(f"{section}.{key}")
    return choice, filled

