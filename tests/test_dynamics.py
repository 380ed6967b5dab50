"""Dynamics: momentum, energy (order 2, no drift), rank invariance with migration, rest, viscosity."""
import re
import csv

import numpy as np
import pytest

from conftest import ROOT, mpirun, parsph
from parsph.core.kernels import get_kernel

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
    # equal to the closure's tolerance: solved to its absolute floor (no relative stop)
    runs = {n: run(tmp_path, n, f"r{n}", "--n", 24, "--steps", 50, "--dt", 1e-3, "-pressure_volume_rtol", 0)
            for n in (1, 2, 3)}
    assert int(runs[3]["ranks_with_changed_ownership"]) > 0     # particles did migrate
    assert_same_state(runs)


@pytest.mark.mpi
def test_shifting_and_closure_damping_equal_on_1_and_3_ranks(tmp_path):
    """The shift (its gradients, its take-back) and the closure damping (it reads the last
    step's pressures of owned and ghost rows, carried by the particles) give the same state on
    1 and 3 ranks (2 ranks: test_equal_on_1_2_3_ranks_with_migration's layout)."""
    runs = {n: run(tmp_path, n, f"d{n}", "--n", 24, "--steps", 50, "--dt", 1e-3, "--shifting", 2, "--damping", 0.2,
                   "--disorder", 0.05, "-pressure_volume_rtol", 0) for n in (1, 3)}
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
    """Positions (periodic unit box), velocities and pressures of the runs on more ranks
    equal those of the 1-rank run to the solver tolerance."""
    for n in sorted(runs)[1:]:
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
    case.write_text(text + f'\n[model]\nclosure = "{closure}"\nregularisation = "none"\n[closure]\ntargets = "initial"\n')
    r = parsph(1, [str(case), "--out", str(tmp_path / "out"), "--steps", "30"], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "(initial closure)  newton=0" in r.stdout
    rows = list(csv.DictReader(open(tmp_path / "out" / "diagnostics.csv")))
    E = np.array([float(row["total"]) for row in rows])
    assert np.abs(E - E[0]).max() < 1e-4 * float(rows[0]["kinetic"])


@pytest.mark.parametrize("dim,support", [(2, 3.0), (2, 4.0), (3, 3.0)])
def test_viscous_stiffness_is_the_laminar_operators_largest_decay_rate(tmp_path, dim, support):
    """The viscous step bound's sigma_max (parsph.core.viscosity.stiffness) is what the laminar
    term does on the lattice: the checkerboard mode of the shortest waves decays at nu sigma
    (the symbol's value there), and power iteration on the operator finds no faster mode."""
    from mpi4py import MPI
    from parsph.core.viscosity import morris_acceleration, stiffness
    from parsph.testing import Setup, lattice_case
    n = 12 if dim == 2 else 8
    case = lattice_case(tmp_path, n=n, dim=dim, disorder=0.0, support=support)
    s = Setup(case, MPI.COMM_SELF)
    p, dx, nu = s.p, case.particles.spacing, 1e-3

    def rate(v_owned):
        v = np.zeros((p.n, dim))
        v[:s.n] = v_owned
        s.halo.update(v)
        return -morris_acceleration(s.pairs, s.pk, p.mass, p.density, v, nu, case.support_radius)

    sigma = stiffness(get_kernel(case.kernel.name), support, dim)
    v = np.random.default_rng(1).standard_normal((s.n, dim))
    for _ in range(200):
        w = rate(v)
        lam = float((w * v).sum() / (v * v).sum())
        v = w / np.linalg.norm(w)
    assert lam * dx * dx / nu == pytest.approx(sigma, rel=2e-2)


def test_a_body_force_along_a_periodic_axis_keeps_the_energy_across_wraps(tmp_path):
    """A uniform body force along the periodic x axis accelerates the whole box: E = E_k - sum
    m g.x of the unwrapped positions is conserved while every particle wraps round more than
    once (the wrapped potential jumps by M g L at each wrap: the energy guard read that as an
    instability), and a restart continues the diagnostics bitwise, the wraps' work included."""
    text = (ROOT / "cases" / "taylor_green.toml").read_text().replace("spacing = 0.03125", "spacing = 0.0625")
    text = text.replace('velocity = "taylor_green"', "velocity = [0.0, 0.0]").replace('pressure = "taylor_green"',
                                                                                      "pressure = 0.0")
    text = re.sub(r"(?m)^c = .*$", "c = 30.0\ngravity = [10.0, 0.0]", text)
    # the lattice start: a disordered one would release the closure's start-up energy to the damping
    text = text.replace("pressure = 0.0", "pressure = 0.0\ndisorder = 0.0")
    case = tmp_path / "fall.toml"
    case.write_text(text)
    out = tmp_path / "o"
    r = parsph(2, [str(case), "--out", str(out), "--t-end", "0.6", "--checkpoint-every", "200"], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    K = np.array([float(x["kinetic"]) for x in rows])
    E = np.array([float(x["total"]) for x in rows])
    px = np.array([float(x["px"]) for x in rows])
    assert px[-1] / 1.0 > 0.5 * 10.0 * 0.6            # M = 1 kg: every particle has fallen past x = L
    assert np.abs(E - E[0]).max() < 1e-6 * K[-1]
    ck = sorted((out / "checkpoints").glob("*.h5"))[0]
    before = (out / "diagnostics.csv").read_text().splitlines()
    r = parsph(2, [str(case), "--out", str(out), "--t-end", "0.6", "--restart", str(ck)], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    after = (out / "diagnostics.csv").read_text().splitlines()
    cut = lambda lines: [ln.rsplit(",", 1)[0] for ln in lines]        # the wall-time column apart
    assert cut(after) == cut(before)
