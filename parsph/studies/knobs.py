"""The knobs of a study: what each names in a case document or on the command line, the
document edited for one point of a grid, and written back as TOML (parsph.studies.study)."""
import json

from parsph.reporting import parse_value  # noqa: F401 (a knob's value on the command line is read so)

CASE_KNOBS = {"support": ("kernel", "support"), "skin": ("kernel", "skin"), "c": ("physics", "c"),
              "viscosity": ("physics", "viscosity"), "cfl": ("time", "cfl"), "dt": ("time", "dt"),
              "integrator": ("time", "integrator"), "shifting": ("shifting", "coefficient"),
              "jacobian": ("closure", "jacobian"), "pc_matrix": ("closure", "pc_matrix"),
              "closure": ("model", "closure"), "c1_density": ("model", "c1_density"),
              "kernel": ("kernel", "name"), "tensile": ("shifting", "tensile"),
              "shift_energy": ("shifting", "energy"), "regularisation": ("model", "regularisation"),
              "transport": ("transport", "background"), "transport_stress": ("transport", "stress"),
              "filter": ("closure", "filter"), "damping": ("closure", "damping"),
              "viscosity_form": ("physics", "viscosity_form"),
              "viscosity_eta": ("physics", "viscosity_eta"), "hyperviscosity": ("physics", "hyperviscosity"),
              "walls": ("walls", "model"), "slip": ("walls", "slip"), "wall_lag": ("free_surface", "wall_lag"),
              "fluid_tension": ("free_surface", "fluid_tension"), "band": ("free_surface", "band"),
              "artificial_viscosity": ("physics", "artificial_viscosity"),
              "repulsion": ("wall_repulsion", "strength"), "repulsion_radius": ("wall_repulsion", "radius")}
PETSC_KNOBS = ("snes_atol", "snes_rtol", "ksp_rtol", "ksp_type", "pc_type", "pc_setup_every")


