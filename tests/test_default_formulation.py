"""The default formulation (parsph/case/regularisation.py; docs/theory.md, "The standard
regularisation"): one set of numerics for every periodic case, from the defaults, whatever the
case is called; the plain model on request; the conserving shift's take-back both ways."""
import csv
import pathlib
import re

import numpy as np
import pytest

from parsph.case.loader import load_case
from parsph.case.regularisation import STANDARD, STANDARD_FLUID

ROOT = pathlib.Path(__file__).resolve().parents[1]
PERIODIC = ("taylor_green", "taylor_green_re100", "gresho", "taylor_green_3d")
NUMERICS = ("kernel.support", "kernel.name", "shifting.coefficient", "shifting.energy", "shifting.tensile",
            "closure.damping", "closure.filter", "time.cfl", "time.cfl_force", "time.integrator",
            "physics.hyperviscosity")


def numerics(case):
    return {k: case.get(k) for k in NUMERICS} | {f"fluid.{k}": {getattr(b, k) for b in case.fluid} for k in STANDARD_FLUID}


def test_the_periodic_cases_set_physics_only_and_share_one_formulation():
    """No shipped periodic case sets a [shifting], [closure] filter/damping, [kernel] support,
    hyperviscosity or disorder key or a CFL number; all resolve to the same numerics, the standard's."""
    got = {}
    for name in PERIODIC:
        text = (ROOT / "cases" / f"{name}.toml").read_text()
        body = "\n".join(line.split("#")[0] for line in text.splitlines())
        assert "[shifting]" not in body and not re.search(r"^\s*(filter|damping|support|cfl|hyperviscosity|disorder)\s*=", body, re.M), name
        case = load_case(ROOT / "cases" / f"{name}.toml")
        assert case.model.regularisation == "standard", name
        got[name] = numerics(case)
    assert all(g == got[PERIODIC[0]] for g in got.values()), got
    for (section, key), value in STANDARD.items():
        assert got[PERIODIC[0]][f"{section}.{key}"] == value
    for key, value in STANDARD_FLUID.items():
        assert got[PERIODIC[0]][f"fluid.{key}"] == {value}


def test_no_default_depends_on_the_cases_name(tmp_path):
    """The same file under other names and with another [case] name resolves to the same case
    (but for its name, file and output directory)."""
    text = (ROOT / "cases" / "taylor_green_re100.toml").read_text()
    a = load_case(ROOT / "cases" / "taylor_green_re100.toml").to_flat()
    for stem, extra in (("my_flow", ""), ("gresho", ""), ("x", 'name = "dam_break_2d"\n')):
        f = tmp_path / f"{stem}.toml"
        f.write_text(text.replace("[case]\n", "[case]\n" + extra, 1))
        b = load_case(f).to_flat()
        for key in ("name", "file", "output_directory"):
            a.pop(key, None), b.pop(key, None)
        assert a == b, stem


def test_bounded_scenes_keep_the_plain_model_unless_they_ask():
    """auto is none where walls or a free surface are in the scene; a key the case sets stays."""
    cavity = load_case(ROOT / "cases" / "cavity.toml")
    assert cavity.model.regularisation == "none" and cavity.closure.damping == 0.0
    assert cavity.shifting.coefficient == 2.0        # set by the case
    dam = load_case(ROOT / "cases" / "dam_break_2d.toml")
    assert dam.model.regularisation == "none" and dam.shifting.coefficient == 0.0 and dam.closure.filter == 4


@pytest.mark.parametrize("extra, expect", [
    ('[model]\nregularisation = "none"\n', {"shifting.coefficient": 0.0, "closure.damping": 0.0,
                                            "kernel.support": 3.0, "time.cfl": 0.25, "physics.hyperviscosity": 0.0}),
    ('[closure]\ndamping = 0.5\n', {"closure.damping": 0.5, "shifting.coefficient": 2.0}),
    ('[shifting]\ncoefficient = 1.0\nenergy = "neutral"\n', {"shifting.coefficient": 1.0,
                                                             "shifting.energy": "neutral", "closure.damping": 0.2}),
    ('[model]\nclosure = "C1"\n', {"shifting.coefficient": 0.0, "closure.damping": 0.0}),
])
def test_a_key_the_file_sets_wins(tmp_path, extra, expect):
    f = tmp_path / "tg.toml"
    f.write_text((ROOT / "cases" / "taylor_green.toml").read_text() + "\n" + extra)
    case = load_case(f)
    for k, v in expect.items():
        assert case.get(k) == v, k


