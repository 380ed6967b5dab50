"""docs/cases.md from the case schema (`python -m parsph.case.schema > docs/cases.md`)."""
from parsph.case.schema import REQUIRED


def _default_text(k):
    if k.default is REQUIRED:
        return "**required**"
    if k.default is None:
        return "(see description)"
    if isinstance(k.default, bool):
        return "true" if k.default else "false"
    if isinstance(k.default, str):
        return f'"{k.default}"'
    return f"{k.default:g}" if isinstance(k.default, float) else str(k.default)


def markdown(SCHEMA):
    """docs/cases.md, generated from SCHEMA (parsph.case.schema)."""
    out = ["# Case files", "",
           "A case is a TOML file of data (never executed): `python -m parsph CASE` takes a name from",
           "`cases/` or a path. It is parsed once and validated before any work: an unknown section or",
           "key, a wrong type, an out-of-range value or a missing required key stops the run with one",
           "message naming the file, the key and what is allowed, exit status 2, and nothing written.",
           "",
           "This page is generated from `parsph/case/schema.py` (`python -m parsph.case.schema`).",
           "Units: `m`, `s`, `kg`; `dx` means a multiple of `[particles] spacing`; `d` is the dimension.",
           ""]
    for sname, sec in SCHEMA.items():
        head = f"[[{sname}]]" if sec.many else f"[{sname}]"
        req = " (required)" if sec.required else " (optional)"
        out += [f"## `{head}`{req}", "", sec.doc, ""]
        if sec.names:
            out += ["Keys: any name = a number.", ""]
            continue
        out += ["| key | type / allowed | unit | default | meaning |", "|---|---|---|---|---|"]
        for kname, k in sec.keys.items():
            allowed = k.allowed() if k.kind != "int" or not k.choices else "one of " + ", ".join(k.choices)
            out.append(f"| `{kname}` | {allowed} | {k.unit or '-'} | {_default_text(k)} | {k.doc} |")
        out.append("")
    out += ["## Cross-checks", "",
            "- every vector has `dimension` components; `upper > lower` component by component;",
            "- every fluid block lies inside the domain and holds at least one particle; blocks do not overlap;",
            "- on a periodic axis the domain length is a multiple of the spacing (the lattice tiles it) and",
            "  at least twice the support radius (a particle never meets two images of one neighbour);",
            "- named fields exist in the case's dimension (`taylor_green` and `gresho` are 2D, "
            "`taylor_green_3d` is 3D);",
            "- `t_end >= dt` when `dt` is given.",
            "",
            "## Time step",
            "",
            "With `dt` the step is fixed. Without it every step takes",
            "dt = min(cfl dx / (c + |v|max), cfl_force sqrt(dx / |a|max)) over all particles; the last",
            "step is shortened to end at `t_end`. `--steps N` runs N steps instead.", ""]
    return "\n".join(out)
