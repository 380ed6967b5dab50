"""[[probe]] points (parsph/io/probes.py), the dry-wall rules of models/c0.py that make a
wall's pressure a fluid pressure: kernel interpolation exact where it must be, dry probes,
equal on 1 and 2 ranks, restart continuity, the wall targets; filtered targets in a
free-surface scene."""
import csv
import pathlib

import numpy as np
import pytest

from conftest import ROOT, TIGHT_CLOSURE, parsph

BUCHNER = ROOT / "cases" / "dam_break_buchner.toml"


class _Comm:
    rank, size = 0, 1

    def Allreduce(self, a, b):
        b[...] = a


def _lattice(n=12, dx=0.1, p=lambda x: 3.0 + 2.0 * x[:, 0] - x[:, 1], wall_below=0):
    from parsph.particles import Particles
    g = (np.stack(np.meshgrid(np.arange(n), np.arange(-wall_below, n), indexing="ij"), -1).reshape(-1, 2) + 0.5) * dx
    k = len(g)
    kind = (g[:, 1] < 0).astype(np.int32)
    return Particles(dim=2, n_owned=k, id=np.arange(k), kind=kind, mass=np.full(k, dx * dx),
                     position=g, velocity=np.tile([1.5, -0.5], (k, 1)), acceleration=np.zeros((k, 2)),
                     pressure=p(g), density=np.ones(k), volume=np.full(k, dx * dx),
                     target=np.full(k, np.nan), surface=np.zeros(k))


def _probes(points, walls=None, h=0.3):
    from parsph.core.kernels import get_kernel
    from parsph.io.probes import Probes
    return Probes(_Comm(), "/nonexistent", [f"q{i}" for i in range(len(points))], points,
                  get_kernel("wendland_c2"), h, (0.0, -1.0), (1.2, 1.2), (False, False), walls=walls)


def test_probe_reproduces_a_linear_field_in_the_bulk_and_reads_dry_as_zero():
    p = _lattice()
    pts = [[0.6, 0.6], [0.55, 0.62], [5.0, 5.0]]
    out = _probes(pts).sample(p)
    exact = 3.0 + 2.0 * np.array([0.6, 0.55]) - np.array([0.6, 0.62])
    # Shepard on a symmetric neighbourhood is exact for a linear field at the lattice site
    assert out[0, 0] == pytest.approx(exact[0], rel=1e-12)
    assert out[1, 0] == pytest.approx(exact[1], rel=2e-3)
    assert out[0, 1] == pytest.approx(1.0) and np.allclose(out[0, 2:], [1.5, -0.5])
    assert out[2].tolist() == [0.0, 0.0, 0.0, 0.0]        # dry: no particle within the support


def test_probe_on_a_wall_face_reads_the_fluid_unless_walls_are_asked_for():
    # wall particles at a pressure that is no fluid pressure (a level the wall carries)
    p = _lattice(wall_below=3, p=lambda x: np.where(x[:, 1] < 0, 100.0, 1.0))
    fluid_only, with_walls = _probes([[0.6, 0.0], [0.6, 0.0]], walls=[False, True]).sample(p)
    assert fluid_only[0] == pytest.approx(1.0)
    assert 0.4 < fluid_only[1] < 0.6                       # half the support is wall
    assert with_walls[0] > 40.0


def _buchner_case(tmp_path, steps_text=""):
    text = BUCHNER.read_text().replace("[[probe]]", '[[probe]]\nwalls = false', 1)
    text += '\n[[probe]]\nname = "floor"\nposition = [1.0, 0.0]\n' + steps_text
    f = tmp_path / "buchner.toml"
    f.write_text(text)
    return f


def _rows(path):
    with open(path) as f:
        return list(csv.reader(f))


def test_probes_equal_on_1_and_2_ranks_and_continue_bitwise_after_restart(tmp_path):
    case = _buchner_case(tmp_path)
    a, b = tmp_path / "a", tmp_path / "b"
    r = parsph(0, [str(case), "--out", str(a), "--steps", "30", "--checkpoint-every", "15", *TIGHT_CLOSURE], timeout=300)
    assert r.returncode == 0, r.stderr
    rows = _rows(a / "probes.csv")
    assert rows[0] == ["step", "t", "P1_p", "P1_wet", "P1_u", "P1_v", "floor_p", "floor_wet", "floor_u", "floor_v"]
    assert [int(x[0]) for x in rows[1:]] == list(range(31))
    floor = np.array([float(x[6]) for x in rows[1:]])
    # the floor under the released column: below rho0 g H (H = 1 m), the free face at x = 2 m
    # already unloads it (0.88 rho0 g H at the left wall, 0.48 at x = 1.6 m)
    assert 0.6 * 9810 < floor[0] < 0.9 * 9810
    assert all(float(x[2]) == 0.0 and float(x[3]) == 0.0 for x in rows[1:])     # P1 is dry
    r = parsph(2, [str(case), "--out", str(b), "--steps", "30", *TIGHT_CLOSURE], timeout=300)
    assert r.returncode == 0, r.stderr
    two = np.array([[float(v) for v in x] for x in _rows(b / "probes.csv")[1:]])
    one = np.array([[float(v) for v in x] for x in rows[1:]])
    # equal to the closure's tolerance (its sums run in another order on two ranks), not bitwise
    assert np.allclose(two, one, rtol=1e-8, atol=1e-6)
    # the dry floor ahead of the column holds no pressure level (docs/theory.md, "Walls away
    # from the water"): before the rule it drifted to 1.8 rho0 g H by T = 0.14
    from conftest import last_state
    st = last_state(a, keys=("position", "pressure", "kind"))
    ahead = (st["kind"] == 1) & (st["position"][:, 0] > 2.0 + 2 * 0.12 + 0.04) & (st["position"][:, 1] < 0)
    assert ahead.sum() > 150 and np.all(st["pressure"][ahead] == 0.0)
    ck = sorted((a / "checkpoints").glob("*.h5"))[0]
    r = parsph(0, [str(case), "--out", str(a), "--steps", "30", "--restart", str(ck), *TIGHT_CLOSURE], timeout=300)
    assert r.returncode == 0, r.stderr
    assert _rows(a / "probes.csv") == rows


