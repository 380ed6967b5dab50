"""Tolerance presets: --tolerances sets the time step and the solver tolerances together; the
case file and the command line override each (docs/accuracy-tradeoffs.md, "Tolerance presets")."""
import csv
import json

import pytest

from conftest import ROOT, parsph
from parsph.case import load_case
from parsph.case.tolerances import PRESETS


PLAIN = (ROOT / "cases" / "taylor_green.toml").read_text() + '\n[model]\nregularisation = "none"\n'


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_preset_fills_the_keys_the_case_does_not_set(tmp_path, name):
    path = tmp_path / "tg.toml"
    path.write_text(PLAIN)
    plain = load_case(path)
    case = load_case(path, tolerances=name)
    assert plain.time.cfl == 0.25 and plain.tolerances is None and plain.preset == ()
    assert case.time.cfl == PRESETS[name][("time", "cfl")]
    assert case.closure.petsc == PRESETS[name].get(("closure", "petsc"), {})
    assert case.tolerances == name and f"time.cfl = {case.time.cfl}" in case.preset
    # the standard regularisation's step (the damping's bound) is not a preset's to change:
    # its solver tolerances apply, its CFL does not
    std = load_case(ROOT / "cases" / "taylor_green.toml", tolerances=name)
    assert std.time.cfl == 1.5 and not any(line.startswith("time.cfl") for line in std.preset)
    assert std.closure.petsc == case.closure.petsc


def test_case_file_keys_win_over_the_preset(tmp_path):
    text = PLAIN.replace("[time]", "[time]\ncfl = 0.3") + "\n[closure]\npetsc = { ksp_rtol = 1e-9 }\n"
    path = tmp_path / "tg.toml"
    path.write_text(text)
    case = load_case(path, tolerances="loose")
    assert case.time.cfl == 0.3
    assert case.closure.petsc == {"ksp_rtol": 1e-9, "volume_tol": 1e-8, "pc_setup_every": 30}
    assert case.preset == ("closure.petsc.volume_tol = 1e-08", "closure.petsc.pc_setup_every = 30")


def test_tolerances_on_the_command_line_and_petsc_options_win(tmp_path):
    """loose: CFL 0.75 sets dt = 0.75 dx / (c + |v|max); -pressure_ksp_rtol on the command line wins
    over the preset's; run.json records what the preset set."""
    out = tmp_path / "o"
    (tmp_path / "taylor_green.toml").write_text(PLAIN)
    r = parsph(0, [str(tmp_path / "taylor_green.toml"), "--tolerances", "loose", "--steps", "3", "--out", str(out),
                   "-pressure_ksp_rtol", "1e-6"])
    assert r.returncode == 0, r.stderr
    assert 'tolerances "loose": time.cfl = 0.75' in r.stdout
    info = json.loads((out / "run.json").read_text())
    assert info["tolerances"] == "loose" and "time.cfl = 0.75" in info["tolerances_set"]
    assert info["petsc_options"]["pressure_ksp_rtol"] == "1e-6"
    assert info["petsc_options"]["pressure_pc_setup_every"] == "30"
    dt = float(next(csv.DictReader(open(out / "diagnostics.csv")))["dt"])
    assert dt == pytest.approx(0.75 * (1 / 32) / (10.0 + 1.0), rel=2e-2)


def test_unknown_preset_is_refused(tmp_path):
    r = parsph(0, ["taylor_green", "--tolerances", "fastest", "--out", str(tmp_path / "o")])
    assert r.returncode == 2 and "--tolerances" in r.stderr and "tight" in r.stderr
    assert not (tmp_path / "o").exists()
