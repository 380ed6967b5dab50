"""Bounded scenes: walls, gravity, free surface (the hydrostatic tank)."""
import glob

import h5py
import numpy as np
import pytest

from conftest import ROOT, TIGHT_CLOSURE, parsph
from parsph.case import find_case, load_case
from parsph.core import c0
from parsph.core.kernels import get_kernel
from parsph.core.neighbours import find_pairs
from parsph.models.c0 import divergence_of_position, surface_weight


def last_step(out):
    files = sorted(f for f in glob.glob(str(out / "data" / "*.h5")) if "topology" not in f)
    with h5py.File(files[-1]) as f:
        return {k: f[k][:] for k in f} | {"t": f.attrs["time"]}, len(files)


def test_free_surface_detection_marks_the_outer_layer():
    """A 20 x 20 block alone: the outer ring has div r ~ 1.4 (weight > 0.5), the corners
    less; every particle one layer in or deeper has weight 0."""
    n, dx = 20, 0.05
    g = (np.arange(n) + 0.5) * dx
    X, Y = np.meshgrid(g, g, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel()], 1)
    m = np.full(len(x), dx * dx)
    pairs = find_pairs(x, len(x), 3 * dx)
    pk = c0.kernel_on_pairs(pairs, get_kernel("wendland_c2"), 3 * dx, 2)
    rho = c0.density(pairs, pk, m)
    s = surface_weight(divergence_of_position(pairs, pk, m, rho), 1.5, 0.4)
    layer = np.rint(np.minimum.reduce([X.ravel(), Y.ravel(), 1 - X.ravel(), 1 - Y.ravel()]) / dx - 0.5)
    assert np.all(s[layer == 0] > 0.5), s[layer == 0].min()
    assert np.all(s[layer >= 1] == 0.0)


def _hydrostatic_error(d, rho0=1000.0, g=9.81, H=1.0):
    fl = d["kind"] == 0
    y, p = d["position"][fl, 1], d["pressure"][fl]
    exact = rho0 * g * (H - y)
    bulk = y < 0.7 * H
    return np.sqrt(((p - exact)[bulk] ** 2).mean()) / exact[bulk].mean()


