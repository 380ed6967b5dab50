"""Walls that move in time ([[wall]] motion = "prescribed"; parsph.wall_motion; docs/theory.md,
"Walls that move in time"): the expressions' exact derivatives, the rigid kinematics, a closed
tank turning with its water in solid-body rotation (an exact solution), the sloshing tank's
walls where the motion puts them with the energy budget closed by the walls' work, the same
on 1 and 2 ranks, and the refusals of a motion that cannot be run."""
import csv
import glob
import json

import h5py
import numpy as np
import pytest

from conftest import ROOT, TIGHT_CLOSURE, parsph
from parsph.case import load_case
from parsph.errors import CaseError
from parsph.expressions import compile_expression
from parsph.wall_motion import RigidMotion, WallMotion

TANK = ROOT / "tests" / "cases" / "rotating_tank.toml"
SLOSH = ROOT / "cases" / "sloshing_2d.toml"


def steps(out):
    files = sorted(f for f in glob.glob(str(out / "data" / "*.h5")) if "topology" not in f)
    res = []
    for f in files:
        with h5py.File(f) as h:
            o = np.argsort(h["id"][:])
            res.append({k: h[k][:][o] for k in h} | {"t": float(h.attrs["time"])})
    return res


@pytest.mark.parametrize("text, exact", [
    ("A*(cos(w*t) - 1)", lambda t: (0.03 * (np.cos(4 * t) - 1), -0.12 * np.sin(4 * t), -0.48 * np.cos(4 * t))),
    ("exp(-t)*sin(w*t)", lambda t: (np.exp(-t) * np.sin(4 * t), np.exp(-t) * (4 * np.cos(4 * t) - np.sin(4 * t)),
                                    np.exp(-t) * (-8 * np.cos(4 * t) - 15 * np.sin(4 * t)))),
    ("t**3/(1 + t)", lambda t: (t ** 3 / (1 + t), (3 * t ** 2 + 2 * t ** 3) / (1 + t) ** 2,
                                (2 * t ** 3 + 6 * t ** 2 + 6 * t) / (1 + t) ** 3)),
    ("arctan2(t, 1)", lambda t: (np.arctan(t), 1 / (1 + t * t), -2 * t / (1 + t * t) ** 2)),
    ("sqrt(1 + t**2)", lambda t: (np.sqrt(1 + t * t), t / np.sqrt(1 + t * t), (1 + t * t) ** -1.5)),
])
def test_derivatives_are_exact(text, exact):
    """Expression.derivatives: f, f', f'' to round-off against the hand-derived ones."""
    e = compile_expression(text, {"t", "A", "w"})
    for t in (0.0, 0.37, 2.9):
        got = e.derivatives("t", t=t, A=0.03, w=4.0)
        assert np.allclose(got, exact(t), rtol=1e-13, atol=1e-14), (text, t, got)


@pytest.mark.parametrize("dim", [2, 3])
def test_rigid_kinematics(dim):
    """place, move, velocity and acceleration of a translating, rotating block agree: the
    velocity is the time derivative of the place, the acceleration that of the velocity
    (central differences, to their truncation error), and moving from t0 to t1 is placing at t1."""
    names = {"t"}
    disp = [compile_expression(e, names) for e in ("0.1*sin(3*t)", "0.05*t**2", "0.02*cos(t)")[:dim]]
    m = RigidMotion(dim, disp, compile_expression("0.3*sin(2*t)", names), centre=[0.2, -0.1, 0.3][:dim],
                    axis=None if dim == 2 else [1.0, 2.0, 2.0])
    X = np.random.default_rng(1).uniform(-1, 1, (7, dim))
    t, h = 0.61, 1e-5
    x = m.place(X, t)
    v = (m.place(X, t + h) - m.place(X, t - h)) / (2 * h)
    assert np.allclose(m.velocity(x, t), v, rtol=0, atol=1e-9)
    a = (m.velocity(m.place(X, t + h), t + h) - m.velocity(m.place(X, t - h), t - h)) / (2 * h)
    assert np.allclose(m.acceleration(x, t), a, rtol=0, atol=1e-8)
    assert np.allclose(m.move(m.place(X, 0.2), 0.2, t), x, rtol=0, atol=1e-14)
    # a rigid motion keeps distances
    d0 = np.linalg.norm(X[:, None] - X[None], axis=-1)
    assert np.allclose(np.linalg.norm(x[:, None] - x[None], axis=-1), d0, atol=1e-14)


