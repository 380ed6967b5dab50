"""Every bounded or free-surface scene, coarsened, for a short run: bookkeeping (count,
mass, kinds, nobody outside the domain or inside a wall) and equal results on 1 and 2
ranks; plus the elliptic drop against its exact semi-axes and obstacles from meshes."""
import glob

import h5py
import numpy as np
import pytest

from conftest import ROOT, TIGHT_CLOSURE, parsph
from parsph.case import load_case
from parsph.geometry.mesh import MeshError, inside, read_surface

MESHES = ROOT / "cases" / "meshes"

# (case, text replacements that coarsen it, steps)
COARSE = {
    "dam_break_2d": ([("spacing = 0.025", "spacing = 0.05"), ("-0.075", "-0.15"), ("2.575", "2.65")], 40),
    "dam_break_wedge_2d": ([("spacing = 0.025", "spacing = 0.05"), ("-0.075", "-0.15"), ("2.575", "2.65"),
                            ('"meshes/wedge_2d.vtk"', f'"{MESHES / "wedge_2d.vtk"}"')], 40),
    "dam_break_3d": ([("spacing = 0.025", "spacing = 0.05"), ("-0.075", "-0.15"), ("2.575", "2.65"),
                      ("0.25]", "0.35]")], 10),
    "dam_break_lobovsky_3d": ([("spacing = 0.025", "spacing = 0.05"), ("-0.075", "-0.15"), ("1.685", "1.76"),
                               ("0.225]", "0.3]")], 10),
    "dam_break_obstacle_2d": ([("spacing = 0.02", "spacing = 0.04"), ("-0.06", "-0.12"), ("1.66", "1.72"),
                               ("[1.1, 0.12]", "[1.12, 0.12]")], 40),
    "elliptic_drop": ([("spacing = 0.05", "spacing = 0.1")], 40),
    "cavity": ([("spacing = 0.0333333333333333333", "spacing = 0.1"), ("-0.1", "-0.3"), ("1.1", "1.3")], 40),
}


def coarse_case(tmp_path, name):
    text = (ROOT / "cases" / f"{name}.toml").read_text()
    for a, b in COARSE[name][0]:
        assert a in text, (name, a)
        text = text.replace(a, b)
    p = tmp_path / f"{name}_coarse.toml"
    p.write_text(text)
    return p


def steps(out):
    files = sorted(f for f in glob.glob(str(out / "data" / "*.h5")) if "topology" not in f)
    res = []
    for f in files:
        with h5py.File(f) as h:
            res.append({k: h[k][:] for k in h} | {"t": h.attrs["time"]})
    return res


def fluid_inside_walls(case, x):
    """Number of fluid positions x (n, d) inside a wall block or a wall mesh."""
    bad = 0
    for w in case.walls.blocks:
        if w.mesh is not None:
            bad += int(inside(x, *read_surface(w.mesh, case.dimension)).sum())
        else:
            bad += int(np.all((x > np.asarray(w.lower)) & (x < np.asarray(w.upper)), axis=1).sum())
    return bad


