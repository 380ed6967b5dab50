"""Case files: each validation rule gives one message naming the file, the key and what is allowed."""
import re

import pytest

from parsph.case import load_case, find_case, list_cases
from parsph.case.schema import SCHEMA, markdown
from parsph.errors import CaseError
from conftest import ROOT

# the inviscid Taylor-Green case with its support written out (the refusals below edit it)
BASE = re.sub(r"(?m)^c = .*$", "c = 10.0", (ROOT / "cases" / "taylor_green.toml").read_text()).replace(
    "[exact]", '[kernel]\nname = "wendland_c2"\nsupport = 3.0\n\n[exact]', 1)


def write(tmp_path, text, name="case.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def check(tmp_path, text, key, *fragments):
    p = write(tmp_path, text)
    with pytest.raises(CaseError) as ei:
        load_case(p)
    msg = str(ei.value)
    assert str(p) in msg, msg
    if key:
        assert f"[{key}]" in msg, msg
    for f in fragments:
        assert f in msg, msg
    return msg


def test_shipped_cases_are_valid():
    cases = list_cases()
    assert cases and all("invalid" not in d for _, d in cases)
    for name, _ in cases:
        load_case(find_case(name))


def test_case_sections_mirror_the_schema():
    """Every [section] of the schema is a section object of Case with the file's key names
    (walls also holds its blocks), and replace() takes "section.key" names only."""
    import dataclasses
    from parsph.case.case import SECTIONS, FLAT, Case
    from parsph.case.schema import SCHEMA
    plain = {s for s, sec in SCHEMA.items() if not sec.many and not sec.names and s != "case"}
    assert set(SECTIONS) == plain
    for s, cls in SECTIONS.items():
        fields = [f.name for f in dataclasses.fields(cls)]
        assert fields == list(SCHEMA[s].keys) + (["blocks"] if s == "walls" else []), s
    assert [f.name for f in dataclasses.fields(Case)][4:4 + len(SECTIONS)] == list(SECTIONS)
    c = load_case(find_case("taylor_green"))
    assert c.get("shifting.coefficient") == c.shifting.coefficient and c.kernel.support * c.particles.spacing == c.support_radius
    assert c.replace(**{"time.t_end": 0.5}).time.t_end == 0.5
    with pytest.raises(TypeError, match="no key"):
        c.replace(**{"time.tend": 0.5})
    flat = c.to_flat()
    assert all(flat[k] == c.get(v) for k, v in FLAT.items() if k not in ("closure_petsc", "output_fields"))


def test_defaults_filled_and_resolved():
    c = load_case(find_case("taylor_green"))
    assert c.name == "taylor_green" and c.kernel.name == "wendland_c2"
    assert c.support_radius == pytest.approx(3.5 * 0.03125)      # the standard regularisation's support
    assert c.domain.periodic == (True, True) and c.output.directory.endswith("taylor_green")
    assert c.mass == pytest.approx(0.03125 ** 2)


def test_unknown_key(tmp_path):
    check(tmp_path, BASE.replace("rho0 = 1.0", "rho0 = 1.0\nrh0 = 2.0"), "physics.rh0",
          "unknown key 'rh0'", "rho0, c")


def test_unknown_section(tmp_path):
    check(tmp_path, BASE + "\n[gravity]\ng = 9.8\n", None, "unknown section [gravity]", "[physics]")


def test_wrong_type(tmp_path):
    check(tmp_path, BASE.replace('c = 10.0', 'c = "fast"'), "physics.c", "a string", "a number > 0")


def test_wrong_type_bool_vector(tmp_path):
    check(tmp_path, BASE.replace("periodic = [true, true]", "periodic = [1, 1]"), "domain.periodic", "true/false")


def test_out_of_range(tmp_path):
    check(tmp_path, BASE.replace("c = 10.0", "c = -3.0"), "physics.c", "out of range", "> 0")


def test_zero_spacing(tmp_path):
    check(tmp_path, BASE.replace("spacing = 0.03125", "spacing = 0.0"), "particles.spacing", "out of range")


def test_support_smaller_than_spacing(tmp_path):
    check(tmp_path, BASE.replace("support = 3.0", "support = 0.8"), "kernel.support", "> 1")


def test_dt_nonpositive(tmp_path):
    check(tmp_path, BASE.replace("[time]", "[time]\ndt = 0"), "time.dt", "> 0")


def test_missing_required_key(tmp_path):
    check(tmp_path, BASE.replace("c = 10.0", ""), "physics.c", "missing (required)")


def test_missing_required_section(tmp_path):
    text = re.sub(r"\[time\]\n.*\nt_end = 3.0\n", "", BASE)
    check(tmp_path, text, "time", "missing (required)")


def test_unknown_choice(tmp_path):
    check(tmp_path, BASE.replace('"wendland_c2"', '"cubic"'), "kernel.name", "wendland_c2", "wendland_c4")


def test_unknown_field_name(tmp_path):
    check(tmp_path, BASE.replace('velocity = "taylor_green"', 'velocity = "vortex"'), "fluid#1.velocity",
          "not a known field", "gresho")


def test_vector_length(tmp_path):
    check(tmp_path, BASE.replace("lower = [-0.5, -0.5]\nupper = [0.5, 0.5]\nperiodic",
                                 "lower = [-0.5, -0.5, 0]\nupper = [0.5, 0.5]\nperiodic"),
          "domain.lower", "3 components", "dimension = 2")


def test_dimension_choice(tmp_path):
    check(tmp_path, BASE.replace("dimension = 2", "dimension = 4"), "case.dimension", "2, 3")


def test_broken_toml(tmp_path):
    check(tmp_path, BASE.replace("[physics]", "[physics"), None, "not valid TOML")


def test_empty_scene(tmp_path):
    text = re.sub(r"\[\[fluid\]\]\n(.*\n)*?\n", "", BASE)
    check(tmp_path, text, "fluid", "empty")


def test_block_outside_domain(tmp_path):
    text = BASE.replace('[[fluid]]\nlower = [-0.5, -0.5]\nupper = [0.5, 0.5]',
                        '[[fluid]]\nlower = [-0.5, -0.5]\nupper = [0.7, 0.5]')
    check(tmp_path, text, "fluid#1", "outside the domain")


def test_overlapping_blocks(tmp_path):
    text = BASE.replace('[[fluid]]\nlower = [-0.5, -0.5]\nupper = [0.5, 0.5]',
                        '[[fluid]]\nlower = [-0.5, -0.5]\nupper = [0.0, 0.5]\n\n'
                        '[[fluid]]\nlower = [-0.25, -0.5]\nupper = [0.5, 0.5]')
    check(tmp_path, text, "fluid#2", "overlaps fluid#1")


def test_spacing_must_tile_periodic_axis(tmp_path):
    check(tmp_path, BASE.replace("spacing = 0.03125", "spacing = 0.03"), "particles.spacing", "multiple")


def test_support_beyond_half_period(tmp_path):
    check(tmp_path, BASE.replace("spacing = 0.03125", "spacing = 0.125").replace("support = 3.0", "support = 4.5"),
          "kernel.support", "half the periodic length")


def test_2d_field_in_3d(tmp_path):
    text = """
[case]
dimension = 3
[domain]
lower = [0, 0, 0]
upper = [1, 1, 1]
[particles]
spacing = 0.25
[[fluid]]
lower = [0, 0, 0]
upper = [1, 1, 1]
velocity = "gresho"
[physics]
c = 1.0
[time]
dt = 0.1
t_end = 1.0
"""
    check(tmp_path, text, "fluid#1.velocity", "2D field")


def test_t_end_shorter_than_dt(tmp_path):
    check(tmp_path, BASE.replace("t_end = 3.0", "dt = 0.001\nt_end = 0.0001"), "time.t_end", "shorter than one time step")


def test_unknown_case_name():
    with pytest.raises(CaseError) as ei:
        find_case("no_such_case")
    assert "unknown case 'no_such_case'" in str(ei.value) and "taylor_green" in str(ei.value)


def test_missing_case_file(tmp_path):
    with pytest.raises(CaseError) as ei:
        find_case(str(tmp_path / "absent.toml"))
    assert "no such case file" in str(ei.value)


def test_docs_cases_md_in_step_with_schema():
    """docs/cases.md is generated from the schema; regenerate with python -m parsph.case.schema."""
    doc = (ROOT / "docs" / "cases.md").read_text()
    assert doc == markdown(), "docs/cases.md is stale: run python -m parsph.case.schema > docs/cases.md"
    for sname, sec in SCHEMA.items():
        for k in sec.keys:
            assert f"`{k}`" in doc


def test_shifting_needs_leapfrog_and_c0(tmp_path):
    text = BASE.replace("t_end = 3.0", "t_end = 3.0\nintegrator = \"midpoint\"") + "\n[shifting]\ncoefficient = 2.0\n"
    check(tmp_path, text, "shifting.coefficient", "leapfrog", "midpoint")
    text = BASE + "\n[model]\nclosure = \"none\"\n[shifting]\ncoefficient = 2.0\n"
    check(tmp_path, text, "shifting.coefficient", "C0")
    check(tmp_path, BASE + "\n[shifting]\ncoefficient = -1.0\n", "shifting.coefficient", ">= 0")


def test_closure_damping_needs_leapfrog_and_c0(tmp_path):
    text = BASE.replace("t_end", "integrator = \"midpoint\"\nt_end", 1) + "\n[closure]\ndamping = 0.2\n"
    check(tmp_path, text, "closure.damping", "leapfrog", "midpoint")
    check(tmp_path, BASE + '\n[model]\nclosure = "C1"\n[closure]\ndamping = 0.2\n', "closure.damping", "C0", "C1")
    check(tmp_path, BASE + "\n[closure]\ndamping = -0.1\n", "closure.damping", ">= 0")
    assert load_case(write(tmp_path, BASE + '\n[model]\nregularisation = "none"\n')).closure.damping == 0.0


def test_c1_refuses_free_surfaces_and_walls(tmp_path):
    text = BASE + '\n[model]\nclosure = "C1"\n[free_surface]\ndetect = true\n'
    check(tmp_path, text, "free_surface.detect", "C1", "C0")


def test_c1_density_needs_the_c1_closure(tmp_path):
    check(tmp_path, BASE + '\n[model]\nc1_density = "partition"\n', "model.c1_density", "C1")
    check(tmp_path, BASE + '\n[model]\nclosure = "C1"\nc1_density = "sph"\n', "model.c1_density",
          "kernel", "partition", "offset")


def test_shifting_off_in_the_plain_model(tmp_path):
    case = load_case(write(tmp_path, BASE + '\n[model]\nregularisation = "none"\n'))
    assert case.shifting.coefficient == 0.0
    case = load_case(write(tmp_path, BASE + "\n[shifting]\ncoefficient = 2.0\ntensile = 0.2\n"))
    assert (case.shifting.coefficient, case.shifting.tensile, case.shifting.exponent) == (2.0, 0.2, 4)


def test_shift_length(tmp_path):
    from parsph.core.kernels import get_kernel
    from parsph.terms.shifting import Shifting
    """The shift's length is the model's own, the support radius; the length in metres of
    earlier versions is refused with what to write instead."""
    case = load_case(write(tmp_path, BASE + "\n[shifting]\ncoefficient = 2.0\n"))
    term = Shifting(case.shifting, case.scales, get_kernel(case.kernel.name))
    assert term.length == case.support_radius
    check(tmp_path, BASE + "\n[shifting]\ncoefficient = 2.0\nlength = 0.035\n", "shifting.length",
          "tuned on one case", "coefficient = A l / H")


def test_derived_lengths_follow_the_spacing_and_replace_revalidates(tmp_path):
    case = load_case(write(tmp_path, BASE))
    fine = case.replace(**{"particles.spacing": case.particles.spacing / 2})
    assert fine.support_radius == pytest.approx(case.support_radius / 2)
    assert fine.skin_width == pytest.approx(case.skin_width / 2)
    assert fine.to_flat()["support_radius"] == fine.support_radius
    with pytest.raises(CaseError, match="particles.spacing.*does not tile"):
        case.replace(**{"particles.spacing": 0.03})
    with pytest.raises(CaseError, match="time.t_end"):
        case.replace(**{"time.t_end": -1.0})


def test_walls_model_is_selected_by_name_and_needs_walls(tmp_path):
    """[walls] model names a boundary model of the schema's WALL_MODELS (each a class with
    the protocol of parsph.models.boundaries.Boundaries); a case without wall blocks may not
    set it; the default, "volume", leaves the fingerprint of earlier runs unchanged."""
    import importlib
    from parsph.case.schema import WALL_MODELS
    from parsph.io.checkpoint import case_fingerprint
    from parsph.models.boundaries import Boundaries
    protocol = [k for k in vars(Boundaries) if not k.startswith("_")]
    for name, (where, doc) in WALL_MODELS.items():
        module, cls = where.split(":")
        model = getattr(importlib.import_module(module), cls)
        assert all(hasattr(model, k) for k in protocol) and doc, name
    dam = (ROOT / "cases" / "dam_break_2d.toml").read_text()
    plain = load_case(write(tmp_path, dam))
    named = load_case(write(tmp_path, dam + '\n[walls]\nmodel = "volume"\n'))
    assert plain.walls.model == named.walls.model == "volume"
    assert case_fingerprint(plain) == case_fingerprint(named)
    check(tmp_path, dam + '\n[walls]\nmodel = "ghost"\n', "walls.model", '"volume"')
    check(tmp_path, BASE + '\n[walls]\nmodel = "volume"\n', "walls.model", "does not have", "[[wall]]")


def test_output_fields(tmp_path):
    """[output] fields names fields of the registry (parsph.output_fields), each once; pbar only
    where the C0 model derives it."""
    case = load_case(write(tmp_path, BASE.replace("progress_every = 100", 'progress_every = 100\nfields = ["vorticity", "pbar"]')))
    assert case.output.fields == ("vorticity", "pbar")
    assert load_case(write(tmp_path, BASE)).output.fields == ()
    check(tmp_path, BASE.replace("progress_every = 100", 'progress_every = 100\nfields = ["curl"]'), "output.fields",
          "'curl'", '"vorticity"')
    check(tmp_path, BASE.replace("progress_every = 100", 'progress_every = 100\nfields = "speed"'), "output.fields",
          "a list of names")
    check(tmp_path, BASE.replace("progress_every = 100", 'progress_every = 100\nfields = ["speed", "speed"]'),
          "output.fields", "twice")
    text = BASE.replace("progress_every = 100", 'progress_every = 100\nfields = ["pbar"]') + '\n[model]\nclosure = "C1"\n'
    check(tmp_path, text, "output.fields", "pbar", "C1")


def test_fingerprints_of_the_flat_case_are_kept(tmp_path):
    """Checkpoints and run directories of the version before the nested Case (ee291a7) keep
    matching: the fingerprints of shipped cases are the ones that version wrote."""
    from parsph.io.checkpoint import case_fingerprint
    # (a changed case changes its own: taylor_green's, 67b79acf26119665, went with the standard
    # regularisation, which its file does not set)
    earlier = {"dam_break_2d": "e385c9ce3c365342", "poiseuille": "5b7e9be18d4b9a0a"}
    # both resolved to CFL 0.25 then (their walls have had support / 3 since; docs/theory.md,
    # "The step of a bounded scene"): the same scene with that step is the same fingerprint
    same = {}
    for k in earlier:
        f = tmp_path / f"{k}.toml"
        f.write_text(find_case(k).read_text().replace("[time]", "[time]\ncfl = 0.25", 1))
        same[k] = case_fingerprint(load_case(f))
    assert same == earlier