def test_tank_in_solid_body_rotation(tmp_path):
    """A closed tank turning at W with its water in solid-body rotation (an exact solution of
    the Euler equations): after half a radian the walls are exactly where the rotation has
    them, the water still turns with them (velocity error RMS <= 1.5 % of W R, with the targets
    the initial state holds), its kinetic energy is kept to 0.1 %, and the budget (walls' work
    counted) closes to 0.1 % of it."""
    out = tmp_path / "t"
    r = parsph(2, [str(TANK), "--out", str(out)], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    first, last = steps(out)[0], steps(out)[-1]
    W, t = 1.0, last["t"]
    assert t == pytest.approx(0.5)
    wall = last["kind"] == 2
    assert wall.sum() > 0 and (last["kind"] == 1).sum() == 0
    c, s = np.cos(W * t), np.sin(W * t)
    X = first["position"][wall, :2]
    assert np.allclose(last["position"][wall, :2], X @ np.array([[c, s], [-s, c]]), rtol=0, atol=1e-12)
    fl = last["kind"] == 0
    x, v = last["position"][fl, :2], last["velocity"][fl, :2]
    exact = W * np.stack([-x[:, 1], x[:, 0]], axis=1)
    err = np.sqrt(np.mean(((v - exact) ** 2).sum(1))) / (W * 0.4)
    assert err <= 0.015, err
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    k0, k1 = float(rows[0]["kinetic"]), float(rows[-1]["kinetic"])
    assert abs(k1 / k0 - 1) <= 1e-3
    assert "work_moving_walls" in rows[-1]
    assert max(abs(float(r["budget"])) for r in rows) <= 1e-3 * k0


@pytest.fixture(scope="module")
def slosh_runs(tmp_path_factory):
    """The sloshing case at 1.73 m / 20 to t = 0.4 s on 1 and 2 ranks."""
    base = tmp_path_factory.mktemp("slosh")
    text = SLOSH.read_text()
    dx = 1.73 / 20
    text = text.replace("spacing = 0.020116279069767443", f"spacing = {dx!r}")
    text = text.replace("upper = [1.73, 0.6034883720930233]", f"upper = [1.73, {7 * dx!r}]")
    text = text.replace("-0.06034883720930232", repr(-3 * dx)).replace("1.7903488372093023", repr(1.73 + 3 * dx))
    text = text.replace("lower = [-0.13, -0.07]", f"lower = [{-3 * dx - 0.08!r}, {-3 * dx - 0.01!r}]")
    text = text.replace("upper = [1.80, 1.2]", f"upper = [{1.74 + 3 * dx!r}, 1.2]")
    case = base / "slosh.toml"
    case.write_text(text)
    outs = {}
    for n in (1, 2):
        outs[n] = base / f"r{n}"
        r = parsph(n, [str(case), "--t-end", "0.4", "--out", str(outs[n]), "--output-every", "100000", *TIGHT_CLOSURE],
                   timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
    return case, outs


def test_sloshing_walls_and_budget(slosh_runs):
    """The tank's walls are where d(t) = A (cos(2 pi t / T) - 1) puts them, with its velocity;
    the moving walls' work is in the budget, which (the free surface's held rows' power counted)
    closes to 1e-3 of what they put in."""
    case, outs = slosh_runs
    first, last = steps(outs[2])[0], steps(outs[2])[-1]
    t = last["t"]
    A, T = 0.032, 1.3
    d = A * (np.cos(2 * np.pi * t / T) - 1)
    u = -A * 2 * np.pi / T * np.sin(2 * np.pi * t / T)
    wall = last["kind"] == 2
    assert np.allclose(last["position"][wall, 0] - first["position"][wall, 0], d, rtol=0, atol=1e-13)
    assert np.allclose(last["velocity"][wall, 0], u, rtol=1e-13)
    rows = list(csv.DictReader(open(outs[2] / "diagnostics.csv")))
    put_in = max(float(r["work_moving_walls"]) for r in rows)
    assert put_in > 0
    assert "work_free_surface" in rows[-1]
    assert max(abs(float(r["budget"])) for r in rows) <= 1e-3 * put_in
    summary = json.load(open(outs[2] / "summary.json"))
    assert summary["steps"] > 0


def test_sloshing_same_on_1_and_2_ranks(slosh_runs):
    """The moving walls decompose like the fluid: 1 and 2 ranks give the same run."""
    _, outs = slosh_runs
    a, b = steps(outs[1])[-1], steps(outs[2])[-1]
    assert np.array_equal(a["id"], b["id"])
    assert np.allclose(a["position"], b["position"], rtol=0, atol=1e-9)
    assert np.allclose(a["velocity"], b["velocity"], rtol=0, atol=1e-8)


def _case(tmp_path, wall_extra, drop=()):
    text = TANK.read_text()
    for line in drop:
        text = text.replace(line + "\n", "", 1)
    text = text.replace('rotation = "W*t"\ncentre = [0.0, 0.0]\n', 'rotation = "W*t"\ncentre = [0.0, 0.0]\n' + wall_extra, 1)
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("extra, drop, key, words", [
    ("velocity = [1.0, 0.0]\n", (), "wall#1.velocity", "derivative of displacement and rotation"),
    ("", ('centre = [0.0, 0.0]',), "wall#1.centre", "a rotation needs its centre"),
    ("axis = [0.0, 1.0]\n", (), "wall#1.axis", "3D rotations only"),
    ('displacement = ["2*t", "0"]\n', (), "wall#1.motion", "outside the domain"),
    ('displacement = ["sin(t", "0"]\n', (), "wall#1.displacement[0]", "not an expression of t"),
    ('displacement = ["x*t", "0"]\n', (), "wall#1.displacement[0]", "unknown name 'x'"),
    ('displacement = ["log(t - 1)", "0"]\n', (), "wall#1.motion", "not finite"),
    ('displacement = ["0.01*sin(t*2000)", "0"]\n', (), "wall#1.motion", "not below physics.c"),
])
def test_refused_motions(tmp_path, extra, drop, key, words):
    """One message naming the key and the reason for a motion that cannot be run."""
    with pytest.raises(CaseError) as e:
        load_case(_case(tmp_path, extra, drop))
    assert key in str(e.value) and words in str(e.value), str(e.value)


def test_keys_only_with_a_prescribed_motion(tmp_path):
    text = (ROOT / "cases" / "hydrostatic.toml").read_text().replace(
        "[[wall]]          # left\n", '[[wall]]          # left\nrotation = "t"\n', 1)
    p = tmp_path / "t.toml"
    p.write_text(text)
    with pytest.raises(CaseError, match=r"rotation.*is used only with motion = \"prescribed\""):
        load_case(p)


def test_no_motion_no_cost():
    """A scene without a prescribed motion has no WallMotion (nothing computed per step)."""
    assert WallMotion.of_case(load_case(ROOT / "cases" / "dam_break_2d.toml")) is None
    assert WallMotion.of_case(load_case(SLOSH)) is not None
