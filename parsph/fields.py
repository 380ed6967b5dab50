"""Initial fields by name: pure functions of position. x: (n, d) in m."""
import numpy as np


def taylor_green_velocity(x):
    """u = sin 2 pi x cos 2 pi y, v = -cos 2 pi x sin 2 pi y (m/s)."""
    X, Y = 2 * np.pi * x[:, 0], 2 * np.pi * x[:, 1]
    return np.stack([np.sin(X) * np.cos(Y), -np.cos(X) * np.sin(Y)], axis=1)


def taylor_green_pressure(x, rho0=1.0):
    """p = rho0 (cos 4 pi x + cos 4 pi y) / 4 (Pa), zero mean over the periodic square."""
    return rho0 * (np.cos(4 * np.pi * x[:, 0]) + np.cos(4 * np.pi * x[:, 1])) / 4


def taylor_green_3d_velocity(x):
    """The 3D Taylor-Green vortex (Brachet et al. 1983) on the periodic unit cube:
    u = sin X cos Y cos Z, v = -cos X sin Y cos Z, w = 0 with X = 2 pi x... (m/s)."""
    X, Y, Z = (2 * np.pi * x[:, k] for k in range(3))
    return np.stack([np.sin(X) * np.cos(Y) * np.cos(Z), -np.cos(X) * np.sin(Y) * np.cos(Z), np.zeros(len(x))], axis=1)


def taylor_green_3d_pressure(x, rho0=1.0):
    """Its pressure at t = 0: rho0 (cos 2X + cos 2Y)(cos 2Z + 2) / 16 (Pa)."""
    X, Y, Z = (2 * np.pi * x[:, k] for k in range(3))
    return rho0 * (np.cos(2 * X) + np.cos(2 * Y)) * (np.cos(2 * Z) + 2) / 16


def gresho_velocity(x):
    """Gresho vortex about the origin: u_theta = 5r, 2 - 5r, 0 for r < 0.2, < 0.4, beyond."""
    r = np.hypot(x[:, 0], x[:, 1])
    ut = np.where(r < 0.2, 5 * r, np.where(r < 0.4, 2 - 5 * r, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(r > 0, ut / r, 0.0)
    return np.stack([-s * x[:, 1], s * x[:, 0]], axis=1)


def gresho_pressure(x, rho0=1.0):
    """Exact Gresho pressure (Pa), with the constant chosen so that p = 0 for r >= 0.4."""
    r = np.hypot(x[:, 0], x[:, 1])
    rr = np.maximum(r, 1e-300)
    p = np.where(r < 0.2, 5 + 12.5 * r ** 2,
                 np.where(r < 0.4, 9 + 12.5 * r ** 2 - 20 * r + 4 * np.log(5 * rr), 3 + 4 * np.log(2)))
    return rho0 * (p - (3 + 4 * np.log(2)))


def elliptic_drop_velocity(x):
    """Monaghan's (1994) elliptic drop: u = -A0 x, v = +A0 y (m/s), A0 = 100 1/s."""
    return np.stack([-100.0 * x[:, 0], 100.0 * x[:, 1]], axis=1)


def elliptic_drop_pressure(x, rho0=1.0):
    """Its pressure at t = 0 for the unit circle: rho0 A0^2 (1 - r^2) / 2 (Pa), 0 outside."""
    return rho0 * 5000.0 * np.maximum(1.0 - x[:, 0] ** 2 - x[:, 1] ** 2, 0.0)


VELOCITY = {"zero": lambda x: np.zeros_like(x), "taylor_green": taylor_green_velocity, "gresho": gresho_velocity,
            "elliptic_drop": elliptic_drop_velocity, "taylor_green_3d": taylor_green_3d_velocity}
PRESSURE = {"zero": lambda x, rho0=1.0: np.zeros(len(x)), "taylor_green": taylor_green_pressure,
            "gresho": gresho_pressure, "elliptic_drop": elliptic_drop_pressure,
            "taylor_green_3d": taylor_green_3d_pressure}


def expression_values(case, x, t=None):
    """The values the case's expressions may use at the positions x (n, d) m: the coordinates
    x, y, z, [constants], rho0, nu, and the time t (s) if given."""
    return values_of(case.constants, case.physics.rho0, case.physics.viscosity, x, t)


def values_of(constants, rho0, nu, x, t=None):
    """expression_values from the parts (a case file's checked tables before the Case exists)."""
    values = dict(constants, rho0=rho0, nu=nu)
    values.update({name: x[:, a] for a, name in enumerate("xyz"[:x.shape[1]])})
    if t is not None:
        values["t"] = float(t)
    return values


def _component(e, values, n):
    """One component (n,) of a field given as a number or an expression's text."""
    from parsph.expressions import compile_expression
    if isinstance(e, str):
        out = compile_expression(e, tuple(values))(**values)
        return np.broadcast_to(np.asarray(out, float), (n,)).copy()
    return np.full(n, float(e))


def velocity_field(spec, x, values=None):
    """spec: a name in VELOCITY, or a vector of numbers or expressions' texts evaluated with
    `values` (expression_values); returns (n, d)."""
    if isinstance(spec, str):
        return VELOCITY[spec](x)
    if any(isinstance(e, str) for e in spec):
        return np.stack([_component(e, values, len(x)) for e in spec], axis=1)
    return np.broadcast_to(np.asarray(spec, float), x.shape).copy()


def hydrostatic_surface(boxes, gravity):
    """(the surface point of the hydrostatic initial pressure: the upper corner, along -g, of
    the highest of the boxes [(lower, upper)] that ask for it (m); the largest pressure this
    gives them over rho0, max over their deepest corners of g.(x - x_s) (m^2/s^2))."""
    g = np.asarray(gravity, float)
    boxes = [(np.asarray(lo, float), np.asarray(up, float)) for lo, up in boxes]
    surface = max((np.where(g < 0, up, lo) for lo, up in boxes), key=lambda s: -float(np.dot(s, g)))
    deepest = max(float(np.dot(np.where(g < 0, lo, up) - surface, g)) for lo, up in boxes)
    return surface, max(deepest, 0.0)


def hydrostatic_pressure(x, rho0, gravity, surface_point):
    """p = rho0 g . (x - x_s) (Pa), clipped at 0 above the surface; x: (n, d), gravity (d,),
    surface_point: a point of the free surface (m)."""
    return np.maximum(rho0 * (np.asarray(x) - np.asarray(surface_point)) @ np.asarray(gravity, float), 0.0)


def pressure_field(spec, x, rho0, values=None):
    """spec: a name in PRESSURE, a constant, or an expression's text evaluated with `values`
    (expression_values); returns (n,)."""
    if isinstance(spec, str) and spec in PRESSURE:
        return PRESSURE[spec](x, rho0)
    return _component(spec, values, len(x))
