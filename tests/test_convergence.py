"""Convergence regression: the viscous Taylor-Green vortex as shipped must get more accurate
when a user pays for resolution, and keep the right decay (two-sided). The full tables
(25^2 to 100^2 to t = 2, every candidate) are docs/accuracy-convergence.md's, from
`python -m parsph.benchmarks.convergence`."""
import pathlib
import tomllib

import pytest

from parsph.case import find_case
from parsph.studies.study import run_point


def shipped(n, t_end=1.0, **knobs):
    base = tomllib.loads(pathlib.Path(find_case("taylor_green_re100")).read_text())
    return run_point(base, "taylor_green_re100", dict(knobs, resolution=n), 1, t_end, None)


@pytest.fixture(scope="module")
def rows():
    # one coarse run to t = 1 for the knobs' comparisons; 16^2 to 100^2 at t = 2 are
    # docs/accuracy-convergence.md's tables
    return {n: shipped(n) for n in (32,)}


@pytest.fixture(scope="module")
def to_t2():
    # the coarse end of the table (16^2 to 100^2 to t = 2: docs/accuracy-convergence.md, TG MATRIX)
    return {n: shipped(n, t_end=2.0) for n in (16, 32)}


def test_taylor_green_error_falls_with_resolution(to_t2):
    coarse, fine = to_t2[16], to_t2[32]
    assert coarse["status"] == 0 and fine["status"] == 0, (coarse.get("failure"), fine.get("failure"))
    assert fine["speed_L1"] < 0.6 * coarse["speed_L1"]
    assert fine["velocity_L2"] < 0.6 * coarse["velocity_L2"]
    assert fine["speed_L1"] < 0.02


def test_taylor_green_decay_is_right_in_both_directions(rows, to_t2):
    # E_k / E_k,exact at t = 1 and 2: a loss fails like a gain
    for r in (rows[32], to_t2[32]):
        assert 0.98 < r["ke_ratio"] < 1.02
    assert abs(to_t2[32]["ke_ratio"] - 1) <= abs(to_t2[16]["ke_ratio"] - 1) + 2e-3


def test_taylor_green_pressure_is_a_field_not_the_fast_band(rows):
    # the closure damping of the shipped case (docs/theory.md, "Closure damping"): without it
    # (at CFL 1) the pressure error is several times larger, the closure's undamped fast
    # oscillation (docs/accuracy-pressure.md)
    shipped_p = rows[32]["pressure_L2"]
    plain = shipped(32, damping=0.0, cfl=1.0)
    assert shipped_p < 0.6
    assert plain["pressure_L2"] > 2.5 * shipped_p
    assert rows[32]["speed_L1"] < plain["speed_L1"]      # and the velocity does not pay for it


def test_the_cfl_rule_keeps_the_damper_stable(rows):
    # CFL 2 would be beyond the damper's bound (docs/theory.md, "Closure damping"): the rule caps
    # dt at 0.9 of it, so CFL 2 makes the shipped CFL 1.5's steps and keeps the pressure; without
    # the cap the pressure error reached 100 (CFL 1.5 at 50^2, docs/accuracy-tradeoffs.md)
    wide = shipped(32, cfl=2.0)
    assert wide["status"] == 0 and wide["steps"] == rows[32]["steps"]
    assert wide["pressure_L2"] < 0.6


