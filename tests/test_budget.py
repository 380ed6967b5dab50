"""The energy budget (parsph.budget; docs/theory.md, "Energy budget"): the terms' works add up
to the change of the kinetic energy to round-off, the conservative terms' works are minus
their energy changes to the time integration's second-order error, and what is left (the
budget) is bounded in both directions and falls as dt^2."""
import re
import csv

import numpy as np
import pytest

from conftest import ROOT, parsph
from parsph.budget import EnergyBudget


def test_kicks_split_the_kinetic_energy_exactly_and_drag_work_is_its_dissipation():
    """A particle on a spring with linear drag, by kick-drift-kick: the spring's work plus the
    drag's is the change of E_k to round-off; the spring's is minus its energy change up to
    O(dt^2); the drag's is -int gamma v^2 dt."""
    k, gamma, m = 4.0, 0.3, 2.0
    out = {}
    for dt in (1e-2, 5e-3):
        x, v = 1.0, 0.0
        budget = EnergyBudget()

        def evaluate(x, v):
            a_s, a_d = -k * x / m, -gamma * v / m
            a = a_s + a_d
            budget.dots = {"spring": [m * v * a_s, m * a * a_s], "drag": [m * v * a_d, m * a * a_d]}
            budget.work.setdefault("spring", 0.0)
            budget.work.setdefault("drag", 0.0)
            return a
        a = evaluate(x, v)
        K0, U0, dissipated = 0.5 * m * v * v, 0.5 * k * x * x, 0.0
        for _ in range(int(round(2.0 / dt))):
            budget.kick(0.5 * dt)
            v_old = v
            v += 0.5 * dt * a
            x += dt * v
            a = evaluate(x, v)     # the drag reads the half-step velocity, as the dots do
            budget.kick(0.5 * dt)
            v += 0.5 * dt * a
            dissipated += gamma * 0.25 * (v_old + v) ** 2 * dt
        K, U = 0.5 * m * v * v, 0.5 * k * x * x
        assert budget.work["spring"] + budget.work["drag"] == pytest.approx(K - K0, abs=1e-14)
        assert budget.work["drag"] == pytest.approx(-dissipated, rel=1e-3)
        out[dt] = abs(budget.work["spring"] + U - U0)
    assert 3.5 < out[1e-2] / out[5e-3] < 4.5, out


def rows_of(out):
    return list(csv.DictReader(open(out / "diagnostics.csv")))


