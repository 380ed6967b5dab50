"""Parse and validate a case file into a resolved, immutable `Case`.

Validation is pure and deterministic, so every rank reaches the same verdict without
communicating; the CLI prints the message once (rank 0) and every rank exits with status 2.
"""
import math
import re
import os
import pathlib
import tomllib

import numpy as np

from parsph.case import checks, regularisation
from parsph.case.case import SECTIONS, Case, FluidBlock, Probe, WallBlock, check_periodic
from parsph.case.tolerances import apply_preset
from parsph.case.schema import REMOVED, SCHEMA, REQUIRED, Key
from parsph.errors import CaseError

CASES_DIR = pathlib.Path(__file__).resolve().parents[2] / "cases"


def list_cases():
    """[(name, description)] of the cases shipped in cases/."""
    out = []
    for p in sorted(CASES_DIR.glob("*.toml")):
        try:
            out.append((p.stem, load_case(p).description))
        except CaseError as exc:
            out.append((p.stem, f"(invalid: {exc})"))
    return out


def _not_a_file(p):
    """Why a path that is not a regular file cannot be a case file."""
    import stat
    if not os.path.lexists(p):
        return "no such case file"
    try:
        mode = os.stat(p).st_mode
    except OSError as exc:       # a loop of symbolic links, or a link to nothing
        return f"is a symbolic link that leads nowhere ({exc.strerror}): give the case file itself"
    what = ("a named pipe (FIFO)" if stat.S_ISFIFO(mode) else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
            else "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
    return f"is {what}, not a case file: give a .toml file"


def find_case(name_or_path):
    """Path of a case given by name (in cases/) or by path; CaseError if there is none."""
    p = pathlib.Path(name_or_path)
    if p.suffix == ".toml" or os.sep in str(name_or_path):
        if p.is_dir():
            raise CaseError(p, None, "is a directory, not a case file: give a .toml file (or a name from --list)")
        if not p.is_file():
            raise CaseError(p, None, _not_a_file(p))
        return p
    q = CASES_DIR / f"{name_or_path}.toml"
    if q.is_file():
        return q
    if p.is_file():
        return p
    names = ", ".join(n for n, _ in list_cases()) or "(none)"
    raise CaseError(None, None, f"unknown case '{name_or_path}': not a file, and cases/ has: {names}")


def _typename(v):
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "a list", dict: "a table"}.get(type(v), type(v).__name__)


def _check_value(file, where, k: Key, v, dim):
    """Type- and range-check one value; return it normalised (tuples for vectors)."""
    def bad(msg):
        raise CaseError(file, where, msg)

    def is_num(x):
        return isinstance(x, (int, float)) and not isinstance(x, bool)

    def bounded(x):
        if not math.isfinite(x):
            bad(f"= {x}: must be finite; allowed: {k.allowed()}")
        for op, lim, ok in (("> ", k.gt, lambda: x > k.gt), (">= ", k.ge, lambda: x >= k.ge),
                            ("< ", k.lt, lambda: x < k.lt), ("<= ", k.le, lambda: x <= k.le)):
            if lim is not None and not ok():
                unit = f" {k.unit}" if k.unit else ""
                bad(f"= {x:g}{unit} is out of range; allowed: {k.allowed()}{unit}")
        return x

    def vector(x, elem_ok, elem_name):
        if not isinstance(x, list):
            bad(f"is {_typename(x)}; allowed: a list of {elem_name}, one per axis")
        wrong = [i for i, e in enumerate(x) if not elem_ok(e)]
        if wrong:
            bad(f"component {wrong[0]} is {_typename(x[wrong[0]])} ({x[wrong[0]]!r}); allowed: a list of {elem_name}, "
                "one per axis")
        if len(x) != dim:
            bad(f"has {len(x)} components; the case has dimension = {dim}")
        return tuple(x)

    if k.kind == "float":
        if not is_num(v):
            bad(f"is {_typename(v)} ({v!r}); allowed: {k.allowed()}")
        return bounded(float(v))
    if k.kind == "int":
        if not isinstance(v, int) or isinstance(v, bool):
            bad(f"is {_typename(v)} ({v!r}); allowed: {k.allowed() if not k.choices else 'one of ' + ', '.join(k.choices)}")
        if k.choices and str(v) not in k.choices:
            bad(f"= {v} is not allowed; allowed: one of {', '.join(k.choices)}")
        bounded(float(v))
        return v
    if k.kind == "bool":
        if not isinstance(v, bool):
            bad(f"is {_typename(v)} ({v!r}); allowed: true or false")
        return v
    if k.kind == "str":
        if not isinstance(v, str):
            bad(f"is {_typename(v)} ({v!r}); allowed: a string")
        return v
    if k.kind == "choice":
        if not isinstance(v, str) or v not in k.choices:
            bad(f"= {v!r} is not allowed; allowed: {k.allowed()}")
        return v
    if k.kind == "choices":
        if not isinstance(v, list) or not all(isinstance(e, str) for e in v):
            bad(f"is {_typename(v)} ({v!r}); allowed: {k.allowed()}")
        wrong = [e for e in v if e not in k.choices]
        if wrong:
            bad(f"names {wrong[0]!r}; allowed: {k.allowed()}")
        if len(set(v)) != len(v):
            bad(f"= {v!r} names a field twice")
        return tuple(v)
    if k.kind == "vec":
        out = vector(v, is_num, "numbers")
        for i, x in enumerate(out):
            if not math.isfinite(x):
                bad(f"= {v}: component {i} is {x}; components must be finite")
        return tuple(float(x) for x in out)
    if k.kind == "bvec":
        return vector(v, lambda e: isinstance(e, bool), "true/false")
    if k.kind == "options":
        return _check_options_table(bad, k, v)
    if k.kind in ("vfield", "sfield", "vexpr", "sexpr"):
        return _check_field(bad, k, v, vector, is_num)
    raise AssertionError(k.kind)


