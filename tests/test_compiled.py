"""The compiled pair loops (parsph.core.compiled) against the numpy reference, and the
Verlet-skin pair list against a fresh search."""
import numpy as np
import pytest

from parsph.core import backend, c0
from parsph.core.kernels import get_kernel
from parsph.core.neighbours import find_candidates, find_pairs, row_order, within

pytestmark = pytest.mark.skipif(not backend.available(), reason="numba not installed")


@pytest.fixture
def both():
    """Run f under each backend; returns (numba result, numpy result)."""
    def run(f):
        out = []
        for name in ("numba", "numpy"):
            backend.use(name)
            try:
                out.append(f())
            finally:
                backend.use("numba")
        return out
    return run


def cloud(n=400, dim=2, seed=1):
    rng = np.random.default_rng(seed)
    return rng.random((n, dim)), 0.12


@pytest.mark.parametrize("dim", [2, 3])
def test_pairs_same_set_and_order(both, dim):
    x, h = cloud(dim=dim, n=300 if dim == 2 else 600)
    n_owned = 250
    jit, ref = both(lambda: find_pairs(x, n_owned, h))
    assert np.array_equal(jit.a, ref.a) and np.array_equal(jit.b, ref.b)
    assert np.array_equal(jit.start, ref.start) and np.array_equal(jit.self_index, ref.self_index)
    assert np.abs(jit.r - ref.r).max() < 1e-15 and np.abs(jit.rab - ref.rab).max() < 1e-15


def test_skin_list_equals_fresh_search(both):
    """Pairs kept from a list found within h + skin equal a fresh search at h after every
    particle moved less than skin / 2."""
    x, h = cloud()
    skin = 0.05
    rng = np.random.default_rng(2)
    step = rng.normal(size=x.shape)
    moved = x + 0.49 * skin * step / np.linalg.norm(step, axis=1, keepdims=True)
    jit, ref = both(lambda: within(find_candidates(x, 350, h + skin), moved, h))
    fresh = find_pairs(moved, 350, h)
    assert len(find_candidates(x, 350, h + skin)) == len(find_pairs(x, 350, h + skin))
    assert find_candidates(x, 350, h + skin).b.dtype == np.int32
    for got in (jit, ref):
        assert np.array_equal(got.a, fresh.a) and np.array_equal(got.b, fresh.b)
        assert np.array_equal(got.self_index, fresh.self_index)
        assert np.abs(got.r - fresh.r).max() < 1e-15


def test_row_order(both):
    x, h = cloud()
    pairs = find_pairs(x, 300, h)
    keys = np.random.default_rng(3).permutation(len(x))[pairs.b]
    jit, ref = both(lambda: row_order(pairs, keys))
    assert np.array_equal(jit, ref)


@pytest.mark.parametrize("kernel", ["wendland_c2", "wendland_c4", "wendland_c6"])
def test_pair_sums(both, kernel):
    """Kernel values, log Z, shape functions, volumes and forces at pressures with
    |p / (rho c^2)| up to 50 (the log-space forms must hold there too)."""
    x, h = cloud(n=500)
    n = 400
    rng = np.random.default_rng(4)
    pairs = find_pairs(x, n, h)
    mass = np.full(len(x), 1.0 / len(x)) * (1 + 0.1 * rng.random(len(x)))
    c = 3.0
    ker = get_kernel(kernel)

    def sums():
        pk = c0.kernel_on_pairs(pairs, ker, h, 2)
        rho = np.zeros(len(x))
        rho[:n] = c0.density(pairs, pk, mass)
        rho[n:] = rho[:len(x) - n]
        p = 50 * rho * c * c * np.random.default_rng(5).standard_normal(len(x))
        logZ = np.zeros(len(x))
        logZ[:n] = c0.log_partition(pairs, pk, p, rho, c)
        logZ[n:] = logZ[:len(x) - n]
        pbar = np.zeros(len(x))
        pbar[:n] = c0.smooth(pairs, c0.shape_at(pairs, pk, p, rho, logZ, c), p)
        return (pk.W, pk.gradW, logZ, c0.shape_at(pairs, pk, p, rho, logZ, c), c0.shape_of(pairs, pk, p, rho, logZ, c),
                c0.volumes_at(pairs, pk, p, rho, logZ, mass, c), c0.forces(pairs, pk, mass, rho, p, logZ, pbar, c),
                c0.divergence_of_position(pairs, pk, mass, rho))

    jit, ref = both(sums)
    for name, u, v in zip(("W", "gradW", "logZ", "phi_at", "phi_of", "V", "force", "div r"), jit, ref):
        scale = max(np.abs(v).max(), 1e-300)
        assert np.abs(u - v).max() <= 1e-12 * scale, name
    # the fused smoothing (phi formed in the loop) against the reference on phi's array
    from parsph.core import compiled
    pk = c0.kernel_on_pairs(pairs, ker, h, 2)
    rho = np.ones(len(x))
    p = np.random.default_rng(6).standard_normal(len(x))
    logZ = np.zeros(len(x))
    logZ[:n] = c0.log_partition(pairs, pk, p, rho, c)
    ref = c0.smooth(pairs, c0.shape_at(pairs, pk, p, rho, logZ, c), p)
    fused = compiled.smooth_at(pairs.start, pairs.b, pk.logW, p, rho, logZ, c * c)
    assert np.abs(fused - ref).max() <= 1e-13 * np.abs(ref).max()


