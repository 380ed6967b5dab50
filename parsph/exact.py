"""Exact solutions a case declares (`[exact] solution = NAME`), for the validation and study
commands: each is a function of the resolved case, the positions and the time giving the
exact velocity and pressure. A case is compared with the solution it names, never by its
name's prefix.

    taylor_green  the Taylor-Green vortex on the periodic unit square, decaying as
                  e^{-8 pi^2 nu t} (nu = [physics] viscosity; inviscid: steady)
    gresho        the Gresho vortex (steady, inviscid)
    poiseuille    plane Poiseuille flow started from rest, driven by the body force
                  [physics] gravity along x between no-slip walls at y = channel[0] and
                  channel[1] (Morris, Fox & Zhu 1997, eq. 21: the series solution)
"""
import numpy as np

from parsph.fields import gresho_pressure, gresho_velocity, taylor_green_pressure, taylor_green_velocity

POISEUILLE_TERMS = 200       # the series' terms: its tail falls as 1/k^3, and faster once nu t / L^2 > 0


def taylor_green(case, x, t):
    """the vortex on the periodic unit square, decaying with [physics] viscosity

    (v (n, 2) m/s, p (n,) Pa) at x (n, 2) m and t s."""
    f = np.exp(-8 * np.pi ** 2 * case.physics.viscosity * t)
    return taylor_green_velocity(x) * f, taylor_green_pressure(x, case.physics.rho0) * f * f


def gresho(case, x, t):
    """the steady inviscid vortex

    (v, p) at x, t as taylor_green's."""
    return gresho_velocity(x), gresho_pressure(x, case.physics.rho0)


def poiseuille_velocity(y, t, force, nu, y0, y1, terms=POISEUILLE_TERMS):
    """u(y, t) (m/s) of plane Poiseuille flow from rest: (F / 2 nu) s (L - s) minus its sine
    series, each mode decaying at (2n+1)^2 pi^2 nu / L^2; s = y - y0, L = y1 - y0. Zero outside
    the channel."""
    L = y1 - y0
    s = np.clip(np.asarray(y, float) - y0, 0.0, L)
    u = force / (2 * nu) * s * (L - s)
    for n in range(terms):
        k = 2 * n + 1
        u -= 4 * force * L * L / (nu * np.pi ** 3 * k ** 3) * np.sin(k * np.pi * s / L) * np.exp(-k * k * np.pi ** 2 * nu * t / (L * L))
    return u


def poiseuille(case, x, t):
    """plane Poiseuille flow from rest, driven by [physics] gravity along x between no-slip
    walls at y = channel_lower and channel_upper: Morris, Fox & Zhu 1997

    (v, p) at x, t as taylor_green's; the pressure is a gauge (0)."""
    y0, y1 = case.exact.channel
    u = poiseuille_velocity(x[:, 1], t, case.physics.gravity[0], case.physics.viscosity, y0, y1)
    v = np.zeros_like(x)
    v[:, 0] = u
    return v, np.zeros(len(x))       # the pressure is uniform (a gauge)


def poiseuille_peak(case):
    """The steady centre-line speed F L^2 / (8 nu) (m/s): the scale of the profile error."""
    y0, y1 = case.exact.channel
    return abs(case.physics.gravity[0]) * (y1 - y0) ** 2 / (8 * case.physics.viscosity)


def speed_l1(x, v, t, nu):
    """PySPH's Taylor-Green error: mean | |v| - |v_e| | / mean |v_e| (x, v: (n, 2) m, m/s; t s;
    nu m^2/s), the measure its examples report and parsph is compared with."""
    X, Y = 2 * np.pi * x[:, 0], 2 * np.pi * x[:, 1]
    f = np.exp(-8 * np.pi ** 2 * nu * t)
    ve = np.stack([np.sin(X) * np.cos(Y), -np.cos(X) * np.sin(Y)], axis=1) * f
    s, se = np.linalg.norm(v, axis=1), np.linalg.norm(ve, axis=1)
    return float(np.mean(np.abs(s - se)) / np.mean(se))


SOLUTIONS = {"taylor_green": taylor_green, "gresho": gresho, "poiseuille": poiseuille}


def from_expressions(case, x, t):
    """The solution the case writes as expressions ([exact] velocity, pressure): (v, p) at x, t
    as taylor_green's; p is NaN where the case gives no pressure."""
    from parsph.fields import expression_values, pressure_field, velocity_field
    values = expression_values(case, x, t)
    v = velocity_field(case.exact.velocity, x, values)
    p = (pressure_field(case.exact.pressure, x, case.physics.rho0, values) if case.exact.pressure is not None
         else np.full(len(x), np.nan))
    return v, p


def exact(case, x, t):
    """(velocity (n, d) m/s, pressure (n,) Pa) of the solution the case declares, by name or by
    expressions, at the positions x (n, d) and time t (s); KeyError if it declares none."""
    if case.exact.velocity is not None:
        return from_expressions(case, x, t)
    if case.exact.solution not in SOLUTIONS:
        raise KeyError(f"case '{case.name}' declares no exact solution ([exact] solution)")
    return SOLUTIONS[case.exact.solution](case, x, t)