@pytest.mark.validation
@pytest.mark.xfail(strict=True, reason="issue 17 target missed: wall particles next to the column's free corner "
                   "reach ~10 rho0 g H under the surge (docs/validation.md)")
def test_buchner_walls_stay_below_two_rho_g_h_before_the_surge_reaches_the_far_wall(tmp_path):
    """The issue-17 wall-pressure target, on the shipped case to T = 2.2."""
    import glob
    import h5py
    out = tmp_path / "o"
    text = BUCHNER.read_text().replace("t_end = 2.235", "t_end = 0.70").replace("every = 200", "every = 100")
    case = tmp_path / "b.toml"
    case.write_text(text)
    r = parsph(0, [str(case), "--out", str(out)], timeout=1200)
    assert r.returncode == 0, r.stderr
    worst = 0.0
    for f in sorted(g for g in glob.glob(str(out / "data" / "*.h5")) if "topology" not in g):
        with h5py.File(f) as d:
            wall = d["kind"][:] == 1
            worst = max(worst, float(d["pressure"][:][wall].max()) / 9810.0)
    assert worst < 2.0, worst


def test_filtered_targets_quiet_the_dam_break_pressure_without_moving_the_front(tmp_path):
    """The coarse dam break (10 x 20) to T = 2 with filter = 0 and 4 (the shipped value), on 2
    ranks: the particle-scale pressure noise falls by more than half, the surge front moves
    by less than 0.1 a, no wall pulls."""
    from parsph.studies.dambreak import compare, pressure_history
    text = (ROOT / "cases" / "dam_break_2d.toml").read_text()
    text = text.replace("spacing = 0.025", "spacing = 0.05").replace("-0.075", "-0.15").replace("2.575", "2.65")
    text = text.replace("t_end = 0.48 ", "t_end = 0.32 ").replace("every = 50", "every = 20")
    assert "filter = 4" in text
    noise, front = {}, {}
    for k in (0, 4):
        case = tmp_path / f"db{k}.toml"
        case.write_text(text.replace("filter = 4", f"filter = {k}"))
        r = parsph(2, [str(case), "--out", str(tmp_path / f"o{k}")], timeout=600)
        assert r.returncode == 0, r.stdout + r.stderr
        h = pressure_history(str(tmp_path / f"o{k}"), 1.0)
        noise[k] = h[:, 1].max()
        # the noise's surface / by-wall / bulk parts split its mean square
        assert np.allclose((h[:, 4:7] ** 2).sum(axis=1), h[:, 1] ** 2, rtol=1e-10, atol=1e-14)
        front[k] = compare(str(tmp_path / f"o{k}"), a=0.5)[1]
    print("noise", noise)
    assert noise[4] < 0.5 * noise[0]
    assert abs(front[4][1][-1] - front[0][1][-1]) < 0.1


@pytest.mark.mpi
def test_a_two_rank_restart_with_a_changed_probe_set_keeps_every_earlier_row(tmp_path):
    """The SIGTERM-then-restart path of a probe case, on 2 ranks (the probes' resume once read
    probes.csv on rank 0 only and only rank 1 sampled: MPI_ERR_TRUNCATE). Restarted with one
    probe removed and one added: the kept probe's rows are the first run's, the new probe's
    cells before the restart are empty, and the removed probe's rows survive beside."""
    text = (ROOT / "cases" / "dam_break_2d.toml").read_text()
    text = text.replace("spacing = 0.025", "spacing = 0.05").replace("-0.075", "-0.15").replace("2.575", "2.65")
    first = tmp_path / "db.toml"
    first.write_text(text + '\n[[probe]]\nname = "a"\nposition = [0.25, 0.1]\n'
                            '\n[[probe]]\nname = "b"\nposition = [0.1, 0.3]\n')
    out = tmp_path / "o"
    r = parsph(2, [str(first), "--out", str(out), "--steps", "20", "--checkpoint-every", "10"], timeout=300)
    assert r.returncode == 0, r.stderr
    before = _rows(out / "probes.csv")
    ck = sorted((out / "checkpoints").glob("*.h5"))[0]
    step = int(ck.stem.rsplit("_", 1)[1])
    first.write_text(text + '\n[[probe]]\nname = "a"\nposition = [0.25, 0.1]\n'
                            '\n[[probe]]\nname = "c"\nposition = [0.2, 0.2]\n')
    r = parsph(2, [str(first), "--out", str(out), "--steps", "20", "--restart", str(ck)], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "the probes changed since the checkpoint" in r.stdout
    after = _rows(out / "probes.csv")
    assert after[0][:2] == ["step", "t"] and after[0][2] == "a_p" and "c_p" in after[0] and "b_p" not in after[0]
    assert [int(x[0]) for x in after[1:]] == list(range(21))
    ia, ic = after[0].index("a_p"), after[0].index("c_p")
    for old, new in zip(before[1:step + 2], after[1:step + 2]):
        assert new[:ia + 4] == old[:ia + 4] and new[ic] == ""         # a's rows kept, c not sampled then
    assert all(x[ic] != "" for x in after[step + 2:])
    assert _rows(out / "probes.csv.before_restart") == before
