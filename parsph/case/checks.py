"""The case file's cross-key checks: what each feature needs of the others (the physics and
the closure that can run it, the regularisations' integrator and closure, the keys of a
feature that is off, the declared exact solution, the case's name and initial fields). Each
raises CaseError naming the file and the key; pure, no communication."""
import math
import re

from parsph.errors import CaseError


def check_physics(file, dim, sect, blocks, walls, meshes):
    """Free surface, gravity, walls and the closure that can run them."""
    phys, fs, model = sect["physics"], sect["free_surface"], sect["model"]
    has_walls = bool(walls or meshes)
    if fs["threshold"] is not None and not fs["threshold"] < dim:
        raise CaseError(file, "free_surface.threshold", f"= {fs['threshold']:g} must be below the bulk value "
                        f"div r = {dim} of a {dim}D lattice")
    for i, b in enumerate(blocks):
        if b["pressure"] == "hydrostatic" and phys["gravity"] is None:
            raise CaseError(file, f"fluid#{i + 1}.pressure", "= \"hydrostatic\" needs [physics] gravity")
    if (has_walls or fs["detect"] or phys["gravity"] is not None) and model["closure"] == "none":
        raise CaseError(file, "model.closure", "walls, gravity and free-surface detection need the C0 model")
    if model["closure"] == "C1" and (has_walls or fs["detect"]):
        key = "free_surface.detect" if fs["detect"] else ("wall" if walls else "wall_mesh")
        raise CaseError(file, key, "is not available with model.closure = \"C1\": at a boundary lambda reaches its cap and "
                        "the closure's Newton stalls (elliptic drop: a factor 0.46 per iteration, stuck at 1e-8); "
                        "C1 runs periodic scenes; use closure = \"C0\" (docs/theory.md, \"C1 extension\")")
    periodic = sect["domain"]["periodic"] or (False,) * dim
    if model["closure"] == "C1" and not all(periodic):
        axis = list(periodic).index(False)
        raise CaseError(file, "domain.periodic", f"= {list(periodic)}: model.closure = \"C1\" runs periodic scenes "
                        f"only, and axis {axis} is open (the fluid's edge is a boundary for C1's shape functions: "
                        "lambda reaches its cap there and the closure's Newton stalls); make every axis periodic or use "
                        "closure = \"C0\" (docs/c1.md)")
    if model["c1_density"] is not None and model["closure"] != "C1":
        raise CaseError(file, "model.c1_density", f"= \"{model['c1_density']}\" needs model.closure = \"C1\"")


def check_exact(file, dim, sect):
    """What the declared exact solution needs of the case."""
    ex, phys, dom = sect["exact"], sect["physics"], sect["domain"]
    sol = ex["solution"]
    if sol in ("taylor_green", "gresho") and dim != 2:
        raise CaseError(file, "exact.solution", f"= \"{sol}\" is a 2D solution; the case has dimension = {dim}")
    channel = [k for k in ("channel_lower", "channel_upper") if ex[k] is not None]
    if sol != "poiseuille":
        if channel:
            raise CaseError(file, f"exact.{channel[0]}", "is used only with exact.solution = \"poiseuille\"")
        return
    if len(channel) < 2:
        raise CaseError(file, "exact.channel_lower" if "channel_lower" not in channel else "exact.channel_upper",
                        "is missing: exact.solution = \"poiseuille\" needs the y of both walls' faces")
    if not ex["channel_lower"] < ex["channel_upper"]:
        raise CaseError(file, "exact.channel_upper", f"= {ex['channel_upper']:g} m must be above channel_lower "
                        f"({ex['channel_lower']:g} m)")
    g = phys["gravity"]
    periodic = dom["periodic"] or (False,) * dim
    if not (phys["viscosity"] > 0 and g is not None and g[0] != 0 and all(v == 0 for v in g[1:]) and periodic[0]):
        raise CaseError(file, "exact.solution", "= \"poiseuille\" is the flow of a body force along a periodic x "
                        "axis ([physics] gravity = [F, 0...], F != 0, [domain] periodic along x) with [physics] "
                        "viscosity > 0")