def _check_options_table(bad, k, v):
    """A table of PETSc options without their prefix: {name: str | number | bool}."""
    if not isinstance(v, dict):
        bad(f"is {_typename(v)}; allowed: {k.allowed()}")
    out = {}
    for name, val in v.items():
        if not re.fullmatch(r"[a-z][a-z0-9_]*", name):
            bad(f"option name '{name}' is not a PETSc option name (lower case, digits, '_', no dash or prefix)")
        if isinstance(val, dict) or isinstance(val, list):
            bad(f"option '{name}' is {_typename(val)}; allowed: a string, number or boolean")
        out[name] = val
    return out


def _check_field(bad, k, v, vector, is_num):
    """A field: a known field's name (vfield, sfield), a constant (a vector for vfield and
    vexpr, a number for sfield and sexpr), finite, or expressions (strings, one per component
    of a vector; compiled by checks.check_expressions once the names are known)."""
    if isinstance(v, str):
        if not v.strip():
            bad(f"is an empty string; allowed: {k.allowed()}")
        if k.kind in ("vfield", "vexpr") and v not in k.choices:
            bad(f"= {v!r} is not a known field; allowed: {k.allowed()}")
        return v
    if k.kind in ("vfield", "vexpr"):
        out = vector(v, lambda e: is_num(e) or (isinstance(e, str) and e.strip() != ""), "numbers or expressions")
        out = tuple(float(x) if is_num(x) else x for x in out)
        if not all(isinstance(x, str) or math.isfinite(x) for x in out):
            bad(f"= {v}: components must be finite")
        return out
    if not is_num(v):
        bad(f"is {_typename(v)} ({v!r}); allowed: {k.allowed()}")
    if not math.isfinite(v):
        bad(f"= {v}: must be finite; allowed: {k.allowed()}")
    return float(v)


def _section(file, sname, table, dim, index=None):
    """Validate one table against its Section; return {key: value} with defaults."""
    sec = SCHEMA[sname]
    label = f"{sname}" if index is None else f"{sname}#{index + 1}"
    if not isinstance(table, dict):
        raise CaseError(file, label, f"must be a table, got {_typename(table)}")
    if sec.names:
        return checks.check_names(file, sname, table)
    for key in table:
        if (sname, key) in REMOVED:
            raise CaseError(file, f"{label}.{key}", REMOVED[(sname, key)])
        if key not in sec.keys:
            raise CaseError(file, f"{label}.{key}",
                            f"unknown key '{key}'; allowed keys in [{sname}]: {', '.join(sec.keys)}")
    out = {}
    for kname, k in sec.keys.items():
        where = f"{label}.{kname}"
        if kname in table:
            out[kname] = _check_value(file, where, k, table[kname], dim)
        elif k.default is REQUIRED:
            raise CaseError(file, where, f"is missing (required): {k.doc} Allowed: {k.allowed()}")
        else:
            out[kname] = k.default
    return out


