"""The SPH vorticity, corrected to first order (pure, no communication)."""
import numpy as np


def vorticity(x, v, vol, n, H, kernel):
    """Vorticity at the first n rows of x: (n,) dv_y/dx - dv_x/dy in 2D, (n,) |curl v| in 3D
    (1/s). x, v: (m, d) positions (m) and velocities (m/s) of every row that may be a
    neighbour (the n points first: owned rows then ghosts, or points then periodic images);
    vol: (m,) m^d; H: support radius (m); kernel: a parsph.core.kernels.Kernel.
    grad v_i = sum_j V_j (v_j - v_i) (x) grad W_ij, corrected by the inverse of
    sum_j V_j (x_j - x_i) (x) grad W_ij (the identity for a full support)."""
    from scipy.spatial import cKDTree
    d = x.shape[1]
    if n == 0:
        return np.zeros(0)
    near = cKDTree(x).query_ball_point(x[:n], H, return_sorted=False)
    i = np.repeat(np.arange(n), [len(q) for q in near])
    j = np.concatenate([np.asarray(q, dtype=np.int64) for q in near])
    keep = j != i
    i, j = i[keep], j[keep]
    rij = x[i] - x[j]
    r = np.sqrt((rij * rij).sum(axis=1))
    w = vol[j][:, None] * (kernel.derivative(r, H, d) / np.maximum(r, 1e-300))[:, None] * rij
    G = np.zeros((n, d, d))
    M = np.zeros((n, d, d))
    np.add.at(G, i, (v[j] - v[i])[:, :, None] * w[:, None, :])
    np.add.at(M, i, (-rij)[:, :, None] * w[:, None, :])
    ok = np.abs(np.linalg.det(M)) > 1e-6
    M[~ok] = np.eye(d)
    grad = np.einsum("nkl,nlm->nkm", G, np.linalg.inv(M))
    if d == 2:
        return grad[:, 1, 0] - grad[:, 0, 1]
    w3 = np.stack([grad[:, 2, 1] - grad[:, 1, 2], grad[:, 0, 2] - grad[:, 2, 0], grad[:, 1, 0] - grad[:, 0, 1]], 1)
    return np.sqrt((w3 * w3).sum(axis=1))
