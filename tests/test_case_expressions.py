"""Initial fields and exact solutions written as expressions of x, y, z, t and [constants]
(parsph/expressions.py: arithmetic only): the same flow as the named fields, posed in any box;
what does not evaluate is refused with its key and the reason."""
import pathlib

import numpy as np
import pytest
from mpi4py import MPI

from parsph.case import load_case
from parsph.errors import CaseError

ROOT = pathlib.Path(__file__).resolve().parents[1]
TG = (ROOT / "cases" / "taylor_green.toml").read_text()
V = '["U*sin(2*pi*x/L)*cos(2*pi*y/L)", "-U*cos(2*pi*x/L)*sin(2*pi*y/L)"]'
P = '"rho0*U**2*(cos(4*pi*x/L) + cos(4*pi*y/L))/4"'


def write(tmp_path, text, name="c.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def expressed(L=1.0, U=1.0):
    """cases/taylor_green.toml with its named fields written as expressions of [constants]."""
    return (TG.replace('velocity = "taylor_green"', f"velocity = {V}").replace('pressure = "taylor_green"', f"pressure = {P}")
            + f"\n[constants]\nL = {L}\nU = {U}\n")


def test_expressions_give_the_named_fields(tmp_path):
    from parsph.scene import generate_particles
    named = generate_particles(load_case(ROOT / "cases" / "taylor_green.toml"), MPI.COMM_SELF)
    case = load_case(write(tmp_path, expressed()))
    assert case.constants == {"L": 1.0, "U": 1.0}
    ours = generate_particles(case, MPI.COMM_SELF)
    assert np.array_equal(ours.position, named.position)
    assert np.allclose(ours.velocity, named.velocity, rtol=0, atol=1e-14)
    assert np.allclose(ours.pressure, named.pressure, rtol=0, atol=1e-14)


def test_an_exact_solution_written_as_expressions(tmp_path):
    """[exact] velocity and pressure with t: what the named taylor_green solution gives."""
    from parsph.exact import exact
    decay = "*exp(-8*pi**2*nu*t/L**2)"
    text = expressed().replace('solution = "taylor_green"', "velocity = [" + ", ".join(
        f'"{e}{decay}"' for e in ("U*sin(2*pi*x/L)*cos(2*pi*y/L)", "-U*cos(2*pi*x/L)*sin(2*pi*y/L)")) + "]\n"
        + f'pressure = "rho0*U**2*(cos(4*pi*x/L) + cos(4*pi*y/L))/4*exp(-16*pi**2*nu*t/L**2)"')
    text = text.replace("[physics]", "[physics]\nviscosity = 0.01", 1)
    case = load_case(write(tmp_path, text))
    named = load_case(write(tmp_path, TG.replace("[physics]", "[physics]\nviscosity = 0.01", 1), "named.toml"))
    assert case.exact.declared and case.exact.solution is None
    x = np.random.default_rng(0).uniform(-0.5, 0.5, (50, 2))
    for t in (0.0, 0.7):
        (v, p), (ve, pe) = exact(case, x, t), exact(named, x, t)
        assert np.allclose(v, ve, rtol=0, atol=1e-14) and np.allclose(p, pe, rtol=0, atol=1e-14)


@pytest.mark.parametrize("change,key,why", [
    (lambda s: s.replace("U = 1.0", "U = 12.0"), "fluid#1.velocity", "not below physics.c"),
    (lambda s: s.replace("L = 1.0", "Lx = 1.0"), "fluid#1.velocity[0]", "unknown name 'L'"),
    (lambda s: s.replace("U = 1.0", "t = 1.0"), "constants.t", "a name expressions already have"),
    (lambda s: s + "\n[exact]\npressure = \"x\"\n", None, None),
    (lambda s: s.replace(P, '"x.real"'), "fluid#1.pressure", "not allowed"),
    (lambda s: s.replace(P, '"log(x + 0.5)"'), "fluid#1.pressure", "not finite"),
])
def test_bad_expressions_are_refused_with_the_key(tmp_path, change, key, why):
    text = change(expressed(U=1.0))
    if key is None:       # [exact] appears twice: TOML refuses the file before any expression
        with pytest.raises(CaseError, match="not valid TOML"):
            load_case(write(tmp_path, text))
        return
    with pytest.raises(CaseError, match=why) as exc:
        load_case(write(tmp_path, text))
    assert f"[{key}]" in str(exc.value)


def test_exact_pressure_needs_velocity_and_one_declaration(tmp_path):
    text = expressed().replace('solution = "taylor_green"', 'pressure = "0"')
    with pytest.raises(CaseError, match=r"\[exact.pressure\] needs exact.velocity"):
        load_case(write(tmp_path, text))
    text = expressed().replace('solution = "taylor_green"', 'solution = "taylor_green"\nvelocity = ["0", "0"]')
    with pytest.raises(CaseError, match=r"\[exact.velocity\] and exact.solution"):
        load_case(write(tmp_path, text))