@pytest.mark.mpi
@pytest.mark.parametrize("name", sorted(COARSE))
def test_scene_bookkeeping_and_ranks(tmp_path, name):
    """Short run on 1 and 2 ranks: the same particles, positions to 1e-10 m, pressures to
    1e-6 of their largest; on every output step the count, mass and kinds unchanged and no
    fluid particle outside the domain or inside a wall."""
    path = coarse_case(tmp_path, name)
    case = load_case(path)
    n_steps = COARSE[name][1]
    runs = []
    for n in (1, 2):
        out = tmp_path / f"r{n}"
        r = parsph(n, [str(path), "--steps", str(n_steps), "--out", str(out), "--output-every", str(n_steps // 2),
                       *TIGHT_CLOSURE],
                   timeout=600)
        assert r.returncode == 0, r.stdout + r.stderr
        runs.append(steps(out))
    first = runs[0][0]
    lo, hi = np.asarray(case.domain.lower), np.asarray(case.domain.upper)
    for st in runs[0] + runs[1]:
        assert np.array_equal(st["id"], first["id"]) and np.array_equal(st["kind"], first["kind"])
        assert st["mass"].sum() == pytest.approx(first["mass"].sum(), rel=1e-14)
        x = st["position"][st["kind"] == 0][:, :case.dimension]
        assert np.all(x >= lo) and np.all(x <= hi)
        assert fluid_inside_walls(case, x) == 0
        assert np.all(np.isfinite(st["pressure"]))
    a, b = runs[0][-1], runs[1][-1]
    assert a["t"] == pytest.approx(b["t"], rel=1e-9)   # dt from a reduction of round-off-equal accelerations
    assert np.abs(a["position"] - b["position"]).max() < 1e-10
    assert np.abs(a["pressure"] - b["pressure"]).max() <= 1e-6 * max(np.abs(a["pressure"]).max(), 1e-300)


def test_elliptic_drop_semi_axes(tmp_path):
    """20 particles across, to t = 0.002 s (a from 1 to 0.82): both semi-axes within 1 % of
    the exact ODE solution (measured 0.5 % at 40 across)."""
    from parsph.studies.drop import compare
    path = coarse_case(tmp_path, "elliptic_drop")
    out = tmp_path / "drop"
    r = parsph(0, [str(path), "--t-end", "0.002", "--out", str(out), "--output-every", "20"], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = compare(str(out))
    t, ae, am, be, bm = rows[-1]
    assert t == pytest.approx(0.002)
    print("elliptic drop at t = 0.002:", am, ae, bm, be)
    for _, ae, am, be, bm in rows:
        assert abs(am - ae) < 0.01 * ae and abs(bm - be) < 0.01 * be


def test_mesh_inside_matches_exact_shapes():
    """Ray-parity inside test against the exact box (3D STL) and wedge (2D polygon)."""
    rng = np.random.default_rng(0)
    v, c = read_surface(str(MESHES / "box_3d.stl"), 3)
    lo, hi = np.array([1.2, 0.0, 0.05]), np.array([1.4, 0.2, 0.2])
    x = rng.uniform(lo - 0.1, hi + 0.1, (5000, 3))
    assert np.array_equal(inside(x, v, c), np.all((x > lo) & (x < hi), axis=1))
    v, c = read_surface(str(MESHES / "wedge_2d.vtk"), 2)
    x = rng.uniform([1.2, -0.1], [2.0, 0.4], (5000, 2))
    exact = (x[:, 0] < 1.9) & (x[:, 1] > 0) & (x[:, 1] < (x[:, 0] - 1.3) * 0.5)
    assert np.array_equal(inside(x, v, c), exact)


def test_mesh_errors(tmp_path):
    import meshio
    with pytest.raises(MeshError, match="no such mesh file"):
        read_surface(str(tmp_path / "nope.stl"), 3)
    bad = tmp_path / "bad.stl"
    bad.write_text("solid x\nfacet normal 0 0\n")
    with pytest.raises(MeshError, match="could not be read"):
        read_surface(str(bad), 3)
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    meshio.write(tmp_path / "open.stl", meshio.Mesh(V, [("triangle", np.array([[0, 1, 2], [0, 1, 3]]))]))
    with pytest.raises(MeshError, match="not a closed surface"):
        read_surface(str(tmp_path / "open.stl"), 3)
    with pytest.raises(MeshError, match="no line cells"):
        read_surface(str(MESHES / "box_3d.stl"), 2)


def test_wall_mesh_case_errors(tmp_path):
    from parsph.errors import CaseError
    base = (ROOT / "cases" / "dam_break_wedge_2d.toml").read_text()
    p = tmp_path / "w.toml"
    p.write_text(base.replace("meshes/wedge_2d.vtk", "meshes/missing.vtk"))
    with pytest.raises(CaseError, match=r"wall_mesh#1\.file.*missing\.vtk.*no such mesh file"):
        load_case(p)
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "wedge_2d.vtk").write_text((MESHES / "wedge_2d.vtk").read_text())
    p.write_text(base.replace("upper = [0.5, 1.0]", "upper = [1.5, 1.0]"))
    with pytest.raises(CaseError, match="wall_mesh#1.*overlaps fluid#1"):
        load_case(p)


def test_stl_obstacle_in_3d_case(tmp_path):
    """The STL box as an obstacle in the coarse 3D dam break: its particles fill the box's
    shell on the fluid lattice, and the case runs."""
    text = coarse_case(tmp_path, "dam_break_3d").read_text()
    text = text.replace("[physics]", f'[[wall_mesh]]\nfile = "{MESHES / "box_3d.stl"}"\n\n[physics]')
    p = tmp_path / "obstacle.toml"
    p.write_text(text)
    case = load_case(p)
    w = case.walls.blocks[-1]
    assert w.mesh.endswith("box_3d.stl")
    # 0.2 x 0.2 x 0.15 box at spacing 0.05 on the lattice -0.15 + (i + 1/2) 0.05: 4 x 4 x 3 points
    assert len(w.points) == 48
    assert np.all(inside(w.points, *read_surface(w.mesh, 3)))
    out = tmp_path / "o"
    r = parsph(0, [str(p), "--steps", "3", "--out", str(out)], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr


def test_isolated_particle_and_splash_do_not_break_the_closure(tmp_path):
    """The coarse drop plus one particle alone far away (a splash): the closure converges
    every step, the lone particle has p = 0, surface weight 1 and flies straight on."""
    text = coarse_case(tmp_path, "elliptic_drop").read_text()
    text = text.replace("[physics]", '[[fluid]]\nlower = [2.0, 2.0]\nupper = [2.1, 2.1]\nvelocity = [1.0, 0.0]\n\n[physics]')
    p = tmp_path / "splash.toml"
    p.write_text(text)
    out = tmp_path / "s"
    r = parsph(2, [str(p), "--steps", "30", "--out", str(out), "--output-every", "30"], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    last = steps(out)[-1]
    lone = np.flatnonzero(last["id"] == last["id"].max())[0]
    assert last["pressure"][lone] == pytest.approx(0.0, abs=1e-9)
    assert last["surface"][lone] == 1.0
    assert last["position"][lone, 0] == pytest.approx(2.05 + last["t"], rel=1e-12)
    assert last["position"][lone, 1] == pytest.approx(2.05, rel=1e-12)


def test_piston_moving_wall(tmp_path):
    """The coarse hydrostatic tank with its left wall translating at +0.2 m/s for 0.1 s
    (motion = "translate"): the wall moves by exactly v t, the fluid stays out of it and in
    the tank, the water rises at the right wall."""
    text = (ROOT / "cases" / "hydrostatic.toml").read_text()
    text = text.replace('''[[wall]]          # left
lower = [-0.15, 0.0]
upper = [0.0, 1.4]''', '''[[wall]]          # left, a piston
lower = [-0.15, 0.0]
upper = [0.0, 1.4]
velocity = [0.2, 0.0]
motion = "translate"''')
    text = text.replace("spacing = 0.05", "spacing = 0.1").replace("-0.15", "-0.3").replace("1.15", "1.3")
    p = tmp_path / "piston.toml"
    p.write_text(text)
    case = load_case(p)
    out = tmp_path / "p"
    r = parsph(2, [str(p), "--t-end", "0.1", "--out", str(out), "--output-every", "1000"], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    first, last = steps(out)[0], steps(out)[-1]
    moving = last["kind"] == 2
    assert moving.sum() == 3 * 14
    shift = last["position"][moving, 0] - first["position"][moving, 0]
    assert np.allclose(shift, 0.2 * last["t"], rtol=1e-12)
    assert np.all(last["position"][~moving & (last["kind"] != 0), 0] == first["position"][~moving & (first["kind"] != 0), 0])
    fl = last["kind"] == 0
    x = last["position"][fl]
    assert x[:, 0].min() > 0.2 * last["t"] and x[:, 0].max() < 1.0 and x[:, 1].min() > 0.0
    assert x[x[:, 0] > 0.8, 1].max() > first["position"][first["kind"] == 0, 1].max()
    assert case.walls.blocks[1].motion == "translate"