@pytest.fixture(scope="module")
def tank(tmp_path_factory):
    """The hydrostatic case run for 0.5 s on 2 ranks (twenty times the acoustic transit of
    the column): its output directory."""
    out = tmp_path_factory.mktemp("tank") / "hs"
    r = parsph(2, ["hydrostatic", "--t-end", "0.5", "--out", str(out), "--output-every", "500"], timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    return out


def test_hydrostatic_tank(tank):
    """20 x 20 water column, 0.5 s: bulk pressure within 3 % of rho0 g (H - y) (measured
    2.4 %), the free surface does not drift (< 0.1 dx), no particle crosses a wall or
    leaves the tank, counts and kinds unchanged."""
    case = load_case(find_case("hydrostatic"))
    d, _ = last_step(tank)
    fl = d["kind"] == 0
    assert fl.sum() == 400 and len(d["id"]) == 646
    x = d["position"][fl]
    dx = case.particles.spacing
    assert x[:, 0].min() > 0.0 and x[:, 0].max() < 1.0 and x[:, 1].min() > 0.0   # inside the walls
    assert abs(x[:, 1].max() - (1.0 - dx / 2)) < 0.1 * dx                       # surface at rest
    err = _hydrostatic_error(d)
    print("hydrostatic bulk pressure error", err)
    assert err < 0.03
    assert d["surface"][fl].max() > 0.5
    # walls: dry (flag 1, p = 0) only above the water, never pulling
    wall, yw = ~fl, d["position"][:, 1]
    assert np.all(d["surface"][wall & (yw < 0.9)] == 0)
    assert d["pressure"][wall].min() >= -1e-2     # Pa: the active set's tolerance, 1e-8 rho0 c^2


@pytest.mark.paraview
def test_paraview_opens_walls_and_surface(tank, pvpython, tmp_path):
    from conftest import run
    from test_output import PV_SCRIPT
    script = tmp_path / "pv.py"
    script.write_text(PV_SCRIPT)
    r = run([pvpython, str(script), str(tank / "hydrostatic.xdmf")], timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    steps = [line.split() for line in r.stdout.splitlines() if line.startswith("STEP")]
    assert len(steps) >= 2
    for st in steps:
        assert int(st[2]) == 646
        assert st[3] == "acceleration,density,id,kind,mass,pressure,surface,velocity,volume"


@pytest.mark.mpi
def test_hydrostatic_equal_on_1_and_2_ranks(tmp_path):
    runs = []
    for n in (1, 2):
        out = tmp_path / f"r{n}"
        r = parsph(n, ["hydrostatic", "--steps", "60", "--out", str(out), "--output-every", "60", *TIGHT_CLOSURE], timeout=600)
        assert r.returncode == 0, r.stdout + r.stderr
        runs.append(last_step(out)[0])
    a, b = runs
    assert np.array_equal(a["id"], b["id"])
    assert np.abs(a["position"] - b["position"]).max() < 1e-10
    assert np.abs(a["pressure"] - b["pressure"]).max() < 1e-6 * np.abs(a["pressure"]).max()


def test_wall_case_errors(tmp_path):
    from parsph.errors import CaseError
    base = (ROOT / "cases" / "hydrostatic.toml").read_text()
    bad = base.replace('[[wall]]          # floor, under the whole tank\nlower = [-0.15, -0.15]',
                       '[[wall]]          # floor, under the whole tank\nlower = [-0.15, -0.10]').replace(
        "upper = [1.15, 0.0]", "upper = [1.15, 0.05]")
    p = tmp_path / "bad.toml"
    p.write_text(bad)
    with pytest.raises(CaseError, match="overlaps fluid#1"):
        load_case(p)
    p.write_text(base.replace("gravity = [0.0, -9.81]", ""))
    with pytest.raises(CaseError, match="needs \\[physics\\] gravity"):
        load_case(p)


def test_dam_break_front_within_band_of_experiments(tmp_path):
    """10 x 20 particles to T = t sqrt(2g/a) = 1.5: the surge front within 0.25 a of
    Martin & Moyce (1952) and Koshizuka & Oka (1996) at every data point (measured max
    0.16), counts unchanged, nobody through any wall (without the wall repulsion the top
    corner particle crept 0.27 dx into the left wall here, 0.45 dx at 20 x 40), no wall
    pressure below 0 (dry walls)."""
    from parsph.studies.dambreak import compare
    text = (ROOT / "cases" / "dam_break_2d.toml").read_text()
    text = text.replace("spacing = 0.025", "spacing = 0.05").replace("-0.075", "-0.15").replace("2.575", "2.65")
    text = text.replace("t_end = 0.48 ", "t_end = 0.24 ").replace("every = 50", "every = 20")
    case = tmp_path / "dam_break_coarse.toml"
    case.write_text(text)
    out = tmp_path / "db"
    r = parsph(2, [str(case), "--out", str(out)], timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    rows, (T, Z) = compare(str(out), a=0.5)
    assert T[-1] >= 1.49 and len(rows) >= 6
    worst = max(abs(zp - zd) for _, _, zd, zp in rows)
    print("dam-break front: max |Z - Z_data|", worst)
    assert worst < 0.25
    d, _ = last_step(out)
    fl = d["kind"] == 0
    x = d["position"][fl]
    assert fl.sum() == 200
    assert x[:, 0].max() < 2.5 and x[:, 1].min() > 0.0
    assert x[:, 0].min() > 0.0
    # dry walls: no wall pulls (without them the left wall reached -50 kPa and held fluid)
    assert d["pressure"][~fl].min() >= -1e-2 and d["surface"][~fl].max() == 1.0     # Pa: 1e-8 rho0 c^2


def test_refined_hydrostatic_tank_with_thick_walls_holds(tmp_path):
    """cases/hydrostatic.toml at dx = 0.025 m (2 ranks) keeps its 0.15 m walls (six layers, two support
    radii): the dry walls are the same on the left and the right wall (mirror images), and the
    bulk pressure error stays below 3 % over 0.1 s. Before the dry-wall reach ignored pairs at
    r = h to round-off, the right wall's outer layer was a free row and the error reached 50-120 %."""
    from parsph.benchmarks.hydrostatic import bulk_error
    text = (ROOT / "cases" / "hydrostatic.toml").read_text().replace("spacing = 0.05", "spacing = 0.025")
    case = tmp_path / "hydrostatic.toml"
    case.write_text(text)
    out = tmp_path / "o"
    r = parsph(2, [str(case), "--out", str(out), "--t-end", "0.1", "--output-every", "200"], timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    files = sorted(f for f in glob.glob(str(out / "data" / "*.h5")) if "topology" not in f)
    with h5py.File(files[0]) as f:
        x, kind, dry = f["position"][:], f["kind"][:], f["surface"][:]
    side = (kind != 0) & (x[:, 1] > 0.0) & (x[:, 1] < 0.9)        # side walls below the water line
    left = {(round(-xx[0], 6), round(xx[1], 6)): s for xx, s in zip(x[side], dry[side]) if xx[0] < 0}
    right = {(round(xx[0] - 1.0, 6), round(xx[1], 6)): s for xx, s in zip(x[side], dry[side]) if xx[0] > 1}
    assert left.keys() == right.keys() and all(left[k] == right[k] for k in left)
    assert sorted({k[0] for k in left if left[k] == 1.0}) == [0.1125, 0.1375]     # layers 5, 6: beyond reach
    assert max(bulk_error(f)[1] for f in files) < 0.03


@pytest.mark.parametrize("dim", [2, 3])
def test_solenoidal_disorder_makes_no_long_wave_volume_error(dim, tmp_path):
    """disorder_kind = "solenoidal" (docs/theory.md, "The start off the lattice"): the
    displacement's long waves are divergence-free (k.u_k against |k||u_k| on the periodic
    lattice), its RMS per axis is the uniform disorder's, and the scene is the same whatever
    slice of the ids a rank generates (the field is a function of seed and lattice index)."""
    from types import SimpleNamespace
    from parsph.scene import generate_particles, solenoidal_displacement
    n = 32 if dim == 2 else 12
    shape = (n,) * dim
    idx = np.stack(np.unravel_index(np.arange(n ** dim), shape), axis=1)
    u = solenoidal_displacement(3, idx, shape, (True,) * dim)
    assert np.allclose(np.sqrt((u ** 2).mean(axis=0)), 1 / np.sqrt(3), rtol=0.15)
    U = [np.fft.fftn(u[:, a].reshape(shape)) for a in range(dim)]
    k = np.meshgrid(*[np.fft.fftfreq(n) * 2 * np.pi] * dim, indexing="ij")
    k2 = sum(q * q for q in k)
    small = (k2 > 0) & (k2 < 0.6 ** 2)
    div = sum(k[a] * U[a] for a in range(dim))
    size = k2 * sum(np.abs(U[a]) ** 2 for a in range(dim))
    assert (np.abs(div[small]) ** 2).sum() < 1e-3 * size[small].sum()
    ref = SimpleNamespace(rank=0, size=1)
    text = (ROOT / "cases" / ("taylor_green.toml" if dim == 2 else "taylor_green_3d.toml")).read_text()
    text = text.replace("[[fluid]]\n", '[[fluid]]\ndisorder = 0.1\ndisorder_kind = "solenoidal"\n', 1)
    import re
    text = re.sub(r"(?m)^spacing = .*$", f"spacing = {1.0 / n!r}", text)
    (tmp_path / "c.toml").write_text(text)
    case = load_case(tmp_path / "c.toml")
    whole = generate_particles(case, ref)
    parts = [generate_particles(case, SimpleNamespace(rank=r, size=3)) for r in range(3)]
    assert np.array_equal(np.concatenate([p.position for p in parts]), whole.position)
    lattice = re.sub(r"disorder = 0.1\n", "disorder = 0.0\n", text)
    (tmp_path / "l.toml").write_text(lattice)
    moved = whole.position - generate_particles(load_case(tmp_path / "l.toml"), ref).position
    assert 0 < np.abs(moved).max() <= 0.1 * 2 / n + 1e-12