def check_switched_off(file, sect, raw, has_walls=True):
    """A key the file sets for a feature it leaves off is refused, whatever its value (its
    default may be the value given): the user meant the feature on, or the key is a leftover."""
    def given(section, key):
        return isinstance(raw.get(section), dict) and key in raw[section]
    model = sect["model"]["closure"]
    for section, keys, on, why in (
            ("output", ("fields",), model == "C0" or "pbar" not in (sect["output"]["fields"] or ()),
             f"naming \"pbar\", the C0 model's smoothed pressure, but model.closure = \"{model}\" has none"),
            ("walls", ("model", "slip"), has_walls, "of walls the case does not have: add [[wall]] or [[wall_mesh]] "
             "blocks (or remove the key)"),
            ("shifting", ("tensile", "exponent", "energy"), sect["shifting"]["coefficient"] > 0,
             "of a shift that is off: set shifting.coefficient > 0 too (or remove the key)"),
            ("transport", ("stress",), sect["transport"]["background"] > 0,
             "of a transport velocity that is off: set transport.background > 0 too (or remove the key)"),
            ("closure", ("filter", "damping", "targets", "background_pressure", "jacobian", "pc_matrix"),
             model != "none", "but model.closure = \"none\" has no closure (free flight)")):
        for key in keys:
            if given(section, key) and not on:
                raise CaseError(file, f"{section}.{key}", f"= {raw[section][key]!r} sets a key {why}")


def check_regularisation(file, sect):
    """What each term needs of the integrator, the closure, the scene and the other terms
    (each term class refuses its own: parsph.terms, check_case); the time step against t_end."""
    from parsph.terms.damping import ClosureDamping
    from parsph.terms.hyperviscosity import Hyperviscosity
    from parsph.terms.shifting import Shifting
    from parsph.terms.transport import TransportVelocity
    for term in (Shifting, ClosureDamping, TransportVelocity, Hyperviscosity):
        term.check_case(file, sect)
    tim = sect["time"]
    if tim["dt"] is not None and tim["t_end"] < tim["dt"]:
        raise CaseError(file, "time.t_end", f"= {tim['t_end']:g} is shorter than one time step dt = {tim['dt']:g}")


def check_walls_model(file, sect, has_walls=False):
    """The boundary model against the scene: extrapolated walls need a free surface (their
    rows carry no pressure level of their own; a closed box would lose its gauge)."""
    if has_walls and sect["walls"]["model"] == "extrapolated" and not sect["free_surface"]["detect"]:
        raise CaseError(file, "walls.model", "= \"extrapolated\" needs [free_surface] detect = true: the walls' "
                        "pressures are extrapolated from the fluid, and only a free surface (p = 0) fixes the "
                        "pressure level then; in a closed box use the \"volume\" model")


def check_name_and_fluid(file, case_t, sect, blocks):
    """The case's name (a plain file name; the file's stem by default), and initial fields the
    sound speed can carry; returns the name."""
    name = case_t["name"] or file.stem
    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,127}", name) or ".." in name:
        # the file's own stem too: "...toml" names the case ".." and out/.. otherwise
        rule = ("a case name is a plain file name (letters, digits, _, - and ., no / or .., at most 128 "
                "characters); the output goes to --out or out/<name>")
        if case_t["name"] is not None:
            raise CaseError(file, "case.name", f"= {name!r}: {rule}")
        raise CaseError(file, None, f"names the case {name!r} (its file name without .toml), and {rule}: "
                        "rename the file or set [case] name")
    c, rho0 = sect["physics"]["c"], sect["physics"]["rho0"]
    for i, b in enumerate(blocks):
        _check_sampled(file, i, b, sect, c, rho0)
        if not isinstance(b["velocity"], str) and not any(isinstance(e, str) for e in b["velocity"]) \
                and math.hypot(*b["velocity"]) >= c:
            raise CaseError(file, f"fluid#{i + 1}.velocity", f"= {list(b['velocity'])}: a speed of "
                            f"{math.hypot(*b['velocity']):g} m/s is not below physics.c = {c:g} m/s: the model holds "
                            "volumes with c as its sound speed and needs flows well below it (c at least 3 times the "
                            "speed, docs/stability.md)")
        if isinstance(b["pressure"], float) and abs(b["pressure"]) > 1e4 * rho0 * c * c:
            raise CaseError(file, f"fluid#{i + 1}.pressure", f"= {b['pressure']:g} Pa is above 1e4 rho0 c^2 = "
                            f"{1e4 * rho0 * c * c:g} Pa in size: no flow of this c has it (the initial pressure is the "
                            "closure's warm start; 300 rho0 c^2 is recovered from, docs/stability.md)")
    hydro = [(i, b) for i, b in enumerate(blocks) if b["pressure"] == "hydrostatic"]
    if hydro and sect["physics"]["gravity"] is not None:
        from parsph.fields import hydrostatic_surface
        _, top = hydrostatic_surface([(b["lower"], b["upper"]) for _, b in hydro], sect["physics"]["gravity"])
        if not rho0 * top <= 1e4 * rho0 * c * c:       # the limit a number is held to (inf, nan included)
            raise CaseError(file, f"fluid#{hydro[0][0] + 1}.pressure", f"= \"hydrostatic\" reaches {rho0 * top:g} Pa "
                            f"under [physics] gravity = {list(sect['physics']['gravity'])}, above 1e4 rho0 c^2 = "
                            f"{1e4 * rho0 * c * c:g} Pa: no flow of this c holds that column (c must be well above "
                            "sqrt(2 |g| H), docs/writing-a-case.md)")
    return name


