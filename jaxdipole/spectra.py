"""Matter and velocity-divergence power spectra: linear, halofit, Bel et al. 2019, Jennings 2012.

Every spectrum the forecast uses is one of three, with theta = -div v / (f calH) so that
all three equal P_lin in linear theory (docs/physics.md section 6):

    P_dd(k, z)   density auto          (the Delta-Delta power)
    P_dt(k, z)   density-divergence    (the Delta-kappa cross power)
    P_tt(k, z)   divergence auto       (the kappa-kappa power)

Options (``SPECTRA``):
    'linear'       P_dd = P_dt = P_tt = P_lin (the paper's choice);
    'halofit'      P_dd from halofit (Takahashi et al. 2012, ApJ 761, 152, Appendix A),
                   P_dt = P_tt = P_lin;
    'bel2019'      P_dd halofit; Bel et al. 2019 (A&A 622, A109) Eqs. (13)-(14):
                   P_tt = P_lin exp(-k (a1 + a2 k + a3 k^2)),
                   P_dt = sqrt(P_dd P_lin) exp(-k / k_d - b k^6), coefficients linear or
                   quadratic in sigma_8(z) (:func:`bel2019_coefficients`);
    'jennings2012' P_dd halofit; Jennings 2012 (MNRAS 427, L25) with the redshift scaling
                   of Jennings, Baugh & Pascoli 2011: P_xy(k, z) = c(z)^2 [F_xy(P_0) - P_0]
                   + P_dd(k, z), F_xy(P) = (a0 sqrt(P) + a1 P^2) / (a2 + a3 P), P_0 the
                   halofit P_dd at z = 0, c = (g + g^2 + g^3) / 3 with g = D(z)/D(0),
                   used at k >= 0.01 h/Mpc (``JENNINGS_K_MIN_H_MPC``), P_dd below.

All are pure and differentiable in the cosmology and z. Nothing is cached.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxdipole._gauss import gauss_legendre
from jaxdipole.cosmology import Cosmology, efunc, growth_factor
from jaxdipole.errors import ConfigError
from jaxdipole.power import PowerTable, linear_power_z0

SPECTRA = ("linear", "halofit", "bel2019", "jennings2012")
# sigma_8(z) the velocity fits were made at (docs/physics.md section 6, "Limits and where
# the fits stop"): outside it Bel et al.'s damping exponent turns negative (P_tt grows
# without bound: S/N ~ 2e4 at z = 3-5) and Jennings' sqrt(P) term dominates
VELOCITY_FIT_SIGMA8_Z = (0.4, 0.9)


def check_velocity_fit_range(spectra: str, cosmo: Cosmology, z_edges) -> None:
    """Refuse the velocity fits ('bel2019', 'jennings2012') on bins whose sigma_8(z) leaves
    VELOCITY_FIT_SIGMA8_Z, naming the option, the redshift and sigma_8 there."""
    if spectra not in ("bel2019", "jennings2012"):
        return
    z = np.asarray([max(z_edges), min(z_edges)], dtype=float)  # sigma_8(z) falls with z
    s8 = float(cosmo.sigma8) * np.asarray(growth_factor(cosmo, z))
    lo, hi = VELOCITY_FIT_SIGMA8_Z
    for zz, s in zip(z, s8):
        if not lo <= s <= hi:
            raise ConfigError(
                f"'spectra' = {spectra!r}: its velocity fits hold for sigma_8(z) in "
                f"[{lo:g}, {hi:g}]; the survey's bins reach z = {zz:g}, where sigma_8(z) = "
                f"{s:.3f} (use 'halofit' or 'linear' there)",
                fields=("spectra",),
            )


# sigma^2(R) for halofit: Gauss-Legendre in ln k over [1e-4, 1e3] h/Mpc. The Gaussian
# filter kills k > 5 / R; the nonlinear scale of z <= 3 has R > 0.05 Mpc/h, so the
# range is complete there; below 1e-4 h/Mpc Delta^2 < 1e-7.
_HF_NODES = 512
_HF_LNK_LO, _HF_LNK_HI = np.log(1e-4), np.log(1e3)
# ln R grid on which sigma(R) = 1 is bracketed before Newton refines it.
_HF_LNR_GRID = np.linspace(np.log(1e-3), np.log(50.0), 120)
_HF_NEWTON = 4

# Jennings 2012 coefficients (a0, a1, a2, a3) for P_dt and P_tt, P in (Mpc/h)^3.
JENNINGS_DT = (-12483.8, 2.554, 1381.29, 2.540)
JENNINGS_TT = (-12480.5, 1.824, 2165.87, 1.796)
# Below this k the Jennings fit is not used (P_dt = P_tt = P_dd there): its sqrt(P) term
# pulls it below linear theory where P_0 is small (-22% at k = 1e-3 h/Mpc, z = 0.15),
# and the 1 Gpc/h boxes it was fitted on have no modes below k_f ~ 0.006 h/Mpc.
JENNINGS_K_MIN_H_MPC = 0.01


def check_spectra(spectra: str) -> None:
    if spectra not in SPECTRA:
        raise ConfigError(f"spectra {spectra!r}: must be one of {', '.join(SPECTRA)}")


def _hf_nodes():
    x, w = gauss_legendre(_HF_NODES)
    lnk = 0.5 * (_HF_LNK_HI - _HF_LNK_LO) * (x + 1.0) + _HF_LNK_LO
    return jnp.exp(lnk), 0.5 * (_HF_LNK_HI - _HF_LNK_LO) * w


def _ln_sigma2_and_slopes(delta2_lin, w, k, ln_r):
    """ln sigma^2(R), d ln sigma^2 / d ln R and d^2 ln sigma^2 / d ln R^2 (Gaussian filter).

    ``delta2_lin`` [..., n_k] on the nodes ``k`` with weights ``w`` (d ln k); ``ln_r`` [...].
    """
    y2 = (k * jnp.exp(ln_r)[..., None]) ** 2
    e = delta2_lin * jnp.exp(-y2) * w
    s0 = jnp.sum(e, axis=-1)
    s1 = jnp.sum(e * (-2.0 * y2), axis=-1)
    s2 = jnp.sum(e * (-4.0 * y2 + 4.0 * y2**2), axis=-1)
    d1 = s1 / s0
    return jnp.log(s0), d1, s2 / s0 - d1**2


def _scale(d2_nodes):
    """(k_sigma, n_eff, C, resolved) from Delta^2_lin on the sigma(R) nodes, [..., n_k]."""
    k, w = _hf_nodes()
    grid = jnp.asarray(_HF_LNR_GRID)
    ln_s2_grid = _ln_sigma2_and_slopes(d2_nodes[..., None, :], w, k, grid)[0]
    resolved = ln_s2_grid[..., 0] > 0.0
    # ln sigma^2 falls with ln R: interpolate the root of -ln sigma^2 (increasing).
    ln_r = jnp.vectorize(lambda ys: jnp.interp(0.0, -ys, grid), signature="(n)->()")(ln_s2_grid)
    for _ in range(_HF_NEWTON):
        ln_s2, d1, _ = _ln_sigma2_and_slopes(d2_nodes, w, k, ln_r)
        ln_r = jnp.clip(ln_r - ln_s2 / d1, grid[0], grid[-1])
    _, d1, d2c = _ln_sigma2_and_slopes(d2_nodes, w, k, ln_r)
    return jnp.exp(-ln_r), -3.0 - d1, -d2c, resolved


def halofit_scale(cosmo: Cosmology, z, table: PowerTable | None = None):
    """(k_sigma [h/Mpc], n_eff, C, resolved) of Takahashi et al. 2012 Eqs. (A4)-(A5) at each z.

    sigma(R) = 1 is bracketed on a ln R grid (1e-3 to 50 Mpc/h) and refined by Newton in
    ln R, which is differentiated through (its fixed point's derivative is the implicit one).
    ``resolved`` is False where sigma < 1 at every R >= 1e-3 Mpc/h (sigma_8(z) <~ 0.05): no
    scale the forecast uses is nonlinear, R is clamped there and :func:`halofit_power`
    drops the one-halo term (whose y = k R -> 0 limit is zero) instead of evaluating it at
    the clamp.
    """
    z = jnp.asarray(z, dtype=float)
    k, _ = _hf_nodes()
    d2 = k**3 * linear_power_z0(cosmo, k, table, extrapolate=True) / (2 * np.pi**2)
    return _scale(d2 * growth_factor(cosmo, z)[..., None] ** 2)


def _halofit(cosmo, k, p_lin, d2_nodes, zc):
    """Takahashi et al. 2012 Eqs. (A1)-(A13) for P_lin [..., n_k] at k [n_k] and redshifts
    zc [..., 1], given Delta^2_lin on the sigma(R) nodes [..., n_nodes]."""
    k_sigma, n, c, resolved = (x[..., None] for x in _scale(d2_nodes))
    om = cosmo.Omega_m * (1.0 + zc) ** 3 / efunc(cosmo, zc) ** 2
    a_n = 10 ** (1.5222 + 2.8553 * n + 2.3706 * n**2 + 0.9903 * n**3 + 0.2250 * n**4 - 0.6038 * c)
    b_n = 10 ** (-0.5642 + 0.5864 * n + 0.5716 * n**2 - 1.5474 * c)
    c_n = 10 ** (0.3698 + 2.0404 * n + 0.8161 * n**2 + 0.5869 * c)
    gamma_n = 0.1971 - 0.0843 * n + 0.8460 * c
    alpha_n = jnp.abs(6.0835 + 1.3373 * n - 0.1959 * n**2 - 5.5274 * c)
    beta_n = 2.0379 - 0.7354 * n + 0.3157 * n**2 + 1.2490 * n**3 + 0.3980 * n**4 - 0.1682 * c
    nu_n = 10 ** (5.2105 + 3.6902 * n)
    f1, f2, f3 = om**-0.0307, om**-0.0585, om**0.0743  # flat LambdaCDM (Smith et al. 2003 C17)
    y = k / k_sigma
    d2_lin = k**3 * p_lin / (2 * np.pi**2)
    d2_q = d2_lin * (1 + d2_lin) ** beta_n / (1 + alpha_n * d2_lin) * jnp.exp(-(y / 4 + y**2 / 8))
    d2_h = a_n * y ** (3 * f1) / (1 + b_n * y**f2 + (c_n * f3 * y) ** (3 - gamma_n))
    d2_h = jnp.where(resolved, d2_h / (1 + nu_n / y**2), 0.0)
    return (d2_q + d2_h) * 2 * np.pi**2 / k**3


def _linear_parts(cosmo, k, z, table):
    """(P_lin(k, 0) [n_k], Delta^2_lin(0) on the sigma nodes, D(z) [..., 1]): one growth
    integration for every spectrum of a call."""
    nodes, _ = _hf_nodes()
    p0 = linear_power_z0(cosmo, k, table, extrapolate=True)
    d2 = nodes**3 * linear_power_z0(cosmo, nodes, table, extrapolate=True) / (2 * np.pi**2)
    return p0, d2, growth_factor(cosmo, z)[..., None]


def halofit_power(cosmo: Cosmology, k_h_mpc, z, table: PowerTable | None = None):
    """Nonlinear P_dd(k, z) in (Mpc/h)^3, Takahashi et al. 2012 Eqs. (A1)-(A13), w = -1.

    Parameters
    ----------
    cosmo : Cosmology
    k_h_mpc : array_like
        Wavenumbers in h/Mpc, [n_k].
    z : array_like
        Redshifts, any shape [...].
    table : PowerTable or None
        The linear spectrum's table (None: Eisenstein-Hu).

    Returns
    -------
    jax.Array
        [..., n_k], in (Mpc/h)^3.
    """
    k = jnp.asarray(k_h_mpc, dtype=float)
    z = jnp.asarray(z, dtype=float)
    p0, d2, g = _linear_parts(cosmo, k, z, table)
    return _halofit(cosmo, k, p0 * g**2, d2 * g**2, z[..., None])


def bel2019_coefficients(sigma8_z):
    """(a1, a2, a3, 1/k_d [Mpc/h], b [(Mpc/h)^6]) of Bel et al. 2019 Eqs. (13)-(14).

    b is quadratic in sigma_8(z) as in the implementations this was compared with (one
    other uses it linearly; at k = 0.3 h/Mpc that changes P_dt by < 2e-4).
    """
    s = sigma8_z
    return (
        -0.817 + 3.198 * s,
        0.877 - 4.191 * s,
        -1.199 + 4.629 * s,
        -0.017 + 1.496 * s**2,
        0.091 + 0.702 * s**2,
    )


def bel2019_suppression(k_h_mpc, sigma8_z):
    """(P_tt / P_lin, P_dt / sqrt(P_dd P_lin)) of Bel et al. 2019 Eqs. (13)-(14)."""
    k = jnp.asarray(k_h_mpc, dtype=float)
    a1, a2, a3, inv_kd, b = bel2019_coefficients(sigma8_z)
    return jnp.exp(-k * (a1 + a2 * k + a3 * k**2)), jnp.exp(-k * inv_kd - b * k**6)


def _jennings(p, coeffs):
    a0, a1, a2, a3 = coeffs
    return (a0 * jnp.sqrt(p) + a1 * p**2) / (a2 + a3 * p)


def spectra_table(
    cosmo: Cosmology, k_h_mpc, z, spectra: str = "linear", table: PowerTable | None = None
):
    """(P_dd, P_dt, P_tt) stacked on axis -2: [..., 3, n_k] for k [n_k] and z [...].

    P_dt and P_tt are clipped at zero: the Jennings fit turns negative where P_0 < ~250
    (Mpc/h)^3 (k > ~0.6 h/Mpc at z = 0), beyond the k < 0.5-0.7 h/Mpc it was fitted on,
    and velocities there are incoherent; the clip keeps the covariance positive definite.

    Parameters
    ----------
    cosmo : Cosmology
    k_h_mpc : array_like
        Wavenumbers in h/Mpc, [n_k].
    z : array_like
        Redshifts, any shape [...].
    spectra : str
        One of ``SPECTRA`` (module docstring): "linear" (every P the linear P_m),
        "halofit" (halofit P_dd, linear velocities), "bel2019" (Bel et al. 2019 velocity
        spectra on halofit P_dd) or "jennings2012" (Jennings 2012's fits).
    table : PowerTable or None
        The linear spectrum's table (None: Eisenstein-Hu).

    Returns
    -------
    jax.Array
        [..., 3, n_k] in (Mpc/h)^3: density-density, density-velocity divergence and
        velocity-velocity.
    """
    check_spectra(spectra)
    k = jnp.asarray(k_h_mpc, dtype=float)
    z = jnp.asarray(z, dtype=float)
    p0, d2, g = _linear_parts(cosmo, k, z, table)
    p_lin = p0 * g**2
    if spectra == "linear":
        return jnp.stack([p_lin, p_lin, p_lin], axis=-2)
    p_dd = _halofit(cosmo, k, p_lin, d2 * g**2, z[..., None])
    if spectra == "halofit":
        return jnp.stack([p_dd, p_lin, p_lin], axis=-2)
    if spectra == "bel2019":
        tt, dt = bel2019_suppression(k, cosmo.sigma8 * g)
        return jnp.stack([p_dd, jnp.sqrt(p_dd * p_lin) * dt, p_lin * tt], axis=-2)
    p_0 = _halofit(cosmo, k, p0, d2, jnp.zeros((1,)))
    c2 = ((g + g**2 + g**3) / 3.0) ** 2
    fitted = k >= JENNINGS_K_MIN_H_MPC

    def fit(coeffs):
        return jnp.where(fitted, jnp.maximum(c2 * (_jennings(p_0, coeffs) - p_0) + p_dd, 0.0), p_dd)

    return jnp.stack([p_dd, fit(JENNINGS_DT), fit(JENNINGS_TT)], axis=-2)
