"""The dry walls' switch, lagged (`[free_surface] wall_lag`; docs/theory.md, "Dry walls"): a
switch whose violation is below a fraction of the flow's dynamic pressure waits for the next
step's closure. At rest it changes nothing; on a running dam break it saves closure solves and
leaves the flow where the exact active set puts it."""
import csv

import h5py
import numpy as np
import pytest

from conftest import ROOT, parsph


def _run(tmp_path, name, text, lag, *args):
    stem = f"{name}_{int(lag * 100)}"
    case = tmp_path / f"{stem}.toml"
    case.write_text(text.replace("[free_surface]\n", f"[free_surface]\nwall_lag = {lag}\n", 1))
    out = tmp_path / stem
    r = parsph(2, [str(case), "--out", str(out), *args], timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    last = sorted(f for f in (out / "data").glob("*.h5") if "topology" not in f.name)[-1]
    with h5py.File(last) as h:
        order = np.argsort(h["id"][:])
        fields = {k: h[k][:][order] for k in ("position", "pressure")}
    return rows, fields


def _coarse_dam_break():
    text = (ROOT / "cases" / "dam_break_2d.toml").read_text()
    for a, b in (("spacing = 0.025", "spacing = 0.05"), ("-0.075", "-0.15"), ("2.575", "2.65")):
        assert a in text
        text = text.replace(a, b)
    assert "[free_surface]\n" in text
    return text


@pytest.mark.mpi
def test_at_rest_the_lag_changes_nothing(tmp_path):
    """The hydrostatic tank (U ~ 0: the threshold vanishes) runs bitwise as the exact active set."""
    text = (ROOT / "cases" / "hydrostatic.toml").read_text()
    assert "[free_surface]\n" in text
    got = [_run(tmp_path, "hydrostatic", text, lag, "--steps", "20", "--output-every", "20")[1] for lag in (0.0, 0.1)]
    for k in got[0]:
        assert np.array_equal(got[0][k], got[1][k]), k


@pytest.mark.mpi
def test_the_lag_saves_solves_and_keeps_the_flow(tmp_path):
    """The coarse dam break through its surge (t = 0.4 s): fewer closure solves than the exact
    active set, the same kinetic energy to 1 % and the particles within a tenth of dx of its."""
    text = _coarse_dam_break()
    res = {lag: _run(tmp_path, "dam_break_2d", text, lag, "--t-end", "0.4", "--output-every", "100000")
           for lag in (0.0, 0.1)}
    solves = {lag: sum(int(r["solves"]) for r in rows[1:]) for lag, (rows, _) in res.items()}
    steps = len(res[0.0][0]) - 1
    assert solves[0.1] < solves[0.0], solves
    assert solves[0.1] >= steps, (solves, steps)
    K = {lag: float(rows[-1]["kinetic"]) for lag, (rows, _) in res.items()}
    assert K[0.1] == pytest.approx(K[0.0], rel=1e-2), K
    dx = 0.05
    shift = np.abs(res[0.1][1]["position"] - res[0.0][1]["position"]).max()
    assert shift < 0.1 * dx, shift