def _mesh_wall(file, i, b, dim, lower, upper, dx, h, labelled):
    """A [[wall_mesh]] as a WallBlock holding its particle positions (same on every rank)."""
    from parsph.geometry.mesh import MeshError, lattice_points, read_surface
    lab = f"wall_mesh#{i + 1}"
    path = (file.parent / b["file"]).resolve()
    try:
        verts, cells = read_surface(str(path), dim)
    except MeshError as exc:
        raise CaseError(file, f"{lab}.file", f"= \"{b['file']}\" ({path}) {exc}") from None
    pts = lattice_points(verts, cells, np.asarray(lower, float), dx, b["thickness"] or h)
    if len(pts) == 0:
        raise CaseError(file, f"{lab}.file", f"= \"{b['file']}\" encloses no lattice point of spacing {dx:g} m: "
                        "the obstacle is thinner than one spacing")
    tol = 1e-9 * dx
    if np.any(pts < np.asarray(lower) - tol) or np.any(pts > np.asarray(upper) + tol):
        raise CaseError(file, f"{lab}.file", f"= \"{b['file']}\" puts particles outside the domain")
    for olab, o in labelled:
        hit = np.all((pts > np.asarray(o["lower"]) + tol) & (pts < np.asarray(o["upper"]) - tol), axis=1)
        if hit.any():
            raise CaseError(file, lab, f"mesh \"{b['file']}\" overlaps {olab} ({int(hit.sum())} of its particles "
                            "fall inside that block): blocks may not overlap")
    vel = tuple(b["velocity"]) if b["velocity"] is not None else (0.0,) * dim
    return WallBlock(lower=tuple(pts.min(0) - 0.5 * dx), upper=tuple(pts.max(0) + 0.5 * dx), velocity=vel,
                     mesh=str(path), points=pts)


def load_case(path, tolerances=None):
    """Read, validate and resolve a case file. Raises CaseError with one clear message.

    tolerances: a preset of parsph.case.tolerances; it fills the keys the file does not set."""
    file = pathlib.Path(path)
    given = _read(file)
    raw, preset = apply_preset(given, tolerances)
    case_t, dim, sect, arrays = _sections(file, raw)
    blocks, walls, meshes, probes = arrays["fluid"], arrays["wall"], arrays["wall_mesh"], arrays["probe"]
    labelled, h = _check_geometry(file, dim, sect, blocks, walls)
    probe_names = _check_probes(file, dim, sect["domain"], probes)
    dom, dx = sect["domain"], sect["particles"]["spacing"]
    mesh_walls = [_mesh_wall(file, i, b, dim, dom["lower"], dom["upper"], dx, h, labelled) for i, b in enumerate(meshes)]
    # the formulation's keys win over a preset's (its CFL is for a step the acoustic bound sets)
    sect["model"]["regularisation"], filled = regularisation.resolve(sect, given, has_walls=bool(walls or meshes),
                                                                        blocks=blocks)
    if sect["closure"]["targets"] == "auto":
        # a free-surface scene's volumes at rest are not the lattice's (the truncated supports at
        # the surface, the walls'): only its own initial volumes make the start an equilibrium
        sect["closure"]["targets"] = "initial" if sect["free_surface"]["detect"] else "reference"
    filled += _bounded_step(sect, given, bounded=bool(walls or meshes) or sect["free_surface"]["detect"])
    preset = [line for line in preset if line.split(" = ")[0] not in filled]
    checks.check_physics(file, dim, sect, blocks, walls, meshes)
    checks.check_regularisation(file, sect)
    checks.check_switched_off(file, sect, raw, has_walls=bool(walls or meshes))
    checks.check_walls_model(file, sect, has_walls=bool(walls or meshes))
    checks.check_exact(file, dim, sect)
    checks.check_wall_motion(file, dim, sect, walls)
    checks.check_expressions(file, dim, sect, blocks)
    name = checks.check_name_and_fluid(file, case_t, sect, blocks)
    return _build(file, name, case_t, dim, sect, blocks, walls, mesh_walls, probes, probe_names, tolerances, preset)


