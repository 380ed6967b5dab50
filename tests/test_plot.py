"""python -m parsph.plot: the quick look without ParaView (PNG per step, an animation, the
vorticity estimate, one clear message for bad input)."""
import sys

import numpy as np
import pytest

from conftest import ROOT, parsph, run
from parsph.core.kernels import get_kernel
from parsph.plot import vorticity


@pytest.mark.parametrize("periodic", [True, False])
def test_vorticity_of_the_taylor_green_field(periodic):
    """omega = dv/dx - du/dy of u = -cos(2 pi x) sin(2 pi y), v = sin(2 pi x) cos(2 pi y) is
    4 pi cos(2 pi x) cos(2 pi y); the corrected SPH estimate on a 48^2 lattice is within 2 %
    (periodic images) and 3 % (the open square's edges, where the correction matters)."""
    n = 48
    dx = 1.0 / n
    g = (np.arange(n) + 0.5) * dx - 0.5
    x = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    u = np.stack([-np.cos(2 * np.pi * x[:, 0]) * np.sin(2 * np.pi * x[:, 1]),
                  np.sin(2 * np.pi * x[:, 0]) * np.cos(2 * np.pi * x[:, 1])], 1)
    exact = 4 * np.pi * np.cos(2 * np.pi * x[:, 0]) * np.cos(2 * np.pi * x[:, 1])
    om = vorticity(x, u, np.full(len(x), dx * dx), 3.5 * dx, get_kernel("wendland_c2"),
                   [-0.5, -0.5], [0.5, 0.5], [periodic, periodic])
    err = np.sqrt(np.mean((om - exact) ** 2) / np.mean(exact ** 2))
    assert err < (0.02 if periodic else 0.03), err


def test_plot_a_two_rank_run(tmp_path):
    out = tmp_path / "o"
    text = (ROOT / "cases" / "taylor_green_re100.toml").read_text().replace("spacing = 0.03125", "spacing = 0.0625")
    (tmp_path / "tg.toml").write_text(text)
    r = parsph(2, [str(tmp_path / "tg.toml"), "--out", str(out), "--steps", "10", "--output-every", "5"], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "python -m parsph.plot" in r.stdout             # the closing lines say how to look
    plot = [sys.executable, "-m", "parsph.plot", str(out)]
    r = run(plot + ["--field", "vorticity", "--steps", "all", "--animate", str(tmp_path / "a.gif")], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert sorted(p.name for p in (out / "plots").glob("*.png")) == [f"vorticity_{s:08d}.png" for s in (0, 5, 10)]
    assert (tmp_path / "a.gif").stat().st_size > 1000
    for bad, words in ((["--field", "temperature"], ["--field temperature", "pressure"]),
                       (["--steps", "7"], ["--steps 7", "first"]),
                       (["--field", "surface"], ["no free-surface weight"]),
                       (["--animate", str(tmp_path / "a.avi")], [".gif", ".mp4"])):
        r = run(plot + bad, timeout=120)
        assert r.returncode == 2 and all(w in r.stderr for w in words), (bad, r.stderr)
        assert "Traceback" not in r.stderr
    r = run([sys.executable, "-m", "parsph.plot", str(tmp_path)], timeout=120)
    assert r.returncode == 2 and "no output steps" in r.stderr
