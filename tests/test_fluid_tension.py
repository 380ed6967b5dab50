"""Fluid that does not pull (`[free_surface] fluid_tension = false`; docs/theory.md, "Fluid that
does not pull"): the dry walls' complementarity p >= 0, V >= V0, p (V - V0) = 0 on the fluid's
rows of a free-surface scene. On the coarse dam break through its surge: no fluid row holds a
negative pressure (the default's do), the rows held at p = 0 are not the fluid,
and the energy budget, with the switches' work in it, closes as the default's does."""
import csv

import h5py
import numpy as np
import pytest

from conftest import ROOT, parsph
from parsph.studies.study import budget_over_run


def _run(tmp_path, tension):
    text = (ROOT / "cases" / "dam_break_2d.toml").read_text()
    for a, b in (("spacing = 0.025", "spacing = 0.05"), ("-0.075", "-0.15"), ("2.575", "2.65"),
                 ("t_end = 0.48 ", "t_end = 0.3 "), ("[free_surface]\n", f"[free_surface]\nfluid_tension = {tension}\n"),
                 ):
        assert a in text, a
        text = text.replace(a, b, 1)
    stem = f"db_{tension}"
    case = tmp_path / f"{stem}.toml"
    case.write_text(text)
    out = tmp_path / stem
    r = parsph(2, [str(case), "--out", str(out), "--output-every", "20"], timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    states = []
    for f in sorted(f for f in (out / "data").glob("*.h5") if "topology" not in f.name):
        with h5py.File(f) as h:
            fl = h["kind"][:] == 0
            states.append({k: h[k][:][fl] for k in ("pressure", "surface")})
    return rows, states


@pytest.mark.mpi
def test_fluid_rows_resist_compression_only(tmp_path):
    rho_c2 = 1000.0 * float(_c())**2
    default_rows, default_states = _run(tmp_path, "true")
    rows, states = _run(tmp_path, "false")
    # the default's fluid pulls somewhere through the surge (what the option removes)
    assert min(s["pressure"].min() for s in default_states[1:]) < -1e-6 * rho_c2
    for s in states:
        # p >= 0 on every fluid row to the closure's stop: a row held at p = 0 has the residual
        # p / (rho0 c^2), which the stop bounds by volume_max (1e-7) in every row, as it bounds a
        # volume row's; the default's pulls are ten times beyond that
        assert s["pressure"].min() >= -1e-7 * rho_c2, s["pressure"].min()
    # the rows held at p = 0: the surface band and the rows that would pull, not the fluid
    held = [np.mean(s["surface"] >= 1.0) for s in states]
    band = [np.mean(s["surface"] > 0.0) for s in default_states]
    print("held share (fluid_tension false), the default's surface band:", np.round(held, 3), np.round(band, 3))
    assert max(held) < 0.5 and max(band) < 0.5
    for r in (rows, default_rows):
        assert budget_over_run(r) < 1e-2, budget_over_run(r)
    # the flow is the same flow: the kinetic energies through the surge within a few per cent
    K = [float(r[-1]["kinetic"]) for r in (rows, default_rows)]
    assert K[0] == pytest.approx(K[1], rel=0.05), K


def _c():
    import tomllib
    return tomllib.loads((ROOT / "cases" / "dam_break_2d.toml").read_text())["physics"]["c"]
