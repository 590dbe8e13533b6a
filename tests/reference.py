"""Independent reference for the k-integrals: adaptive scipy quadrature on the same P(k).

Shares no code with jaxdipole's quadrature: scipy.special.spherical_jn for j1 and
scipy.integrate.quad_vec (adaptive Gauss-Kronrod) over [K_MIN, K_MAX_REF] with
K_MAX_REF = 60 h/Mpc, six times the production grid's cut-off, so it also tests the
truncation and the grid's ultraviolet tail. Beyond K_MAX_REF the one integral that
still matters (the diagonal of int k^2 P j1^2, integrand -> P/(2 d^2)) is added by quad
of that asymptotic form, accurate there to ~1/(K_MAX_REF d) of a piece that is itself
< 1e-4 of the total. P_m(k, z) is the same function, sampled on 6000 ln k points and
interpolated with a cubic spline (interpolation error < 1e-8), because quad_vec calls
its integrand point by point.
"""

from __future__ import annotations

import numpy as np
from scipy import integrate, interpolate, special

import jaxdipole as jd

K_MIN = 1e-6
K_MAX_REF = 60.0


def power_spline(cosmo, z, table=None):
    lnk = np.linspace(np.log(K_MIN), np.log(2e4), 6000)
    p = np.asarray(jd.linear_power(cosmo, np.exp(lnk), z, table, extrapolate=True))
    spline = interpolate.CubicSpline(lnk, np.log(p))
    return lambda k: np.exp(spline(np.log(k)))


def reference_integrals(cosmo, z, d, table=None, epsrel=1e-10):
    """(I_nu [n_d], int P^2 j1 j1, int k^2 P j1 j1, int P j1 j1 [n_d, n_d]) by quad_vec."""
    d = np.asarray(d, dtype=float)
    n = d.size
    pk = power_spline(cosmo, z, table)

    def integrand(k):
        p = pk(k)
        j = special.spherical_jn(1, k * d)
        jj = np.outer(j, j).ravel()
        return np.concatenate([k * p * j, p * p * jj, k * k * p * jj, p * jj])

    # Breakpoints keep each adaptive interval to a few oscillations of j1(k d_max).
    points = np.concatenate([np.geomspace(K_MIN, 0.01, 8), np.arange(0.05, K_MAX_REF + 1e-9, 0.25)])
    total = np.zeros(n + 3 * n * n)
    for lo, hi in zip(points[:-1], points[1:]):
        total += integrate.quad_vec(integrand, lo, hi, epsrel=epsrel, epsabs=0.0, limit=400)[0]
    rest = total[n:].reshape(3, n, n)
    tail, _ = integrate.quad(
        lambda lnk: pk(np.exp(lnk)) * np.exp(lnk), np.log(K_MAX_REF), np.log(2e4)
    )
    rest[1] += np.diag(tail / (2 * d**2))
    return total[:n], rest[0], rest[1], rest[2]
