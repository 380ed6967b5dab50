"""Dynamics: momentum, energy (order 2, no drift), rank invariance with migration, rest, viscosity."""
import numpy as np
import pytest

from conftest import ROOT, mpirun

SCRIPT = str(ROOT / "tests" / "mpi" / "check_dynamics.py")


def run(tmp_path, n_ranks, name, *args):
    out = tmp_path / f"{name}.npz"
    r = mpirun(n_ranks, [SCRIPT, str(out)] + [str(a) for a in args], timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    print(r.stdout.strip())
    return np.load(out)


def test_momentum_conserved_over_200_steps(tmp_path):
    d = run(tmp_path, 1, "mom", "--n", 16, "--steps", 200, "--disorder", 0.1)
    scale = np.abs(d["v"]).sum() * (1 / 16) ** 2
    for k in ("h_px", "h_py"):
        assert np.abs(d[k] - d[k][0]).max() < 1e-13 * scale


def test_energy_error_is_second_order(tmp_path):
    """Taylor-Green at 32^2 to t = 0.2: max |E - E0| at dt, dt/2, dt/4."""
    errs = []
    for dt, steps in ((2e-3, 100), (1e-3, 200), (5e-4, 400)):
        d = run(tmp_path, 1, f"e{steps}", "--n", 32, "--steps", steps, "--dt", dt)
        errs.append(np.abs(d["h_total"] - d["h_total"][0]).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    print("energy errors", errs, "orders", orders)
    assert np.all(np.abs(orders - 2) <= 0.2), (errs, orders)


def test_midpoint_energy_error_is_second_order(tmp_path):
    errs = []
    for dt, steps in ((4e-3, 25), (2e-3, 50)):
        d = run(tmp_path, 1, f"m{steps}", "--n", 16, "--steps", steps, "--dt", dt, "--integrator", "midpoint")
        errs.append(np.abs(d["h_total"] - d["h_total"][0]).max())
        assert 1 <= int(d["inner_iterations"]) <= 30
    order = np.log2(errs[0] / errs[1])
    print("midpoint energy errors", errs, "order", order)
    assert abs(order - 2) <= 0.3


def test_no_energy_drift_over_2000_steps(tmp_path):
    """The energy error of the symplectic step oscillates: bounded (a loss fails like a gain)
    and without a trend. The trend is the least-squares slope of E - E0 over the steps times
    their number: a linear drift makes it equal to max |E - E0| (ratio 1), in either
    direction; measured 0.19 here (a slow loss of 2e-5 J over 2000 steps against an
    oscillation of 1.0e-4 J, E_k(0) = 0.25 J)."""
    d = run(tmp_path, 1, "drift", "--n", 16, "--steps", 2000, "--dt", 1e-3)
    dE = d["h_total"] - d["h_total"][0]
    n = np.arange(len(dE))
    trend = np.polyfit(n, dE, 1)[0] * len(dE)
    print(f"max |E - E0| {np.abs(dE).max():.3e} J, fitted trend over the run {trend:+.3e} J")
    assert np.abs(dE).max() < 1e-3 * d["h_kinetic"][0]
    assert abs(trend) < 0.5 * np.abs(dE).max()


@pytest.mark.mpi
def test_equal_on_1_2_3_ranks_with_migration(tmp_path):
    runs = {n: run(tmp_path, n, f"r{n}", "--n", 24, "--steps", 50, "--dt", 1e-3) for n in (1, 2, 3)}
    assert int(runs[3]["ranks_with_changed_ownership"]) > 0     # particles did migrate
    assert_same_state(runs)


@pytest.mark.mpi
def test_shifting_equal_on_1_2_3_ranks(tmp_path):
    runs = {n: run(tmp_path, n, f"s{n}", "--n", 24, "--steps", 50, "--dt", 1e-3, "--shifting", 2) for n in (1, 2, 3)}
    assert_same_state(runs)


@pytest.mark.mpi
def test_closure_damping_equal_on_1_2_3_ranks(tmp_path):
    # the damper reads the last step's pressures of owned and ghost rows: carried by the particles
    runs = {n: run(tmp_path, n, f"d{n}", "--n", 24, "--steps", 50, "--dt", 1e-3, "--shifting", 2, "--damping", 0.2,
                   "--disorder", 0.05) for n in (1, 2, 3)}
    assert_same_state(runs)


def test_closure_damping_only_dissipates(tmp_path):
    """The damper takes energy out of the fast band and never puts it in: with it the energy
    falls (by more than the symplectic oscillation of the undamped run, so a damper that does
    nothing fails) and never rises above E0 by more than that oscillation; the loss stays a
    small part of E_k (measured: see the print)."""
    plain = run(tmp_path, 1, "undamped", "--n", 16, "--steps", 300, "--dt", 1e-3, "--disorder", 0.05)
    damped = run(tmp_path, 1, "damped", "--n", 16, "--steps", 300, "--dt", 1e-3, "--disorder", 0.05,
                 "--damping", 0.2)
    wobble = np.abs(plain["h_total"] - plain["h_total"][0]).max()
    dE = damped["h_total"] - damped["h_total"][0]
    steps = np.diff(damped["h_total"])
    print(f"undamped max |E - E0| {wobble:.3e} J; damped E_end - E0 {dE[-1]:+.3e} J, max rise per step "
          f"{steps.max():+.3e} J, E_k(0) {damped['h_kinetic'][0]:.3e} J")
    assert dE.max() <= wobble
    assert dE[-1] < -10 * wobble
    assert -dE[-1] < 0.05 * damped["h_kinetic"][0]


def assert_same_state(runs):
    """Positions (periodic unit box), velocities and pressures of the 2- and 3-rank runs
    equal those of the 1-rank run to the solver tolerance."""
    for n in (2, 3):
        a, b = runs[1], runs[n]
        assert np.array_equal(a["id"], b["id"])
        dx = (a["x"] - b["x"] + 0.5) % 1.0 - 0.5
        assert np.abs(dx).max() < 1e-9
        assert np.abs(a["v"] - b["v"]).max() < 1e-8
        assert np.abs(a["p"] - b["p"]).max() < 1e-7 * np.abs(a["p"]).max()


def test_uniform_lattice_at_rest_stays_at_rest(tmp_path):
    d = run(tmp_path, 2, "rest", "--n", 16, "--steps", 20, "--field", "zero")
    c, dx = 10.0, 1 / 16
    scale = c * c / dx                      # acceleration scale of the model
    assert np.abs(d["a"]).max() < 1e-12 * scale
    assert np.abs(d["v"]).max() < 1e-12 * c


@pytest.mark.parametrize("closure", ["C0", "C1"])
def test_initial_targets_in_a_periodic_scene(tmp_path, closure):
    """[closure] targets = "initial" with every particle's target fixed in a periodic box:
    the targets are scaled to sum m/rho each step (the closure's solvability; before, step 1
    failed with an inconsistent system), the initial state is an exact solution of the
    model's own closure (C1 targets from C1 volumes: 0 Newton iterations at step 0), and the
    energy is conserved."""
    import csv
    from conftest import parsph
    text = (ROOT / "cases" / "taylor_green.toml").read_text().replace("spacing = 0.03125", "spacing = 0.0625")
    case = tmp_path / "tg_initial.toml"
    case.write_text(text + f'\n[model]\nclosure = "{closure}"\n[closure]\ntargets = "initial"\n')
    r = parsph(1, [str(case), "--out", str(tmp_path / "out"), "--steps", "30"], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "(initial closure)  newton=0" in r.stdout
    rows = list(csv.DictReader(open(tmp_path / "out" / "diagnostics.csv")))
    E = np.array([float(row["total"]) for row in rows])
    assert np.abs(E - E[0]).max() < 1e-4 * float(rows[0]["kinetic"])