def toml_value(v):
    """A TOML literal for a str, bool, number, list or dict (inline table)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"no TOML form for {v!r}")


def toml_dump(doc):
    """A case-file document (tables, arrays of tables) as TOML text."""
    out = []
    for name, table in doc.items():
        if isinstance(table, list):
            for t in table:
                out.append(f"[[{name}]]")
                out += [f"{k} = {toml_value(v)}" for k, v in t.items()]
                out.append("")
        else:
            out.append(f"[{name}]")
            out += [f"{k} = {toml_value(v)}" for k, v in table.items()]
            out.append("")
    return "\n".join(out)


def apply_knobs(doc, knobs):
    """(case document, PETSc/CLI arguments) for one point of the grid."""
    doc = json.loads(json.dumps(doc))
    args = []
    for k, v in knobs.items():
        if k == "resolution":
            L = doc["domain"]["upper"][0] - doc["domain"]["lower"][0]
            doc["particles"]["spacing"] = L / int(v)
        elif k == "spacing":
            doc["particles"]["spacing"] = float(v)
        elif k in ("disorder", "disorder_kind"):
            for block in doc["fluid"]:
                block[k] = v
        elif k == "background_pressure":
            doc.setdefault("closure", {})["background_pressure"] = v
        elif k == "output_field":
            doc.setdefault("output", {}).setdefault("fields", []).append(str(v))
        elif k in CASE_KNOBS:
            sec, key = CASE_KNOBS[k]
            doc.setdefault(sec, {})[key] = v
        elif k in PETSC_KNOBS or k.startswith("petsc."):
            args += [f"-pressure_{k.removeprefix('petsc.')}", str(v)]
        elif k in ("shift_length", "output_dx_c"):
            continue        # below, once the spacing, the support and the step are set
        elif k in ("backend", "tolerances"):
            args += [f"--{k}", str(v)]
        else:
            raise SystemExit(f"parsph.studies.study: unknown knob {k!r}: allowed: resolution, spacing, disorder, disorder_kind, background_pressure, output_field, "
                             f"{', '.join(CASE_KNOBS)}, {', '.join(PETSC_KNOBS)}, petsc.NAME, backend, tolerances, shift_length, output_dx_c")
    if knobs.get("shift_length"):
        # the removed [shifting] length l (m), as the coefficient it amounts to at this spacing:
        # D = A l |v|max = (A l / H) H |v|max
        support = doc.get("kernel", {}).get("support", _default(doc, "kernel", "support"))
        doc.setdefault("shifting", {})
        doc["shifting"]["coefficient"] = doc["shifting"].get("coefficient", 0.0) * float(knobs["shift_length"]) / (
            support * doc["particles"]["spacing"])
    if knobs.get("output_dx_c"):
        # outputs every so many dx / c of simulated time, whatever the step: what is sampled at
        # the outputs (the dam break's noise and wall maxima) then compares across steps
        doc.setdefault("output", {})["every"] = output_every(doc, float(knobs["output_dx_c"]))
    if not _shift_on(doc):
        # a grid over the shift with its energy fixed: the runs without a shift have none
        doc.get("shifting", {}).pop("energy", None)
    if doc.get("model", {}).get("closure", "C0") != "C1":
        # a grid over closure = C0, C1 with c1_density fixed: the C0 runs have no C1 density
        doc.get("model", {}).pop("c1_density", None)
    return doc, args


_COLUMN_ORDER = list(CASE_KNOBS)
_COLUMN_ORDER.insert(_COLUMN_ORDER.index("tensile") + 1, "shift_length")      # where the CSVs have it
KNOB_COLUMNS = ["resolution", "spacing", "disorder", "background_pressure", *_COLUMN_ORDER, *PETSC_KNOBS, "backend",
                "tolerances"]


def _standard(doc):
    """Whether the case document gets the standard regularisation (parsph.case.regularisation)."""
    from parsph.case.regularisation import why_not_standard
    from parsph.case.schema import SCHEMA
    choice = doc.get("model", {}).get("regularisation", "auto")
    sect = {name: {k: doc.get(name, {}).get(k, key.default) for k, key in SCHEMA[name].keys.items()}
            for name in ("free_surface", "model", "time", "transport")}
    return choice == "standard" or (choice == "auto" and why_not_standard(
        sect, has_walls=bool(doc.get("wall") or doc.get("wall_mesh"))) is None)


def output_every(doc, dx_c):
    """[output] every for outputs every dx_c (dx / c) of simulated time at the CFL number the
    case document runs at (the loader's, its defaults and rules resolved)."""
    return max(1, round(dx_c / resolved_cfl(doc)))


def resolved_cfl(doc):
    """The acoustic CFL number the case document `doc` resolves to (parsph.case.load_case on
    it: the file's, the standard regularisation's or the bounded scenes' rule); the schema's
    where the document does not load (the run reports why)."""
    import tempfile
    from parsph.case import load_case
    from parsph.errors import CaseError
    with tempfile.TemporaryDirectory(prefix="parsph-knobs-") as tmp:
        path = f"{tmp}/case.toml"
        with open(path, "w") as f:
            f.write(toml_dump(doc))
        try:
            return load_case(path).time.cfl
        except CaseError:
            return _default(doc, "time", "cfl")


def _default(doc, section, key):
    """The value a key the document leaves unset takes: the standard regularisation's or the schema's."""
    from parsph.case.regularisation import STANDARD
    from parsph.case.schema import SCHEMA
    if (section, key) in STANDARD and _standard(doc):
        return STANDARD[(section, key)]
    return SCHEMA[section].keys[key].default


def _shift_on(doc):
    """Whether the case document runs a shift: its coefficient where it sets one, else the
    default formulation's."""
    if "coefficient" in doc.get("shifting", {}):
        return bool(doc["shifting"]["coefficient"])
    return bool(_default(doc, "shifting", "coefficient"))