def _check_sampled(file, i, b, sect, c, rho0, n=17):
    """A block's expression fields sampled on n points per axis of it: finite, the speed
    below c, the pressure within 1e4 rho0 c^2 (what the constant fields are held to)."""
    import numpy as np
    from parsph.case.schema import PRESSURE_FIELDS as PRESSURE
    from parsph.fields import pressure_field, values_of, velocity_field
    vel, prs = b["velocity"], b["pressure"]
    vexpr = isinstance(vel, tuple) and any(isinstance(e, str) for e in vel)
    pexpr = isinstance(prs, str) and prs not in PRESSURE
    if not (vexpr or pexpr):
        return
    axes = [np.linspace(lo, hi, n) for lo, hi in zip(b["lower"], b["upper"])]
    x = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    values = values_of(sect["constants"], rho0, sect["physics"]["viscosity"], x)
    where = f"fluid#{i + 1}"
    if vexpr:
        v = velocity_field(vel, x, values)
        bad = ~np.isfinite(v).all(axis=1)
        if bad.any():
            raise CaseError(file, f"{where}.velocity", f"is not finite at x = {x[bad][0].tolist()}")
        speed = np.linalg.norm(v, axis=1)
        if speed.max() >= c:
            raise CaseError(file, f"{where}.velocity", f"reaches a speed of {speed.max():g} m/s at x = "
                            f"{x[speed.argmax()].tolist()}, not below physics.c = {c:g} m/s: the model holds volumes "
                            "with c as its sound speed and needs flows well below it (c at least 3 times the speed, "
                            "docs/stability.md)")
    if pexpr:
        p = pressure_field(prs, x, rho0, values)
        bad = ~np.isfinite(p)
        if bad.any():
            raise CaseError(file, f"{where}.pressure", f"is not finite at x = {x[bad][0].tolist()}")
        if np.abs(p).max() > 1e4 * rho0 * c * c:
            raise CaseError(file, f"{where}.pressure", f"reaches {np.abs(p).max():g} Pa in size, above 1e4 rho0 c^2 = "
                            f"{1e4 * rho0 * c * c:g} Pa: no flow of this c has it")


# the names an expression of a case may use besides [constants] (parsph.fields.expression_values)
COORDINATES = ("x", "y", "z")
PHYSICS_NAMES = ("rho0", "nu")


def check_names(file, sname, table):
    """The [constants] table checked: {name: float}; a name is an identifier that is none of
    the expressions' own names (coordinates, t, rho0, nu, pi, e, functions)."""
    from parsph.expressions import CONSTANTS, FUNCTIONS
    reserved = set(COORDINATES) | set(PHYSICS_NAMES) | {"t"} | set(CONSTANTS) | set(FUNCTIONS)
    out = {}
    for name, value in table.items():
        where = f"{sname}.{name}"
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,63}", name):
            raise CaseError(file, where, "is not a name: letters, digits and _, not starting with a digit")
        if name in reserved:
            raise CaseError(file, where, f"is a name expressions already have (allowed: any name but "
                            f"{', '.join(sorted(reserved))})")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise CaseError(file, where, f"= {value!r}; allowed: a finite number")
        out[name] = float(value)
    return out


def check_expressions(file, dim, sect, blocks):
    """Every expression of the initial fields and the exact solution compiled against the
    names it may use; the first that does not compile stops the case with its key and reason."""
    from parsph.expressions import ExpressionError, compile_expression
    from parsph.case.schema import PRESSURE_FIELDS as PRESSURE, VELOCITY_FIELDS as VELOCITY
    names = set(COORDINATES[:dim]) | set(PHYSICS_NAMES) | set(sect["constants"])

    def compile_one(where, text, allowed, named=()):
        try:
            compile_expression(text, allowed)
        except ExpressionError as exc:
            known = f"neither a named field ({', '.join(named)}) nor " if named else "not "
            raise CaseError(file, where, f"= {text!r} is {known}an expression: {exc}") from None

    for i, b in enumerate(blocks):
        for key, value in (("velocity", b["velocity"]), ("pressure", b["pressure"])):
            where = f"fluid#{i + 1}.{key}"
            if isinstance(value, str) and value not in (VELOCITY if key == "velocity" else PRESSURE):
                compile_one(where, value, names, tuple(PRESSURE))
            elif isinstance(value, tuple):
                for a, e in enumerate(value):
                    if isinstance(e, str):
                        compile_one(f"{where}[{a}]", e, names)
    ex = sect["exact"]
    if ex["velocity"] is None and ex["pressure"] is not None:
        raise CaseError(file, "exact.pressure", "needs exact.velocity (the pressure alone is not a solution)")
    if ex["velocity"] is not None and ex["solution"] is not None:
        raise CaseError(file, "exact.velocity", f"and exact.solution = \"{ex['solution']}\" both declare the "
                        "solution: give one")
    for a, e in enumerate(ex["velocity"] or ()):
        if isinstance(e, str):
            compile_one(f"exact.velocity[{a}]", e, names | {"t"})
    if isinstance(ex["pressure"], str):
        compile_one("exact.pressure", ex["pressure"], names | {"t"})