def test_fixed_dt_above_the_damping_limit_is_warned(tmp_path):
    from conftest import ROOT, parsph
    text = (ROOT / "cases" / "taylor_green_re100.toml").read_text().replace("t_end = 2.0", "dt = 0.02\nt_end = 2.0")
    case = tmp_path / "tg_dt.toml"
    case.write_text(text)
    r = parsph(1, [str(case), "--out", str(tmp_path / "o"), "--steps", "1"], timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    # h / c (sqrt(0.2^2 + 1/4) - 0.2) with h = 3.5 / 32, c = 3.5
    assert "closure damping's stability limit" in r.stderr and "0.0106 s" in r.stderr


def test_the_old_viscous_regularisation_is_a_floor():
    # eta = 0.1 h (the default before 2026-12-16) keeps 5.5 % of the decay rate at any
    # resolution: at 32^2 the flow then keeps too much energy (1.07 at t = 1)
    old = shipped(32, viscosity_eta=0.1)
    assert old["ke_ratio"] > 1.04


@pytest.mark.parametrize("beta", [0.1, 0.2, 0.5])
def test_damping_bound_is_the_scalar_models_edge(beta):
    """The damper's step rule (timestep.damping_limit) is the scalar model's stability edge
    at the band omega = 4 c/h: at the full bound the model is stable up to exactly 4 c/h,
    and the rule's 0.9 of it leaves a margin of under a tenth in omega (docs/theory.md,
    "The bound's margin"); the rule and the model's c dt / h agree."""
    import numpy as np
    from parsph.benchmarks.damping_edge import edge
    from parsph.timestep import damping_limit
    s, w, _ = edge(beta, 1.0)
    assert w == pytest.approx(4.0, abs=2e-3)
    assert s == pytest.approx(damping_limit(1.0, 1.0, beta, safety=1.0))
    s9, w9, lam = edge(beta, 0.9)
    assert 4.0 < w9 < 4.45 and lam < 1.0
    assert s9 == pytest.approx(damping_limit(1.0, 1.0, beta))
    assert np.isfinite(w9)


def test_energy_the_damping_puts_in_is_named_in_the_warning(tmp_path):
    """A fixed step above the damping's bound: the damper's residue in the pressure's budget
    rises, and the energy warning names the damping as the source (not the start's targets)
    before the guard stops the run."""
    import re
    from conftest import ROOT, parsph
    text = (ROOT / "cases" / "taylor_green.toml").read_text()
    text = re.sub(r"(?m)^spacing = .*$", "spacing = 0.03125", text).replace("[time]\n", "[time]\ndt = 0.0046\n", 1)
    case = tmp_path / "tg_dt.toml"
    case.write_text(text)
    r = parsph(1, [str(case), "--out", str(tmp_path / "o"), "--steps", "60", "--output-every", "1000"], timeout=180)
    assert "warning: at step" in r.stderr and "the closure damping put in" in r.stderr, r.stderr
    assert "targets the initial state does not meet" not in r.stderr
    assert r.returncode == 4 and "blow-up" in r.stderr


def test_band_of_ratio_inverts_the_scalar_models_root():
    """The damper's estimate of the band from the ratio r of successive increments is the
    scalar model's: the real root below -1 of an unstable (omega dt, gamma) gives omega dt back."""
    import numpy as np
    from parsph.terms.damping import band_of_ratio
    for w, g in ((2.1, 0.0), (1.5, 0.8), (1.0, 2.0)):
        a = w * w
        roots = np.roots([1.0, -(2.0 - a * (1.0 + g)), 1.0 - a * g])
        r = min(x.real for x in roots if abs(x.imag) < 1e-12)
        assert r < -1.0
        assert band_of_ratio(r, g) == pytest.approx(w, rel=1e-10)


def test_a_band_faster_than_the_bound_assumes_is_measured_and_the_step_lowered(tmp_path, monkeypatch, capsys):
    """The damping's bound assumes the fast band at FAST_BAND c/h; made to assume too slow a band
    (2.5 c/h, so that the CFL rule's step at cfl 2 is unstable for the lattice's ~4 c/h), the damper sees
    the growing alternating mode in its pressure increments, raises the band to what the scalar
    model gives for it and the step falls below the bound for it: the run then loses energy, as
    a damped run does, instead of gaining it (docs/theory.md, "The band the run measures")."""
    import re
    import numpy as np
    from mpi4py import MPI
    import parsph.terms.damping as damping
    from conftest import ROOT
    from parsph.case.loader import load_case
    from parsph.diagnostics import energies
    from parsph.run import assemble
    monkeypatch.setattr(damping, "FAST_BAND", 2.5)
    text = (ROOT / "cases" / "taylor_green.toml").read_text()
    text = re.sub(r"(?m)^spacing = .*$", "spacing = 0.0625", text).replace("[time]\n", "[time]\ncfl = 2.0\n", 1)
    (tmp_path / "sheet.toml").write_text(text)
    case = load_case(tmp_path / "sheet.toml").replace(**{"output.directory": str(tmp_path / "out")})
    E = []
    run = assemble(case, MPI.COMM_SELF, n_steps=80, output=False,
                   callbacks=[lambda sim: E.append(sum(energies(MPI.COMM_SELF, sim)))])
    run.execute()
    damper = run.sim.model.damping
    assert damper.band > 2.9
    assert "the closure's fast band reaches" in capsys.readouterr().err
    E = np.array(E)
    # without the watch the energy rises by a few per cent of E_k(0) in the first steps
    assert run.sim.step == 80 and E.max() - E[0] < 0.005 * E[0] and np.all(np.diff(E[-20:]) < 0)


def test_a_raised_band_survives_a_restart_bitwise(tmp_path, monkeypatch):
    """The band the damper raised and its last increments are carried by a checkpoint: the
    run restarted after the raise ends where the uninterrupted one does, byte for byte."""
    import re
    import glob
    from mpi4py import MPI
    import parsph.terms.damping as damping
    from conftest import ROOT
    from parsph.case.loader import load_case
    from parsph.run import assemble
    monkeypatch.setattr(damping, "FAST_BAND", 2.5)
    text = (ROOT / "cases" / "taylor_green.toml").read_text()
    text = re.sub(r"(?m)^spacing = .*$", "spacing = 0.0625", text).replace("[time]\n", "[time]\ncfl = 2.0\n", 1)
    text += "\n[checkpoint]\nevery = 7\nkeep = 10\n"
    (tmp_path / "sheet.toml").write_text(text)
    case = load_case(tmp_path / "sheet.toml").replace(**{"output.directory": str(tmp_path / "out")})
    full = assemble(case, MPI.COMM_SELF, n_steps=30)
    full.execute()
    band, end = full.sim.model.damping.band, full.sim.particles.position.copy()
    assert band > 2.5
    first = sorted(glob.glob(str(tmp_path / "out" / "checkpoints" / "*.h5")))[0]
    import h5py
    with h5py.File(first) as f:
        assert f["damping_band"][0] > 2.5                                # raised before the checkpoint
    again = assemble(case, MPI.COMM_SELF, n_steps=30, restart=first)
    again.execute()
    assert again.sim.model.damping.band == band
    assert again.sim.particles.position.tobytes() == end.tobytes()