def test_viscosity_and_shifting_sums(both):
    from parsph.core import shifting, viscosity
    x, h = cloud(n=500)
    n = 400
    rng = np.random.default_rng(6)
    pairs = find_pairs(x, n, h)
    pk = c0.kernel_on_pairs(pairs, get_kernel("wendland_c2"), h, 2)
    mass = np.full(len(x), 1.0 / len(x))
    rho = 1 + 0.1 * rng.random(len(x))
    vel = rng.standard_normal((len(x), 2))

    def sums():
        return (viscosity.morris_acceleration(pairs, pk, mass, rho, vel, 0.01, h),
                viscosity.morris_acceleration(pairs, pk, mass, rho, vel, 0.01, h, scale=1 + 0.1 * rho, eta=0.1),
                shifting.concentration_gradient(pairs, pk, mass, rho, 3.0, 0.2, 4),
                shifting.velocity_gradient(pairs, pk, mass, rho, vel),
                viscosity.monaghan_acceleration(pairs, pk, mass, rho, vel, 0.1, 10.0, h))

    for u, v in zip(*both(sums)):
        assert np.abs(u - v).max() <= 1e-12 * np.abs(v).max()


def test_forgotten_arrays_come_back_bitwise():
    """What a phase does not read is freed and formed again when next read, bitwise the same:
    the pair offsets and distances (from the positions), the kernel values and gradients (from the
    distances), as the closure's memory peak relies on (issue 20)."""
    x, h = cloud(dim=3)
    pairs = find_pairs(x, 350, h)
    pk = c0.kernel_on_pairs(pairs, get_kernel("wendland_c2"), h, 3)
    rab, W, g, gradW = pairs.rab.copy(), pk.W.copy(), pk.g.copy(), pk.gradW.copy()
    r = pairs.r.copy()
    pk.keep_log_only()
    pairs.forget_geometry()
    assert pairs._rab is None and pairs._r is None and pk._W is None and pk._g is None and pk._gradW is None
    assert np.array_equal(pk.gradW, gradW) and np.array_equal(pairs.rab, rab) and np.array_equal(pairs.r, r)
    assert np.array_equal(pk.W, W) and np.array_equal(pk.g, g)
    assert np.array_equal(pk.gradW, g[:, None] * (x[pairs.a] - x[pairs.b]))
    logW = pk.logW.copy()
    pk.release_log()
    pairs.forget_geometry()
    assert pk._logW is None and np.array_equal(pk.form_log(), logW)


def test_a_rank_without_owned_particles_gets_forces():
    """find_pairs with no owned rows still carries the positions: the compiled forces (which
    form the gradients from them) return an empty (0, d) array, as every other rank computes."""
    x, h = cloud(n=50, dim=3)
    pairs = find_pairs(x, 0, h)
    pk = c0.kernel_on_pairs(pairs, get_kernel("wendland_c2"), h, 3)
    ones = np.ones(len(x))
    f = c0.forces(pairs, pk, ones, ones, np.zeros(len(x)), np.zeros(len(x)), np.zeros(len(x)), 10.0)
    assert f.shape == (0, 3)


@pytest.mark.parametrize("dim,name", [(2, "wendland_c2"), (3, "wendland_c2"), (3, "wendland_c4"), (2, "wendland_c6")])
def test_loops_that_form_kernel_values_per_pair_equal_the_stored_form_bitwise(dim, name):
    """The density's sum and the C0 forces form W and W'(r)/r per pair when no (P,) array
    of them is stored (issue 20): bitwise what the stored arrays give, as do the row sums
    without the row index a and the rows' self pairs."""
    x, h = cloud(dim=dim, n=500)
    n = 420
    pairs = find_pairs(x, n, h)
    assert pairs._a is None
    pk = c0.kernel_on_pairs(pairs, get_kernel(name), h, dim)
    assert pk._W is None and pk.wendland is not None
    summed = pk.row_sum_W()
    W = pk.W
    assert np.array_equal(summed, np.bincount(pairs.a, weights=W, minlength=n))
    assert np.array_equal(c0.group_sum(pairs, W), np.bincount(pairs.a, weights=W, minlength=n))
    rng = np.random.default_rng(3)
    V = rng.random((len(pairs), dim))
    ref = np.stack([np.bincount(pairs.a, weights=V[:, k], minlength=n) for k in range(dim)], axis=1)
    assert np.array_equal(c0.group_sum(pairs, V), ref)
    assert np.array_equal(pairs.self_index, np.flatnonzero(pairs.a == pairs.b))
    m, rho = 1.0 + 0.1 * rng.random(len(x)), 1.0 + 0.1 * rng.random(len(x))
    p, logZ, pbar = rng.standard_normal(len(x)), rng.standard_normal(len(x)), rng.standard_normal(len(x))
    fused = c0.forces(pairs, pk, m, rho, p, logZ, pbar, 10.0)
    stored = backend.compiled().forces(pairs.start, pairs.b, pk.g, pairs.x, m, rho, p, logZ, pbar, 100.0, pk.hd)
    assert np.array_equal(fused, stored)