def check_wall_motion(file, dim, sect, walls, samples=2001):
    """[[wall]] motion = "prescribed": its keys where they belong, its expressions compiled
    against t and [constants], and sampled over [0, t_end] (with the derivatives the walls'
    velocity and acceleration are): finite, the block's corners inside the domain, below c."""
    import numpy as np
    from parsph.expressions import ExpressionError, compile_expression
    from parsph.wall_motion import RigidMotion
    keys = ("displacement", "rotation", "centre", "axis")
    names = {"t"} | set(PHYSICS_NAMES) | set(sect["constants"])
    env = dict(sect["constants"], rho0=sect["physics"]["rho0"], nu=sect["physics"]["viscosity"])
    dom, c, t_end = sect["domain"], sect["physics"]["c"], sect["time"]["t_end"]
    for i, b in enumerate(walls):
        where = f"wall#{i + 1}"
        if b["motion"] != "prescribed":
            for k in keys:
                if b[k] is not None:
                    raise CaseError(file, f"{where}.{k}", f"is used only with motion = \"prescribed\" (the block has "
                                    f"motion = \"{b['motion']}\")")
            continue
        if b["velocity"] is not None:
            raise CaseError(file, f"{where}.velocity", "is set, but with motion = \"prescribed\" the velocity is the "
                            "derivative of displacement and rotation: remove it")
        if b["displacement"] is None and b["rotation"] is None:
            raise CaseError(file, f"{where}.motion", "= \"prescribed\" needs displacement or rotation (expressions "
                            "of t)")
        if b["rotation"] is not None and b["centre"] is None:
            raise CaseError(file, f"{where}.centre", "is missing: a rotation needs its centre")
        if b["axis"] is not None and (dim == 2 or not np.any(b["axis"])):
            raise CaseError(file, f"{where}.axis", "is for 3D rotations only" if dim == 2 else "must not be zero")

        def compiled(key, e):
            if not isinstance(e, str):
                return e
            try:
                return compile_expression(e, names)
            except ExpressionError as exc:
                raise CaseError(file, f"{where}.{key}", f"= {e!r} is not an expression of t: {exc}") from None
        disp = None if b["displacement"] is None else tuple(compiled(f"displacement[{a}]", e)
                                                             for a, e in enumerate(b["displacement"]))
        rot = None if b["rotation"] is None else compiled("rotation", b["rotation"])
        m = RigidMotion(dim, disp, rot, b["centre"], b["axis"], env)
        corners = np.array(np.meshgrid(*zip(b["lower"], b["upper"]), indexing="ij")).reshape(dim, -1).T
        for t in np.linspace(0.0, t_end, samples):
            try:
                x = m.place(corners, t)
                v, a = m.velocity(x, t), m.acceleration(x, t)
            except ExpressionError as exc:
                raise CaseError(file, f"{where}.motion", f"cannot be evaluated at t = {t:g} s: {exc}") from None
            if not (np.isfinite(x).all() and np.isfinite(v).all() and np.isfinite(a).all()):
                raise CaseError(file, f"{where}.motion", f"is not finite at t = {t:g} s (the displacement, the "
                                "rotation or their first two derivatives)")
            out = (x < np.asarray(dom["lower"]) - 1e-12) | (x > np.asarray(dom["upper"]) + 1e-12)
            per = np.asarray(dom["periodic"] or (False,) * dim)
            if (out & ~per).any():
                raise CaseError(file, f"{where}.motion", f"carries the block's corner to {x[(out & ~per).any(1)][0].tolist()}"
                                f" at t = {t:g} s, outside the domain [{list(dom['lower'])}, {list(dom['upper'])}]: "
                                "enlarge the domain")
            speed = float(np.sqrt((v ** 2).sum(1)).max())
            if speed >= c:
                raise CaseError(file, f"{where}.motion", f"moves the block's corner at {speed:g} m/s at t = {t:g} s, "
                                f"not below physics.c = {c:g} m/s")
