"""Closed surface meshes (read with meshio) and the lattice points inside them.

3D: a closed triangle surface (STL, OBJ, PLY, VTK, ...); 2D: a closed polygon given as
line cells (e.g. Gmsh .msh, VTK) in the x-y plane. Inside is decided by the parity of
crossings of a ray along +x (vectorised over points and facets), so the surface must be
watertight: every edge of two triangles in 3D, every vertex of two segments in 2D.
"""
import numpy as np


class MeshError(ValueError):
    """A mesh that cannot be read or is not a closed surface (message without the file)."""


def read_surface(path, dim):
    """(vertices (nv, dim), cells (nc, dim) int): the closed surface of a mesh file."""
    import os
    import meshio
    if os.path.isdir(path):
        raise MeshError("is a directory, not a mesh file")
    if not os.path.isfile(path):
        raise MeshError("no such mesh file")
    if os.path.getsize(path) == 0:
        raise MeshError("is an empty file (0 bytes): no mesh to read")
    import contextlib
    import io
    try:
        # meshio prints and calls sys.exit on some unreadable files: keep both inside
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            m = meshio.read(path)
    except (Exception, SystemExit) as exc:       # meshio raises many types for unreadable files
        # a SystemExit carries only an exit code: say what meshio could not do instead
        why = (f"{type(exc).__name__}: {exc}" if not isinstance(exc, SystemExit) and str(exc) else
               "it found no mesh (an unknown format, or a truncated or malformed file)")
        raise MeshError(f"could not be read by meshio: {why}") from None
    want = "triangle" if dim == 3 else "line"
    cells = [c.data for c in m.cells if c.type == want]
    if not cells:
        have = sorted({c.type for c in m.cells}) or ["none"]
        raise MeshError(f"has no {want} cells (a {dim}D wall needs a closed surface of {want}s; "
                        f"found: {', '.join(have)})")
    cells = np.concatenate(cells).astype(np.int64)
    pts = np.asarray(m.points, float)
    if dim == 2 and pts.shape[1] > 2:
        if np.abs(pts[:, 2:]).max() > 0:
            raise MeshError("a 2D wall mesh must lie in the plane z = 0")
        pts = pts[:, :2]
    _check_closed(cells, dim)
    return pts[:, :dim], cells


def _check_closed(cells, dim):
    if dim == 3:
        e = np.sort(np.concatenate([cells[:, [0, 1]], cells[:, [1, 2]], cells[:, [2, 0]]]), axis=1)
        _, counts = np.unique(e, axis=0, return_counts=True)
        bad = int((counts != 2).sum())
        if bad:
            raise MeshError(f"is not a closed surface: {bad} edges are not shared by exactly two triangles")
    else:
        counts = np.bincount(cells.ravel())
        bad = int(((counts != 2) & (counts != 0)).sum())
        if bad:
            raise MeshError(f"is not a closed polygon: {bad} vertices do not join exactly two segments")


def inside(x, verts, cells, chunk=4096):
    """(n,) bool: points x (n, d) strictly enclosed by the closed surface."""
    x = np.asarray(x, float)
    out = np.zeros(len(x), bool)
    d = x.shape[1]
    # a tiny tilt of the ray keeps it off vertices and edges of axis-aligned meshes
    tilt = np.array([1.0, 1.3e-7, 1.7e-7][:d])
    for s in range(0, len(x), chunk):
        out[s:s + chunk] = (_crossings(x[s:s + chunk], verts, cells, d, tilt) % 2) == 1
    return out


def _crossings(x, V, C, d, tilt):
    if d == 2:
        a, b = V[C[:, 0]], V[C[:, 1]]
        ya, yb = a[None, :, 1], b[None, :, 1]
        y = x[:, None, 1]                 # ray along +x; half-open test counts a vertex once
        straddle = (ya > y) != (yb > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = a[None, :, 0] + (y - ya) * (b[None, :, 0] - a[None, :, 0]) / (yb - ya)
        return (straddle & (xc > x[:, None, 0])).sum(axis=1)
    # Moller-Trumbore for the ray x + s tilt, s > 0, against every triangle
    v0, v1, v2 = V[C[:, 0]], V[C[:, 1]], V[C[:, 2]]
    e1, e2 = v1 - v0, v2 - v0
    pvec = np.cross(tilt, e2)
    det = (e1 * pvec).sum(1)
    ok = np.abs(det) > 1e-300
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tvec = x[:, None, :] - v0[None]
    u = (tvec * pvec[None]).sum(2) * inv
    q = np.cross(tvec, e1[None])
    v = (q * tilt).sum(2) * inv
    s = (q * e2[None]).sum(2) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (s > 0)
    return hit.sum(axis=1)


def lattice_points(verts, cells, origin, dx, thickness):
    """Cell-centred lattice points origin + (i + 1/2) dx inside the surface and within
    `thickness` (m) of the outside: (k, d) positions, in lexicographic lattice order."""
    d = verts.shape[1]
    lo = np.floor((verts.min(0) - origin) / dx).astype(int) - 1
    hi = np.ceil((verts.max(0) - origin) / dx).astype(int) + 1
    axes = [origin[a] + (np.arange(lo[a], hi[a]) + 0.5) * dx for a in range(d)]
    g = np.stack([m.ravel() for m in np.meshgrid(*axes, indexing="ij")], axis=1)
    ins = inside(g, verts, cells)
    pts = g[ins]
    if np.isfinite(thickness) and len(pts) and (~ins).any():
        from scipy.spatial import cKDTree
        # the lattice's outside points stand for the surface: keep a shell of `thickness`
        dist, _ = cKDTree(g[~ins]).query(pts)
        pts = pts[dist - 0.5 * dx <= thickness + 1e-9 * dx]
    return pts
