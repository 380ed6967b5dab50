"""Walls that move in time ([[wall]] motion = "prescribed"): each block a rigid body carried
by a displacement d(t) and a rotation theta(t) about a centre c (moving with d), expressions
of t whose exact derivatives (parsph.expressions, Expression.derivatives) give the walls'
velocity and acceleration (docs/theory.md, "Walls that move in time"):

    x(t) = c + d(t) + R(theta(t)) (X - c),    X the block's particle as the case writes it
    v    = d' + theta' k x r,                 r = x - c - d(t), k the axis (z in 2D)
    a    = d'' + theta'' k x r + theta'^2 k x (k x r)

A block's particles are known by their global ids (a contiguous range per block, in the
order parsph.scene builds them), so nothing per particle is stored: the map from the time
t0 to t1 is applied to where the particles are.
"""
import numpy as np


def _cross_k(k, r):
    """k x r for rows r (m, d): in 2D k is z and k x r = (-r_y, r_x)."""
    if r.shape[1] == 2:
        return np.stack([-r[:, 1], r[:, 0]], axis=1)
    return np.cross(k, r)


def _rotate(k, r, angle):
    """R(angle) r about k (Rodrigues in 3D), rows r (m, d)."""
    c, s = np.cos(angle), np.sin(angle)
    if r.shape[1] == 2:
        return np.stack([c * r[:, 0] - s * r[:, 1], s * r[:, 0] + c * r[:, 1]], axis=1)
    return r * c + np.cross(k, r) * s + np.outer(r @ k, k) * (1 - c)


class RigidMotion:
    """One block's motion. displacement: per axis an Expression of t or a number (None: 0);
    rotation: an Expression or a number (None: 0); centre (d,) m; axis (3,) (3D); env: the
    other names' values ([constants], rho0, nu)."""

    def __init__(self, dim, displacement=None, rotation=None, centre=None, axis=None, env=None):
        self.dim, self.env = dim, dict(env or {})
        self.displacement = tuple(displacement) if displacement is not None else (0.0,) * dim
        self.rotation = rotation if rotation is not None else 0.0
        self.centre = np.zeros(dim) if centre is None else np.asarray(centre, float)
        k = np.array([0.0, 0.0, 1.0]) if axis is None else np.asarray(axis, float)
        self.axis = k / np.linalg.norm(k)

    def _jet(self, e, t):
        if isinstance(e, (int, float)):
            return float(e), 0.0, 0.0
        return e.derivatives("t", t=t, **{n: self.env[n] for n in e.names if n != "t"})

    def kinematics(self, t):
        """(d, d', d'') each (d,) and (theta, theta', theta'') at time t (s)."""
        j = np.array([self._jet(e, t) for e in self.displacement])
        return j[:, 0], j[:, 1], j[:, 2], self._jet(self.rotation, t)

    def place(self, X, t):
        """Where the block's particles written at X (m, d) are at time t."""
        d, _, _, (th, _, _) = self.kinematics(t)
        return self.centre + d + _rotate(self.axis, X - self.centre, th)

    def move(self, x, t0, t1):
        """Particles at x (m, d), where the motion had them at t0, carried to t1."""
        d0, _, _, (th0, _, _) = self.kinematics(t0)
        d1, _, _, (th1, _, _) = self.kinematics(t1)
        return self.centre + d1 + _rotate(self.axis, x - self.centre - d0, th1 - th0)

    def velocity(self, x, t):
        """(m, d) m/s of the particles at x at time t."""
        d, d1, _, (_, w, _) = self.kinematics(t)
        return d1 + w * _cross_k(self.axis, x - self.centre - d)

    def acceleration(self, x, t):
        """(m, d) m/s^2 of the particles at x at time t."""
        d, _, d2, (_, w, w1) = self.kinematics(t)
        r = x - self.centre - d
        kr = _cross_k(self.axis, r)
        return d2 + w1 * kr + w * w * _cross_k(self.axis, kr)


class WallMotion:
    """The prescribed motions of a case's wall blocks: [(id_lo, id_hi, RigidMotion)]."""

    def __init__(self, blocks):
        self.blocks = list(blocks)

    @classmethod
    def of_case(cls, case):
        """None if no wall block of the case moves by a prescription."""
        from parsph.expressions import compile_expression
        from parsph.scene import block_count
        env = dict(case.constants, rho0=case.physics.rho0, nu=case.physics.viscosity)
        names = set(env) | {"t"}
        offset = sum(block_count(case, b) for b in case.fluid)
        out = []
        for b in case.walls.blocks:
            n = block_count(case, b)
            if b.motion == "prescribed":
                expr = (lambda e: compile_expression(e, names) if isinstance(e, str) else float(e))
                disp = None if b.displacement is None else tuple(expr(e) for e in b.displacement)
                rot = None if b.rotation is None else expr(b.rotation)
                out.append((offset, offset + n, RigidMotion(case.dimension, disp, rot, b.centre, b.axis, env)))
            offset += n
        return cls(out) if out else None

    def _rows(self, ids):
        for lo, hi, m in self.blocks:
            rows = np.flatnonzero((ids >= lo) & (ids < hi))
            if len(rows):
                yield rows, m

    def rows(self, p):
        """(n_owned,) bool: the owned rows the motions carry."""
        out = np.zeros(p.n_owned, bool)
        for rows, _ in self._rows(p.id[:p.n_owned]):
            out[rows] = True
        return out

    def place(self, p, t):
        """The scene's particles (written at displacement and rotation 0) put where the
        motions have them at t, with their velocities (owned rows)."""
        n = p.n_owned
        for rows, m in self._rows(p.id[:n]):
            p.position[rows] = m.place(p.position[rows], t)
            p.velocity[rows] = m.velocity(p.position[rows], t)

    def move(self, p, t0, t1):
        """Owned prescribed rows carried from their place at t0 to t1, velocities at t1."""
        n = p.n_owned
        for rows, m in self._rows(p.id[:n]):
            p.position[rows] = m.move(p.position[rows], t0, t1)
            p.velocity[rows] = m.velocity(p.position[rows], t1)

    def acceleration(self, p, t):
        """(n_owned, d) m/s^2: the prescribed rows' acceleration at t, 0 elsewhere."""
        n = p.n_owned
        out = np.zeros((n, p.dim))
        for rows, m in self._rows(p.id[:n]):
            out[rows] = m.acceleration(p.position[rows], t)
        return out