def _bounded_step(sect, given, bounded):
    """A scene with walls or a free surface and no regularisation gets the CFL number of the
    closure's fast band (parsph.timestep.bounded_cfl) where the file sets none, with the
    default walls (volume, no slip); like the standard formulation's, it wins over a
    --tolerances preset's. Returns the names filled."""
    time = given.get("time")
    if not bounded or sect["model"]["regularisation"] != "none" or (isinstance(time, dict) and "cfl" in time):
        return []
    if sect["walls"]["model"] != "volume" or sect["walls"]["slip"] != "no_slip":
        # measured with the volume walls and no slip only; with free slip nothing damps a particle
        # driven into the wall repulsion's stiff core, and Buchner's impact blew up at the rule's step
        return []
    from parsph.timestep import bounded_cfl
    sect["time"]["cfl"] = bounded_cfl(sect["kernel"]["support"])
    return ["time.cfl"]


def _read(file):
    """The parsed TOML document of `file`."""
    try:
        return tomllib.loads(file.read_text())
    except FileNotFoundError:
        raise CaseError(file, None, "no such case file") from None
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(file, None, f"is not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CaseError(file, None, f"cannot be read: {exc}") from None


def _sections(file, raw):
    """(the [case] table, dimension, {section: checked table}, {array name: [checked tables]})."""
    for s in raw:
        if s not in SCHEMA:
            raise CaseError(file, None, f"unknown section [{s}]; allowed sections: "
                            + ", ".join(f"[[{n}]]" if v.many else f"[{n}]" for n, v in SCHEMA.items()))
    for s, sec in SCHEMA.items():
        if sec.required and s not in raw:
            raise CaseError(file, s, "section is missing (required): " + sec.doc)
    # the dimension shapes every vector check, so it is read first
    case_t = _section(file, "case", raw.get("case", {}), dim=0)
    dim = case_t["dimension"]
    sect = {s: _section(file, s, raw.get(s, {}), dim) for s, sec in SCHEMA.items()
            if not sec.many and s != "case"}
    arrays = {}
    for name in ("fluid", "wall", "wall_mesh", "probe"):
        items = raw.get(name, [])
        if isinstance(items, dict):
            raise CaseError(file, name, f"must be an array of tables: write [[{name}]], not [{name}]")
        arrays[name] = [_section(file, name, b, dim, i) for i, b in enumerate(items)]
    if not arrays["fluid"]:
        raise CaseError(file, "fluid", "the scene is empty: add at least one [[fluid]] block")
    return case_t, dim, sect, arrays


def _check_geometry(file, dim, sect, blocks, walls):
    """The domain, the periodic tiling and the blocks (inside, not empty, not overlapping, the
    fields of their dimension); returns ([(label, block)], the support radius h in m)."""
    dom, dx, ker = sect["domain"], sect["particles"]["spacing"], sect["kernel"]
    lower, upper = dom["lower"], dom["upper"]
    periodic = dom["periodic"] if dom["periodic"] is not None else (False,) * dim
    for a in range(dim):
        if not upper[a] > lower[a]:
            raise CaseError(file, "domain.upper", f"component {a} ({upper[a]:g}) must be > domain.lower ({lower[a]:g})")
    h = ker["support"] * dx
    check_periodic(file, lower, upper, periodic, dx, h)
    labelled = [(f"fluid#{i + 1}", b) for i, b in enumerate(blocks)] + \
        [(f"wall#{i + 1}", b) for i, b in enumerate(walls)]
    for i, (lab, b) in enumerate(labelled):
        for a in range(dim):
            if not b["upper"][a] > b["lower"][a]:
                raise CaseError(file, f"{lab}.upper", f"component {a} ({b['upper'][a]:g}) must be > lower ({b['lower'][a]:g})")
            tol = 1e-9 * (upper[a] - lower[a])
            if b["lower"][a] < lower[a] - tol or b["upper"][a] > upper[a] + tol:
                raise CaseError(file, lab, f"block [{b['lower'][a]:g}, {b['upper'][a]:g}] on axis {a} "
                                f"puts particles outside the domain [{lower[a]:g}, {upper[a]:g}]")
            if (b["upper"][a] - b["lower"][a]) < dx * (1 - 1e-9):
                raise CaseError(file, lab, f"block is thinner than one spacing ({dx:g} m) on axis {a}: it holds no particle")
        for name in ("velocity", "pressure"):
            if lab.startswith("fluid") and b[name] in ("taylor_green", "gresho", "elliptic_drop") and dim != 2:
                raise CaseError(file, f"{lab}.{name}", f"= \"{b[name]}\" is a 2D field; the case has dimension = {dim}")
            if lab.startswith("fluid") and b[name] == "taylor_green_3d" and dim != 3:
                raise CaseError(file, f"{lab}.{name}", f"= \"{b[name]}\" is a 3D field; the case has dimension = {dim}")
        for olab, o in labelled[:i]:
            overlap = all(min(b["upper"][a], o["upper"][a]) - max(b["lower"][a], o["lower"][a]) > 1e-9 * dx
                          for a in range(dim))
            if overlap:
                raise CaseError(file, lab, f"overlaps {olab}: blocks may not overlap")
    return labelled, h


def _check_probes(file, dim, dom, probes):
    """The probes' names (unique, plain) and positions (inside the domain); returns the names."""
    lower, upper = dom["lower"], dom["upper"]
    probe_names = []
    for i, b in enumerate(probes):
        nm = b["name"] if b["name"] is not None else f"p{i + 1}"
        if not re.fullmatch(r"[A-Za-z0-9_-]{1,64}", nm):
            raise CaseError(file, f"probe#{i + 1}.name", f"= {nm!r}: a probe name is 1-64 letters, digits, _ or -")
        if nm in probe_names:
            raise CaseError(file, f"probe#{i + 1}.name", f"= \"{nm}\" names probe#{probe_names.index(nm) + 1} already")
        probe_names.append(nm)
        for a in range(dim):
            if not lower[a] <= b["position"][a] <= upper[a]:
                raise CaseError(file, f"probe#{i + 1}.position", f"component {a} ({b['position'][a]:g}) lies outside "
                                f"the domain [{lower[a]:g}, {upper[a]:g}]")
    return probe_names


def _build(file, name, case_t, dim, sect, blocks, walls, mesh_walls, probes, probe_names, tolerances, preset):
    """The Case of checked sections: each section's keys as the file gives them, the defaults
    that depend on other sections resolved."""
    s = {k: dict(v) for k, v in sect.items()}
    constants = s.pop("constants")
    s["domain"]["periodic"] = tuple(s["domain"]["periodic"] or (False,) * dim)
    s["physics"]["gravity"] = tuple(s["physics"]["gravity"]) if s["physics"]["gravity"] is not None else None
    if s["free_surface"]["threshold"] is None:
        s["free_surface"]["threshold"] = dim - 0.5
    s["model"]["c1_density"] = (s["model"]["c1_density"] or "partition") if s["model"]["closure"] == "C1" else None
    s["closure"]["petsc"] = dict(s["closure"]["petsc"] or {})
    s["output"]["directory"] = s["output"]["directory"] or os.path.join("out", name)
    s["output"]["fields"] = tuple(s["output"]["fields"] or ())
    s["walls"]["blocks"] = tuple(
        WallBlock(lower=b["lower"], upper=b["upper"], motion=b["motion"],
                  velocity=tuple(b["velocity"]) if b["velocity"] is not None else (0.0,) * dim,
                  displacement=b["displacement"], rotation=b["rotation"], centre=b["centre"], axis=b["axis"])
        for b in walls) + tuple(mesh_walls)
    return Case(
        file=str(file), name=name, description=case_t["description"], dimension=dim,
        **{sec: cls(**s[sec]) for sec, cls in SECTIONS.items()},
        constants=constants, fluid=tuple(FluidBlock(**b) for b in blocks),
        probes=tuple(Probe(name=nm, position=tuple(b["position"]), walls=b["walls"]) for nm, b in zip(probe_names, probes)),
        tolerances=tolerances, preset=tuple(preset),
    )
