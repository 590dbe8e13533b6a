"""kappa_hat responds to the density too: the environment term of the kappa estimator
(docs/physics.md section 10).

Magnitudes, colours and sizes depend on environment, so the galaxies of a denser region
are not a fair draw of the population and their mean kappa_hat is not zero: with the
galaxies of properties x biased by b(x), n(x, r) = nbar p(x) [1 + b(x) delta_m(r)],

    <kappa_hat>(r) = kappa(r) + b_kappa delta_m(r),   b_kappa = <kappa_hat b(x)> = b Cov(kappa_hat, b(x)/b)

(sizes/estimators/environment.py measures b_kappa / b on a catalogue). Two consequences, per bin:

1. extra kappa power b_kappa^2 P_m(k) beside the white noise N_kappa of the forecast
   (its ratio at k = 0.1 h/Mpc is reported). In the dipole's covariance it nearly
   cancels: b_kappa delta_m and Delta = (b + f mu^2) delta_m + shot come from the same
   density modes, and the estimator's odd pair weights sum a coherent pair of fields to
   zero, mode by mode (for W odd, sum_r W(r) sum_x a delta(x) c delta(x + r) = 0 for any
   even a(k), c(k)). In Wick's theorem the even cross-spectrum h = (b + f mu^2) b_kappa P_m
   enters as -h^2 (the odd Doppler one, i g, as +g^2), and P_DD b_kappa^2 P_m - h^2 leaves
   only Delta's shot noise times the environment power:

       C_env = (9 / (2 pi^2 V)) (b_kappa^2 / (3 nbar)) int dk k^2 P_m j1(kd) j1(kd');

2. a spurious dipole. b b_kappa xi_mm is even, so it reaches the dipole only through
   what breaks the symmetry between the two ends of a pair: the Delta galaxy at
   chi - s/2 and the kappa galaxy at chi + s/2 (s = d mu, the estimator's sign) carry
   amplitudes that evolve differently across the bin. To first order in s, with
   X0 = (1/2 pi^2) int dk k^2 P_m j0(kd) and X2 = (1/2 pi^2) int dk k^2 P_m j2(kd)
   (the cross-correlation (b + f/3) b_kappa X0 - (2f/3) b_kappa X2 L2(mu)),

       xi_env(d) = (d/2) b_kappa [ b G_b X0 + f G_f (X0/3 - (4/15) X2) ],
       G_b = d ln(b_kappa / b) / dchi,   G_f = d ln(b_kappa / f) / dchi,
       d/dchi = calH (1 + z) d/dz,

   computed as b_kappa G_b = b calH (1 + z) d(b_kappa/b)/dz (finite where b_kappa
   crosses zero) and b_kappa G_f = b_kappa G_b + b_kappa calH (1 + z) d ln(b/f)/dz.

   The growth D(chi - s/2) D(chi + s/2) is even to this order, so only the ratio of the
   two tracers' amplitudes enters. It is first order in d times the amplitudes' gradient
   (d/r_H-like, the order of the Doppler dipole's own (1 - 1/(calH r)) calH factor); a
   wide-angle term of the even correlation adds at O(d/r) for an end-point line of sight
   and at O((d/r)^2) for the mid-point one; neither is here (the forecast is plane
   parallel, the simulated slabs have a fixed axis). d ln b/dz = f/(1 + z) (b = b0/D, the
   preset's law; assumed for every survey), d ln f/dz by central differences.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxdipole._pytree import pytree_dataclass
from jaxdipole.cosmology import conformal_hubble_h_mpc, growth_rate
from jaxdipole.dipole.covariance import kappa_noise_power
from jaxdipole.dipole.depth import covariance_window
from jaxdipole.dipole.kernels import ForecastKernels, kk_integral
from jaxdipole.dipole.quadrature import jl_table, on_grid
from jaxdipole.power import linear_power

K_REPORT_H_MPC = 0.1  # where the extra power is compared with the white kappa noise


@pytree_dataclass
class EnvironmentTerms:
    """Per bin: b_kappa [n_bins], b_kappa^2 P_m / N_kappa at K_REPORT_H_MPC [n_bins], the
    spurious dipole [n_bins, n_d] and its covariance term [n_bins, n_d, n_d]."""

    b_kappa: jax.Array
    power_ratio: jax.Array
    xi_env: jax.Array
    cov_env: jax.Array


def correlation_multipoles(kern: ForecastKernels):
    """(X0, X2) [n_bins, n_d]: (1/2 pi^2) int dk k^2 P_m j_l(kd), l = 0, 2, linear P_m at
    the bin centres, j_l averaged over the separation shells where the forecast's are."""
    k = kern.kgrid.k_h_mpc
    w = kern.kgrid.w * k**2 * on_grid(kern.kgrid, kern.p_mpc3_h3) / (2 * jnp.pi**2)
    j0, j2 = (
        jl_table(ell, k, kern.d_mpc_h, kern.shell_width_mpc_h) if table is None else table
        for ell, table in ((0, kern.j0), (2, kern.j2))
    )
    return w @ j0.T, w @ j2.T


