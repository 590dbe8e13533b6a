"""The full-sky (wide-angle) dipole for the estimator's line of sight (docs/physics.md section 1).

Linear theory, Delta = b delta - (1/calH) d_r(V.n) and kappa_v = -(1 - 1/(calH r)) V.n (the
paper's Eqs. (Delta) and (kappa_v); n points away from the observer), for a number-count
galaxy at x1 = r1 n1 and a kappa galaxy at x2 = r2 n2, d = x2 - x1 = d dhat. With
V = grad psi, psi(k) = f calH delta(k) / k^2, and J_l(d) = (1/(2 pi^2)) int dk k P(k) j_l(k d),
the exact correlation is (section 1 derives it)

    xi(x1, x2) = A2 f2 calH2 (D2 / D1) { b1 J1 mu2
                 + f1 [ (J1 + J3) (2 cos(theta) mu1 + mu2) / 5 - J3 mu1^2 mu2 ] },

with mu_i = n_i . dhat, cos(theta) = n1 . n2, A = 1 - 1/(calH r), the J_l at the number-count
galaxy's redshift. In the plane-parallel limit (n1 = n2) it is
(b + 3f/5) J1 L1(mu) - (2/5) f J3 L3(mu) times A f calH: the flat-sky dipole and octupole.

The paper's estimator takes the line of sight at the number-count galaxy: beta is the angle
between d and n1 (its Eq. (dipole)). With that galaxy at the bin centre r and mu = mu1, the
counted estimator's mean is <xi(mu) mu W(mu)> / <mu^2 W(mu)>, W the pair-count window of
depth.py (1 for depth 'infinite'). Writing it as

    xi_hat = A f calH / (2 pi^2) [ b g_b I_b + f (g_f1 I_f + g_f3 I_f3) ]

in the flat-sky integrals of kernels.py (I_b = J1, I_f = (3/5) J1, I_f3 = (2/5) J3 in linear
theory, times 2 pi^2), :func:`sky_coefficients` gives g_b, g_f1, g_f3 by Gauss-Legendre in
mu over [-u, u], u = min(1, L/d). Flat sky: g_b = g_f1 = 1 and g_f3 = -<mu L3 W>/<mu^2 W>
(the octupole leakage). The kappa galaxy's redshift follows from r2 by Newton's method, and
its A, f, calH and D from the cosmology (interpolated in r from 32 Chebyshev nodes per bin),
so evolution across the pair is included; the survey's
f is the one at the bin centre and is carried to z2 by the cosmology's f(z2) / f(z).
To second order in eps = d / r, for depth 'infinite' (a1 = dlnQ/dlnr, a2 = r^2 Q'' / (2 Q),
Q = A f calH D, the kappa galaxy's factor),

    g_b  = 1 + (3/5) (a1 + a2 - 1) eps^2,
    g_f1 = 1 + (a1/3 + 3 a2/5 - 1/3) eps^2,
    g_f3 = -(1/7) (a1 + 6 a2/5 - 1) eps^2,

and no odd power of eps (tests/dipole/test_wide_angle.py holds the code to it).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole.constants import HUBBLE_DISTANCE_MPC_H
from jaxdipole.cosmology import (
    Cosmology,
    comoving_distance_mpc_h,
    conformal_hubble_h_mpc,
    efunc,
    growth,
)
from jaxdipole.dipole.doppler import doppler_coefficient

SKIES = ("full", "flat")
N_MU = 48  # Gauss-Legendre nodes on each half of [-u, u]: 1e-12 for d / r <= 0.7
_MU_X, _MU_W = np.polynomial.legendre.leggauss(N_MU)


def redshift_at_distance(cosmo: Cosmology, r_mpc_h, z_guess, steps: int = 8):
    """z(r) by Newton's method on r(z) - r = 0 (dr/dz = c / H): ``steps`` from z_guess
    converge to 1e-13 for |r - r(z_guess)| < 0.7 r; differentiable through the steps."""
    z0 = jnp.asarray(z_guess, dtype=float) * jnp.ones_like(r_mpc_h)

    def step(_, z):
        z = z - (comoving_distance_mpc_h(cosmo, z) - r_mpc_h) * efunc(cosmo, z) / (
            HUBBLE_DISTANCE_MPC_H
        )
        return jnp.maximum(z, 1e-8)

    # one traced step, not eight: the compile time of every full-sky forecast
    return jax.lax.fori_loop(0, steps, step, z0)


def kappa_factor(cosmo: Cosmology, z, r_mpc_h=None, epsilon_z=0.0):
    """Q = A f calH D at z, A = 1 - 1/(calH r) - epsilon_z (1 + z) (dipole/doppler.py; the
    last term the estimator's redshift response, 0 for its response to a magnification):
    the kappa galaxy's factor (calH in h/Mpc, so Q in h/Mpc). ``r_mpc_h`` defaults to r(z)."""
    calh = conformal_hubble_h_mpc(cosmo, z)
    r = comoving_distance_mpc_h(cosmo, z) if r_mpc_h is None else r_mpc_h
    d, f = growth(cosmo, z)
    return doppler_coefficient(calh, r, epsilon_z * (1.0 + z)) * f * calh * d


def pair_terms(mu1, mu2, cos_theta):
    """The geometric factors of b J1, f J1 and f J3 in xi(x1, x2) (module docstring)."""
    common = (2.0 * cos_theta * mu1 + mu2) / 5.0
    return mu2, common, common - mu1**2 * mu2


def pair_correlation(
    cosmo: Cosmology, b1, z1, r1, r2, cos_theta, d, j1, j3, z_j, z2=None, epsilon_z=0.0
):
    """xi(x1, x2) of the module docstring (dimensionless) for a number-count galaxy at
    comoving distance r1 (redshift z1, bias b1) and a kappa galaxy at r2, cos_theta apart,
    d = |x2 - x1|; j1, j3 are 2 pi^2 J_l at d with P at redshift z_j (Mpc/h)^2. f at both
    ends from the cosmology; the kappa galaxy's redshift ``z2`` from r2 by Newton's method
    unless given (a catalogue knows it); ``epsilon_z`` the kappa estimator's redshift
    response at the kappa galaxy (:func:`kappa_factor`). The independent full-sky form the
    tests check against COFFE."""
    mu1 = (r2 * cos_theta - r1) / d
    mu2 = (r2 - r1 * cos_theta) / d
    if z2 is None:
        z2 = redshift_at_distance(cosmo, r2, z1)
    q2 = kappa_factor(cosmo, z2, r2, epsilon_z)
    d1, f1 = growth(cosmo, z1)
    dj = growth(cosmo, z_j)[0]
    tb, tf1, tf3 = pair_terms(mu1, mu2, cos_theta)
    pref = q2 * d1 / dj**2 / (2.0 * np.pi**2)
    return pref * (b1 * j1 * tb + f1 * (j1 * tf1 + j3 * tf3))


def mean_distance_multipoles(cosmo: Cosmology, b, z_mean, d_mpc_h, j1, j3, n_mu: int = 96):
    """(xi_1, xi_3) [n_d] of :func:`pair_correlation` in COFFE's pair coordinates: mean
    distance rbar = r(z_mean), r_1,2 = rbar -+ d mu / 2, xi_l = (2l + 1)/2 int dmu L_l(mu) xi
    (Gauss-Legendre, n_mu nodes); j1, j3 [n_d] as in pair_correlation, P at z_mean. The
    full-sky form the COFFE comparison and examples/wide_angle.py use."""
    d = jnp.asarray(d_mpc_h)[:, None]
    x, w = np.polynomial.legendre.leggauss(n_mu)
    mu = jnp.asarray(x)[None, :]
    rb = comoving_distance_mpc_h(cosmo, z_mean)
    r1, r2 = rb - d * mu / 2, rb + d * mu / 2
    cos_theta = (r1**2 + r2**2 - d**2) / (2 * r1 * r2)
    z1 = redshift_at_distance(cosmo, r1, z_mean)
    xi = pair_correlation(
        cosmo,
        b,
        z1,
        r1,
        r2,
        cos_theta,
        d,
        jnp.asarray(j1)[:, None],
        jnp.asarray(j3)[:, None],
        z_mean,
    )
    return 1.5 * jnp.sum(w * xi * x, axis=1), 3.5 * jnp.sum(
        w * xi * 0.5 * (5 * x**3 - 3 * x), axis=1
    )


def window_nodes(x, shape):
    """Gauss-Legendre nodes and weights in mu on [-u, 0] and [0, u], u = min(1, 1/x), the
    weights times the slab window (1 - x |mu|) (depth.py), for x = d / L broadcast to
    ``shape`` [..., 1]; x None: no window, u = 1. Exact for polynomials of degree
    2 N_MU - 1 on each half, where the window has no kink."""
    x = None if x is None else jnp.broadcast_to(x, shape)
    u = jnp.ones(shape) if x is None else jnp.minimum(1.0, 1.0 / jnp.maximum(x, 1e-300))
    half = 0.5 * u * (_MU_X + 1.0)
    w_half = 0.5 * u * _MU_W
    mu = jnp.concatenate([-half, half], axis=-1)
    w = jnp.concatenate([w_half, w_half], axis=-1)
    return mu, (w if x is None else w * (1.0 - x * jnp.abs(mu)))


def projected(mu, w, ratio, mu2, cos_theta):
    """(g_b, g_f1, g_f3): the counted estimator's <xi mu W> / <mu^2 W> of each term of
    :func:`pair_terms`, in units of the flat-sky integrals I_b, I_f, I_f3 (module
    docstring); ``ratio`` the kappa galaxy's Q over the bin centre's."""
    tb, tf1, tf3 = pair_terms(mu, mu2, cos_theta)
    norm = jnp.sum(w * mu**2, axis=-1)

    def moment(t):
        return jnp.sum(w * mu * ratio * t, axis=-1) / norm

    return moment(tb), (5.0 / 3.0) * moment(tf1), 2.5 * moment(tf3)


def sky_coefficients(cosmo: Cosmology, z_mid, r_mpc_h, d_eff_mpc_h, depth_mpc_h, windowed: bool):
    """(g_b, g_f1, g_f3) [n_bins, n_d] of the module docstring for the estimator's line of
    sight at the number-count galaxy, that galaxy at the bin centre (z_mid, r [n_bins]),
    separations d_eff [n_d]; ``windowed``: the slab window of radial extent depth [n_bins]."""
    r = jnp.asarray(r_mpc_h)[:, None, None]
    d = jnp.asarray(d_eff_mpc_h)[None, :, None]
    shape = (r.shape[0], d.shape[1], 1)
    x = d / jnp.asarray(depth_mpc_h)[:, None, None] if windowed else None
    mu, w = window_nodes(x, shape)
    r2 = jnp.sqrt(r**2 + d**2 + 2.0 * r * d * mu)
    zc = jnp.asarray(z_mid)[:, None, None]
    # A2 f2 calH2 (D2 / D1) over the bin centre's A f calH
    # the kappa galaxies and the bin centre from one interpolant (one growth integration to
    # compile), so that the ratio is exactly 1 at d = 0
    flat = jnp.concatenate([r2.reshape(r.shape[0], -1), r[:, :, 0]], axis=-1)
    q = kappa_factor_interpolated(cosmo, zc[:, 0, 0], r[:, 0, 0], jnp.max(d), flat)
    ratio = q[:, :-1].reshape(r2.shape) / q[:, -1:, None]
    return projected(mu, w, ratio, (r * mu + d) / r2, (r + d * mu) / r2)


N_CHEB = 32
_CHEB_T = np.cos((2 * np.arange(N_CHEB) + 1) * np.pi / (2 * N_CHEB))
# c_n = (2 / N) sum_j q(t_j) T_n(t_j), c_0 halved: the series through the N nodes
_CHEB_COEF = (2.0 / N_CHEB) * np.cos(np.outer(np.arange(N_CHEB), np.arccos(_CHEB_T)))
_CHEB_COEF[0] *= 0.5


def chebyshev_series(coef, x):
    """sum_n coef[..., n] T_n(x) by Clenshaw's recurrence, for x [..., m] and coef
    [..., N] (broadcast over the leading axes): stable for |x| <= 1."""
    b1 = b2 = jnp.zeros_like(x)
    for n in range(coef.shape[-1] - 1, 0, -1):
        b1, b2 = coef[..., n : n + 1] + 2.0 * x * b1 - b2, b1
    return coef[..., :1] + x * b1 - b2


def kappa_factor_interpolated(cosmo: Cosmology, z_mid, r_mpc_h, d_max_mpc_h, r2_mpc_h):
    """Q = A f calH D of :func:`kappa_factor` at the distances r2 [n_bins, ...], by the
    Chebyshev interpolant through N_CHEB Chebyshev nodes in r over [r - d_max, r + d_max]
    per bin (r [n_bins] the bin centres): the growth ODE and Newton's method then run at
    n_bins x 32 points instead of at every (d, mu) node. Q is smooth there (its nearest
    singularity is A's pole at r = 0, at least 0.1 d_max below the interval for
    d_max <= 0.9 r), so 32 nodes hold it to 1e-10 (tests/dipole/test_wide_angle.py).
    The series (Clenshaw) rather than the barycentric form of the same polynomial: no
    division per (node, query), a quarter of the cost."""
    r = jnp.asarray(r_mpc_h)[:, None]
    nodes = r + d_max_mpc_h * _CHEB_T[None, :]
    z_nodes = redshift_at_distance(cosmo, nodes, jnp.asarray(z_mid)[:, None])
    q_nodes = kappa_factor(cosmo, z_nodes, nodes)  # [n_bins, N_CHEB]
    shape = r2_mpc_h.shape
    x = (r2_mpc_h.reshape(shape[0], -1) - r) / d_max_mpc_h  # [n_bins, m]
    return chebyshev_series(q_nodes @ _CHEB_COEF.T, x).reshape(shape)


def with_depth(cosmo: Cosmology, z_mid, integ, depth_mpc_h):
    """``integ`` (ForecastIntegrals) with the bins' radial extent replaced, and for sky
    'full' the coefficients recomputed, since they hold the window (dipole/zbins.py's
    sub-shells keep their bin's depth)."""
    integ = dataclasses.replace(integ, depth_mpc_h=depth_mpc_h)
    if integ.sky != "full":
        return integ
    g_b, g_f1, g_f3 = sky_coefficients(
        cosmo, z_mid, integ.r_mpc_h, integ.d_eff_mpc_h, depth_mpc_h, integ.depth == "slab"
    )
    return dataclasses.replace(integ, sky_b=g_b, sky_f1=g_f1, sky_f3=g_f3)
