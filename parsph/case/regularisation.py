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
    ("physics", "hyperviscosity"): 0.001,   # B of nu4 = B H^3 |v|max: the particle-scale noise's sink (dissipative)
}
# [[fluid]] keys of the standard regularisation, per block: the start off the lattice, so that a
# straining flow has no homogeneously strained lattice to collapse (docs/theory.md)
STANDARD_FLUID = {"disorder": 0.05}     # dx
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


def resolve(sect, raw, has_walls, blocks=()):
    """Fill `sect` (the checked sections, defaults and a --tolerances preset in) and the fluid
    `blocks` (their checked dicts, in the file's order) with the formulation's values for the
    keys the file `raw` (as written, without the preset) leaves unset; returns (the resolved
    name, "standard" or "none"; the "section.key" names filled)."""
    choice = sect["model"]["regularisation"]
    if choice == "auto":
        choice = "none" if why_not_standard(sect, has_walls) else "standard"
    filled = []
    if choice == "none":
        return choice, filled
    for (section, key), value in STANDARD.items():
        if (section, key) == ("physics", "hyperviscosity") and has_walls:
            continue        # not measured to help with walls (an explicit standard in a walled scene runs without it)
        if not (isinstance(raw.get(section), dict) and key in raw[section]):
            sect[section][key] = value
            filled.append(f"{section}.{key}")
    given = raw.get("fluid") if isinstance(raw.get("fluid"), list) else []
    for key, value in STANDARD_FLUID.items():
        for i, block in enumerate(blocks):
            if not (i < len(given) and isinstance(given[i], dict) and key in given[i]):
                block[key] = value
                if f"fluid.{key}" not in filled:
                    filled.append(f"fluid.{key}")
    return choice, filled