def test_the_theory_list_is_the_code():
    """docs/theory.md's list of the standard regularisation is STANDARD's keys and values."""
    text = (ROOT / "docs" / "theory.md").read_text()
    block = text[text.index("## The standard regularisation"):]
    block = block[:block.index("\n## ")]
    listed = re.findall(r"^- `\[(\w+)\] (\w+) = ([0-9.]+)`", block, re.M)
    assert {(s, k): float(v) for s, k, v in listed} == {k: float(v) for k, v in STANDARD.items()}


def test_the_conserving_take_back_restores_the_energy_either_way():
    """neutralise with both_ways: a drift that took energy out gets it back, one that put it in
    loses it, the momentum unchanged; the one-sided form keeps a dissipating drift's loss."""
    from parsph.terms.shifting import Shifting

    class P:
        pass
    rng = np.random.default_rng(3)
    n = 50
    p = P()
    p.n_owned, p.mass, p.velocity = n, rng.uniform(0.5, 1.5, n), rng.normal(size=(n, 2)) + [0.3, -0.1]
    fluid = np.ones(n, bool)

    def sums():
        m, v = p.mass, p.velocity
        return np.concatenate([[m.sum()], m @ v, [0.5 * float(m @ (v ** 2).sum(axis=1))]])
    for put_in in (-0.05, 0.05):
        s0, K0 = sums(), sums()[-1]
        dK = Shifting.neutralise(p, fluid, put_in, s0, both_ways=True)
        s1 = sums()
        assert abs(dK + put_in) < 1e-12 and abs(s1[-1] - K0 + put_in) < 1e-12
        assert np.allclose(s1[1:3], s0[1:3], atol=1e-12)
    assert Shifting.neutralise(p, fluid, -0.05, sums(), both_ways=False) == 0.0


def test_a_bounded_scene_steps_at_the_fast_band_rule(tmp_path):
    """Walls or a free surface without a regularisation: cfl = support / 3 (the leapfrog's
    frequency error on the closure's fast band within 10 %); a file's cfl wins, a preset's does
    not; the plain periodic model keeps the schema's 0.25 (docs/theory.md, "The step of a
    bounded scene")."""
    import math
    from parsph.timestep import FAST_BAND, FAST_BAND_OMEGA_DT, bounded_cfl
    text = (ROOT / "cases" / "dam_break_2d.toml").read_text()
    dam = load_case(ROOT / "cases" / "dam_break_2d.toml")
    assert dam.time.cfl == pytest.approx(1.0) == bounded_cfl(dam.kernel.support)
    tight = load_case(ROOT / "cases" / "dam_break_2d.toml", tolerances="tight")
    assert tight.time.cfl == dam.time.cfl and not any(line.startswith("time.cfl") for line in tight.preset)
    for extra, cfl in (("[kernel]\nsupport = 4.0\n", 4.0 / 3.0), ("", 0.4)):
        f = tmp_path / "db.toml"
        body = text.replace("[time]", "[time]\ncfl = 0.4") if not extra else text + "\n" + extra
        f.write_text(body)
        assert load_case(f).time.cfl == pytest.approx(cfl)
    for walls in ('[walls]\nslip = "free"\n', '[walls]\nmodel = "extrapolated"\n'):
        f = tmp_path / "db.toml"
        f.write_text(text + "\n" + walls)
        assert load_case(f).time.cfl == 0.25         # measured with the default walls only
    drop = load_case(ROOT / "cases" / "elliptic_drop.toml")      # a free surface, no walls
    assert drop.time.cfl == pytest.approx(1.0)
    f = tmp_path / "tg.toml"
    f.write_text((ROOT / "cases" / "taylor_green.toml").read_text() + '\n[model]\nregularisation = "none"\n')
    assert load_case(f).time.cfl == 0.25
    # the rule's omega dt: the leapfrog's frequency 2 arcsin(omega dt / 2) / dt within 10 %
    w = FAST_BAND_OMEGA_DT
    assert 2 * math.asin(w / 2) / w - 1 <= 0.10 < 2 * math.asin(1.05 * w / 2) / (1.05 * w) - 1
    # and the fast band measured on the lattice (benchmarks.stiffness) is inside the rule's
    for row in csv.DictReader(open(ROOT / "docs" / "accuracy" / "c1_stiffness.csv")):
        support = float(row["support"])
        assert float(row["C0_omega_dx_c"]) * bounded_cfl(support) <= FAST_BAND_OMEGA_DT
        assert float(row["C0_omega_dx_c"]) <= FAST_BAND / support