def run_case(tmp_path, name, text, *args, ranks=2):
    case = tmp_path / f"{name}.toml"
    case.write_text(text)
    out = tmp_path / name
    r = parsph(ranks, [str(case), "--out", str(out), *args], timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    return rows_of(out)


def tg(spacing="0.0625", extra=""):
    """The inviscid Taylor-Green case as the plain Lagrangian model (a term a test adds is its only
    departure)."""
    text = (ROOT / "cases" / "taylor_green.toml").read_text().replace("spacing = 0.03125", f"spacing = {spacing}")
    return re.sub(r"(?m)^c = .*$", lambda m: "c = 10.0" + extra, text) + '\n[model]\nregularisation = "none"\n'


def test_viscous_budget_closes_to_second_order(tmp_path):
    """Viscous Taylor-Green (16^2, nu = 0.01) to t = 0.2 at dt and dt/2: the works add up to
    the change of E_k; the viscosity takes out what the flow loses; the budget is second
    order in dt and far below the viscous work, in either direction."""
    res = {}
    for dt in (4e-3, 2e-3):
        text = tg(extra="\nviscosity = 0.01").replace("t_end = 3.0", f"t_end = 0.2\ndt = {dt}")
        rows = run_case(tmp_path, f"v{int(dt * 1e4)}", text)
        r0, r1 = rows[0], rows[-1]
        works = {k[5:]: float(v) for k, v in r1.items() if k.startswith("work_")}
        assert set(works) == {"pressure", "viscosity"}
        dK = float(r1["kinetic"]) - float(r0["kinetic"])
        assert sum(works.values()) == pytest.approx(dK, abs=1e-12 * abs(works["viscosity"]))
        assert float(r1["energy_pressure"]) == float(r1["potential"])
        assert -works["viscosity"] == pytest.approx(-dK, rel=0.05)
        res[dt] = max(abs(float(r["budget"])) for r in rows)
        assert res[dt] < 1e-3 * abs(works["viscosity"])
    order = np.log2(res[4e-3] / res[2e-3])
    print("max |budget|", res, "order", order)
    assert 1.7 < order < 2.3


def test_walls_gravity_and_repulsion_keep_the_split(tmp_path):
    """A coarse dam break with viscosity and wall repulsion: each term's work is reported, they
    add up to the change of E_k, the conservative terms' energies add up to the potential,
    and gravity's work is minus its energy change to the step's error."""
    text = (ROOT / "cases" / "dam_break_2d.toml").read_text().replace("spacing = 0.025", "spacing = 0.05")
    text = text.replace("artificial_viscosity = 0.1", "artificial_viscosity = 0.1\nviscosity = 1e-3")
    text = text.replace("t_end = 0.48", "t_end = 0.05") + "\n[wall_repulsion]\nstrength = 0.01\n"
    rows = run_case(tmp_path, "db", text)
    r0, r1 = rows[0], rows[-1]
    works = {k[5:]: float(v) for k, v in r1.items() if k.startswith("work_")}
    assert works.pop("outflow") == works.pop("outflow_cut") == 0.0      # the tank's top is open; nothing left
    # the held rows' power (the free surface's rows, dry walls) and the filtered targets': energy,
    # not forces on the fluid
    held = works.pop("free_surface") + works.pop("dry_walls") + works.pop("filtered_targets")
    assert set(works) == {"pressure", "gravity", "viscosity", "artificial_viscosity", "wall_repulsion"}
    dK = float(r1["kinetic"]) - float(r0["kinetic"])
    assert sum(works.values()) == pytest.approx(dK, abs=1e-11 * works["gravity"])
    energies = [k for k in r1 if k.startswith("energy_")]
    assert set(energies) == {"energy_pressure", "energy_gravity", "energy_wall_repulsion"}
    for r in (r0, r1):
        assert sum(float(r[k]) for k in energies) == pytest.approx(float(r["potential"]), abs=1e-9 * works["gravity"])
    dUg = float(r1["energy_gravity"]) - float(r0["energy_gravity"])
    assert works["gravity"] > 0
    assert works["gravity"] + dUg == pytest.approx(0.0, abs=1e-3 * works["gravity"])
    assert works["viscosity"] < 0 and works["artificial_viscosity"] < 0
    # with those counted the budget closes to the step's error, against what gravity put in
    assert held != 0.0
    assert max(abs(float(r["budget"])) for r in rows) <= 2e-3 * works["gravity"]
    # the same on one rank: every energy and work is summed over ranks once (a free surface's
    # sum p V0 included), to the closure's tolerance
    one = run_case(tmp_path, "db1", text, "--steps", "20", ranks=1)
    for r1_, r2_ in zip(one, rows[:21]):
        for k in ("potential", "energy_pressure", "energy_gravity", "work_pressure", "budget"):
            assert float(r1_[k]) == pytest.approx(float(r2_[k]), rel=1e-6, abs=1e-6 * works["gravity"]), k


@pytest.fixture(scope="module")
def shifted(tmp_path_factory):
    """Inviscid Taylor-Green from a disordered lattice, 32^2 to t = 0.05 on 2 ranks, with each
    shift energy rule: {rule: diagnostics rows}."""
    tmp = tmp_path_factory.mktemp("shift")
    text = tg(spacing="0.03125").replace("t_end = 3.0", "t_end = 0.05")
    text = text.replace('pressure = "taylor_green"', 'pressure = "taylor_green"\ndisorder = 0.05')
    return {energy: run_case(tmp, energy, text + f'\n[shifting]\ncoefficient = 1.0\nenergy = "{energy}"\n')
            for energy in ("neutral", "free", "conserving")}


def test_shifting_budget_accounts_for_the_shift(shifted):
    """Inviscid Taylor-Green from a disordered lattice with the free shift: the shift's energy
    (the drift's kinetic change and its first-order potential change) takes up nearly all of
    what the conservative terms do not explain."""
    rows = shifted["free"]
    r0, r1 = rows[0], rows[-1]
    unexplained = float(r1["kinetic"]) + float(r1["potential"]) - float(r0["total"])
    shift = float(r1["work_shifting"])
    print(f"E - E0 {unexplained:.3e} J, shifting's energy {shift:.3e} J, budget {float(r1['budget']):.3e} J")
    assert abs(shift) > 0.5 * abs(unexplained)
    assert abs(float(r1["budget"])) < 0.1 * abs(unexplained)


def test_the_neutral_shift_puts_no_energy_in_and_keeps_the_momentum(shifted):
    """The same flow with the one-sided shift (energy = "neutral"): its energy column never
    rises (what a drift put in is taken back from the fluid's fluctuation in that drift), the
    free shift's does on this flow, and the momentum stays at zero."""
    rows = dict(shifted)
    K0 = float(rows["neutral"][0]["kinetic"])
    kept = np.array([float(r["work_shifting"]) for r in rows["conserving"]])
    print(f"conserving: the shift's energy stays within {np.abs(kept).max():.1e} J")
    assert np.abs(kept).max() <= 1e-12 * K0            # neither in nor out (the default)
    rows.pop("conserving")
    w = np.array([float(r["work_shifting"]) for r in rows["neutral"]])
    free = np.array([float(r["work_shifting"]) for r in rows["free"]])
    print(f"neutral: shift's energy {w[-1]:.3e} J, largest rise {np.diff(w).max():.1e}; free: {free[-1]:.3e} J "
          f"(largest rise {np.diff(free).max():.1e})")
    assert np.diff(w).max() <= 1e-12 * K0 and np.diff(free).max() > 1e-6 * K0
    # the rescaling keeps the mean velocity: the momentum moves as the free shift's does (its
    # velocity correction is not antisymmetric), no more
    drift = {e: np.abs(np.array([[float(r["px"]), float(r["py"])] for r in rows[e]]) - [
        float(rows[e][0]["px"]), float(rows[e][0]["py"])]).max() for e in rows}
    print(f"momentum drift: neutral {drift['neutral']:.2e}, free {drift['free']:.2e} kg m/s")
    assert drift["neutral"] <= 2 * drift["free"] + 1e-12