@pytest.mark.parametrize("dim,name", [(2, "wendland_c2"), (3, "wendland_c2"), (3, "wendland_c4"), (2, "wendland_c6")])
def test_regularisation_loops_form_kernel_values_per_pair_bitwise(dim, name):
    """The hyperviscosity's laminar pair sum and the shift's two gradients form r, W and g per
    pair when none is stored (the standard regularisation's 3D memory): bitwise what the stored
    arrays and the stored offsets and gradients (P, d) give."""
    from parsph.core import shifting, viscosity
    x, h = cloud(dim=dim, n=500)
    n = 420
    rng = np.random.default_rng(4)
    m, rho = 1.0 + 0.1 * rng.random(len(x)), 1.0 + 0.1 * rng.random(len(x))
    vel, scale = rng.standard_normal((len(x), dim)), 1.0 + 0.1 * rng.random(len(x))

    def sums(pk, pairs):
        return (viscosity.morris_acceleration(pairs, pk, m, rho, vel, 0.01, h),
                viscosity.morris_acceleration(pairs, pk, m, rho, vel, 0.01, h, scale=scale, eta=0.1),
                *shifting.gradients(pairs, pk, m, rho, vel, 3.0, 0.2, 4))
    pairs = find_pairs(x, n, h)
    pk = c0.kernel_on_pairs(pairs, get_kernel(name), h, dim)
    fused = sums(pk, pairs)
    assert pk._g is None and pk._W is None and pairs._rab is None
    pairs = find_pairs(x, n, h)
    pk = c0.kernel_on_pairs(pairs, get_kernel(name), h, dim)
    jit = backend.compiled()
    assert pk.gradW is not None and pairs.rab is not None         # the (P, d) arrays, stored
    stored = (jit.morris(pairs.start, pairs.b, pk.g, pairs.x, pairs.r, m, rho, vel, 0.01, (0.01 * h) ** 2, np.ones(0)),
              jit.morris(pairs.start, pairs.b, pk.g, pairs.x, pairs.r, m, rho, vel, 0.01, (0.1 * h) ** 2, scale),
              shifting.concentration_gradient(pairs, pk, m, rho, 3.0, 0.2, 4),
              shifting.velocity_gradient(pairs, pk, m, rho, vel))
    for u, v in zip(fused, stored):
        assert np.array_equal(u, v)


def test_laplacian_written_in_csr_order_equals_the_permuted_pair_order_bitwise():
    """The pairs preconditioner's values are written in PETSc's CSR order by the compiled
    loop (laplacian_rows, no pair-order array beside them): bitwise laplacian_pairs[order]."""
    jit = backend.compiled()
    x, h = cloud(dim=3, n=500)
    n = 420
    pairs = find_pairs(x, n, h)
    pk = c0.kernel_on_pairs(pairs, get_kernel("wendland_c2"), h, 3)
    rng = np.random.default_rng(5)
    nt = len(x)
    p, rho, logZ = 0.1 * rng.standard_normal(nt), 1.0 + 0.1 * rng.random(nt), rng.standard_normal(nt)
    s_full, selfphi = rng.random(nt), rng.random(nt)
    keys = rng.permutation(nt)[pairs.b]            # a global numbering of the columns
    order = row_order(pairs, keys)
    args = (pairs.start, pairs.b, pairs.self_index, pk.logW, p, rho, logZ, s_full, selfphi, 100.0, 1e-3)
    assert np.array_equal(jit.laplacian_rows(*args, order), jit.laplacian_pairs(*args)[order])
    assert order.dtype == np.int32 and np.array_equal(np.sort(order), np.arange(len(pairs)))


def test_wall_loops_equal_the_numpy_reference(both):
    """The wall repulsion (acceleration and energy) and the reach flags of the dry walls."""
    from parsph.core import boundary
    from parsph.core.kinds import KIND_FLUID
    x, h = cloud(n=500)
    n = 400
    pairs = find_pairs(x, n, h)
    kind = np.where(np.random.default_rng(7).random(len(x)) < 0.3, KIND_FLUID + 1, KIND_FLUID)
    mass = np.full(len(x), 1.0 / len(x))

    def loops():
        return (boundary.repulsion(pairs, kind, 2.0, 0.5 * h), boundary.repulsion_energy(pairs, kind, mass, 2.0, 0.5 * h),
                boundary.neighbour_flagged(pairs, kind != KIND_FLUID, 0.7 * h))
    jit, ref = both(loops)
    assert np.abs(jit[0] - ref[0]).max() <= 1e-12 * np.abs(ref[0]).max() and np.abs(ref[0]).max() > 0
    assert jit[1] == pytest.approx(ref[1], rel=1e-12) and ref[1] > 0
    assert np.array_equal(jit[2], ref[2]) and 0 < ref[2].sum() < n