def spurious_dipole(d_mpc_h, b, f, bk_gb, bk_gf, x0, x2):
    """xi_env(d) = (d/2) [b (b_kappa G_b) X0 + f (b_kappa G_f) (X0/3 - (4/15) X2)]
    (module docstring) for per-bin b, f, b_kappa G_b, b_kappa G_f [n_bins] (h/Mpc) and
    X0, X2 [n_bins, n_d]."""
    col = lambda x: jnp.asarray(x)[:, None]  # noqa: E731
    d = jnp.asarray(d_mpc_h)[None, :]
    return 0.5 * d * (col(b * bk_gb) * x0 + col(f * bk_gf) * (x0 / 3 - 4.0 / 15.0 * x2))


@pytree_dataclass
class EnvironmentIntegrals:
    """What the environment terms take from the cosmology, per bin (no survey number):
    X0, X2 [n_bins, n_d] (:func:`correlation_multipoles`); i_p [n_bins, n_d, n_d] =
    int dk k^2 P_m j1 j1' (the shot-noise term's integral); p_report [n_bins] = P_m at
    K_REPORT_H_MPC; f, dlnf_dz and to_chi = calH (1 + z) (d/dchi = to_chi d/dz) [n_bins]
    at the bin centres."""

    x0: jax.Array
    x2: jax.Array
    i_p: jax.Array
    p_report: jax.Array
    f: jax.Array
    dlnf_dz: jax.Array
    to_chi: jax.Array


def environment_integrals(kern: ForecastKernels, cosmo, z_mid) -> EnvironmentIntegrals:
    """:class:`EnvironmentIntegrals` for the kernels' cosmology at the bin centres ``z_mid``."""
    z = jnp.asarray(z_mid)
    h = 1e-3  # the growth rate is smooth in z: central differences to ~1e-6
    f_lo, f, f_hi = growth_rate(cosmo, jnp.stack([z - h, z, z + h]))  # one ODE solve
    x0, x2 = correlation_multipoles(kern)
    p, p_tail = kern.p_mpc3_h3, kern.spectra_tail_mpc3_h3[:, 0]
    k, k_tail = kern.kgrid.k_smooth_h_mpc, kern.kgrid.k_tail_h_mpc
    return EnvironmentIntegrals(
        x0=x0,
        x2=x2,
        i_p=kk_integral(kern, k**2 * p, k_tail**2 * p_tail),
        p_report=linear_power(cosmo, jnp.asarray([K_REPORT_H_MPC]), z[:, None])[:, 0],
        f=f,
        dlnf_dz=(jnp.log(f_hi) - jnp.log(f_lo)) / (2 * h),
        to_chi=conformal_hubble_h_mpc(cosmo, z) * (1 + z),
    )


def gradient_terms(env: EnvironmentIntegrals, z_mid, b_kappa_over_b, slope_dz):
    """(b_kappa G_b / b, b_kappa G_f / b) [n_bins] in h/Mpc (module docstring), from
    b_kappa / b and its slope in z: finite where b_kappa crosses zero, as their product
    with b_kappa is."""
    ratio = jnp.asarray(b_kappa_over_b)
    g_b = env.to_chi * jnp.asarray(slope_dz)
    g_f = g_b + ratio * env.to_chi * (env.f / (1 + z_mid) - env.dlnf_dz)  # d ln b/dz = f/(1+z)
    return g_b, g_f


def environment_terms(
    kern: ForecastKernels,
    integ,
    numbers,
    cosmo,
    z_mid,
    b_kappa_over_b,
    slope_dz,
    noise: str,
) -> EnvironmentTerms:
    """The environment term's numbers per bin (module docstring) at the bin centres
    ``z_mid``, for the estimator's b_kappa / b and its slope in z."""
    env = environment_integrals(kern, cosmo, z_mid)
    return environment_terms_from(env, integ, numbers, z_mid, b_kappa_over_b, slope_dz, noise)


def environment_terms_from(
    env: EnvironmentIntegrals, integ, numbers, z_mid, b_kappa_over_b, slope_dz, noise: str
) -> EnvironmentTerms:
    """:func:`environment_terms` from the cosmology's :class:`EnvironmentIntegrals`: only
    the survey's numbers enter here."""
    b, f = numbers.b, numbers.f
    b_kappa = b * jnp.asarray(b_kappa_over_b)
    g_b, g_f = gradient_terms(env, jnp.asarray(z_mid), b_kappa_over_b, slope_dz)
    xi_env = spurious_dipole(integ.d_mpc_h, b, f, b * g_b, b * g_f, env.x0, env.x2)
    ratio = b_kappa**2 * env.p_report / kappa_noise_power(numbers, noise)
    vol = integ.vol_per_deg2_mpc3_h3 * numbers.area_deg2
    pre = 9.0 / (2 * jnp.pi**2 * vol) * b_kappa**2 / (3 * numbers.nbar_h3_mpc3)
    cov = pre[:, None, None] * env.i_p
    win = covariance_window(integ)
    if win is not None:
        cov = cov * win
    return EnvironmentTerms(b_kappa=b_kappa, power_ratio=ratio, xi_env=xi_env, cov_env=cov)
