"""Flat LambdaCDM background, linear growth and linear matter power spectrum.

Pure functions ``f(cosmo, z, ...)`` of a :class:`Cosmology` pytree. Units (see
docs/conventions.md): lengths in Mpc/h, wavenumbers in h/Mpc, the conformal Hubble
rate calH = a H / c in h/Mpc, P(k) in (Mpc/h)^3.

The public functions are jit-compiled: called eagerly (a survey's nbar from its dN/dz, a
check of its geometry) each is one compiled call instead of dozens of small ones, and the
growth ODE's scan is not traced again on every call. Nothing here caches: jax-cosmo keeps distance and growth tables in a mutable
``_workspace`` that leaks tracers under jit (its issues #140, #145), so the background
and growth are integrated here with fixed quadratures on every call, and jax-cosmo is
used only for its (pure) Eisenstein-Hu transfer function.
"""

from __future__ import annotations

import warnings

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from jaxdipole._gauss import gauss_legendre
from jaxdipole._pytree import pytree_dataclass, static_field
from jaxdipole._stored import stored_jit
from jaxdipole.constants import HUBBLE_DISTANCE_MPC_H
from jaxdipole.errors import ConfigError


def _jax_cosmo_module():
    """jax-cosmo, imported when a transfer function is first traced (0.1 s, and a warm
    process that loads its stored executables never traces one)."""
    with warnings.catch_warnings():
        # jax_cosmo/__init__.py imports the deprecated pkg_resources.
        warnings.simplefilter("ignore")
        import jax_cosmo
        import jax_cosmo.transfer
    return jax_cosmo


# Photon density today for T_cmb = 2.7255 K: Omega_gamma h^2 (Fixsen 2009 temperature).
_OMEGA_GAMMA_H2_PER_T4 = 2.4728e-5 / 2.7255**4
_NU_PER_NEFF = 7.0 / 8.0 * (4.0 / 11.0) ** (4.0 / 3.0)

_GL_X, _GL_W = np.polynomial.legendre.leggauss(64)


@pytree_dataclass
class Cosmology:
    """Flat LambdaCDM with massless neutrinos.

    Leaves (differentiable): Omega_c, Omega_b, h, sigma8, n_s.
    Static: N_eff and T_cmb_K, which set the radiation density, and the growth-ODE
    step count. Concrete values are checked against the ranges table (jaxdipole/ranges.py)
    at construction; traced ones (under autodiff or vmap) are not.

    Parameters
    ----------
    Omega_c : float or jax.Array
        Cold dark matter density today, in units of the critical density.
    Omega_b : float or jax.Array
        Baryon density today; Omega_c + Omega_b <= 1 (Omega_Lambda closes a flat budget).
    h : float or jax.Array
        H0 / (100 km/s/Mpc).
    sigma8 : float or jax.Array
        rms linear matter fluctuation in spheres of 8 Mpc/h at z = 0.
    n_s : float or jax.Array
        Primordial spectral index.
    N_eff : float
        Effective number of (massless) neutrino species; static.
    T_cmb_K : float
        CMB temperature today in K; static (with N_eff it sets Omega_r).
    growth_steps : int
        RK4 steps of the growth ODE from a = 1e-3 to 1; static.
    """

    Omega_c: float | jax.Array = 0.261
    Omega_b: float | jax.Array = 0.049
    h: float | jax.Array = 0.677
    sigma8: float | jax.Array = 0.811
    n_s: float | jax.Array = 0.965
    N_eff: float = static_field(default=3.046)
    T_cmb_K: float = static_field(default=2.7255)
    growth_steps: int = static_field(default=400)

    def __post_init__(self):
        from jaxdipole.ranges import check_number

        concrete = {}
        for name in ("Omega_c", "Omega_b", "h", "sigma8", "n_s", "N_eff", "T_cmb_K"):
            value = getattr(self, name)
            # traced leaves (autodiff, vmap) are not checked; concrete ones always are
            if isinstance(
                value, (int, float, np.floating, np.integer, str, bytes, list, tuple, dict)
            ) or name in (
                "N_eff",
                "T_cmb_K",
            ):
                concrete[name] = check_number(name, value, "cosmology")
        if "Omega_c" in concrete and "Omega_b" in concrete:
            om = concrete["Omega_c"] + concrete["Omega_b"]
            if om > 1.0 + 1e-12:
                raise ConfigError(
                    f"cosmology: Omega_c + Omega_b = {om:g} must be <= 1 (flat: Omega_Lambda = "
                    "1 - Omega_m would be negative)"
                )

    @property
    def Omega_m(self):
        """Matter density today, Omega_c + Omega_b."""
        return self.Omega_c + self.Omega_b

    @property
    def Omega_r(self):
        """Photons plus massless neutrinos today."""
        omega_r_h2 = _OMEGA_GAMMA_H2_PER_T4 * self.T_cmb_K**4 * (1.0 + _NU_PER_NEFF * self.N_eff)
        return omega_r_h2 / self.h**2


PLANCK18_PAPER = Cosmology()
"""The paper's cosmology: Omega_c 0.261, Omega_b 0.049, h 0.677, sigma_8 0.811, n_s 0.965."""


def efunc(cosmo: Cosmology, z):
    """E(z) = H(z)/H0 for flat LambdaCDM with radiation (Omega_Lambda closes the budget)."""
    zp1 = 1.0 + jnp.asarray(z)
    om, orad = cosmo.Omega_m, cosmo.Omega_r
    return jnp.sqrt(om * zp1**3 + orad * zp1**4 + (1.0 - om - orad))


@stored_jit
def conformal_hubble_h_mpc(cosmo: Cosmology, z: ArrayLike) -> jax.Array:
    """calH(z) = a H(z) / c in h/Mpc.

    Parameters
    ----------
    cosmo : Cosmology
    z : array_like
        Redshift.

    Returns
    -------
    jax.Array
        calH(z) in h/Mpc, shaped like ``z``.
    """
    return efunc(cosmo, z) / ((1.0 + jnp.asarray(z)) * HUBBLE_DISTANCE_MPC_H)


@stored_jit
def comoving_distance_mpc_h(cosmo: Cosmology, z: ArrayLike) -> jax.Array:
    """r(z) = (c/H0) int_0^z dz'/E(z') in Mpc/h, by 64-node Gauss-Legendre.

    1/E(z) is analytic on [0, z] for the z < 3 this code is used at, so 64 nodes
    reach machine precision (tested against CAMB at 1e-4, limited by CAMB).

    Parameters
    ----------
    cosmo : Cosmology
    z : array_like
        Redshift.

    Returns
    -------
    jax.Array
        Comoving distance in Mpc/h, shaped like ``z``.
    """
    z = jnp.asarray(z, dtype=float)
    x = 0.5 * (_GL_X + 1.0)  # nodes on [0, 1]
    zz = z[..., None] * x
    integral = 0.5 * z * jnp.sum(_GL_W / efunc(cosmo, zz), axis=-1)
    return HUBBLE_DISTANCE_MPC_H * integral


@stored_jit
def shell_volume_mpc3_h3(
    cosmo: Cosmology, z_lo: ArrayLike, z_hi: ArrayLike, area_deg2: ArrayLike
) -> jax.Array:
    """Comoving volume of a redshift shell over ``area_deg2`` in (Mpc/h)^3.

    Parameters
    ----------
    cosmo : Cosmology
    z_lo, z_hi : array_like
        The shell's redshift limits.
    area_deg2 : array_like
        Sky area in deg^2 (41,253 for the full sky).

    Returns
    -------
    jax.Array
        (area / full sky) (4 pi / 3) (r_hi^3 - r_lo^3) in (Mpc/h)^3.
    """
    full_sky_deg2 = 4.0 * np.pi * (180.0 / np.pi) ** 2
    r_lo = comoving_distance_mpc_h(cosmo, z_lo)
    r_hi = comoving_distance_mpc_h(cosmo, z_hi)
    return (area_deg2 / full_sky_deg2) * (4.0 * np.pi / 3.0) * (r_hi**3 - r_lo**3)


def _growth_rhs(cosmo, lna, y):
    """Linear growth ODE in ln a for y = (D, dD/dln a).

    D'' + (2 + dlnH/dlna) D' - (3/2) Omega_m(a) D = 0.
    """
    a = jnp.exp(lna)
    z = 1.0 / a - 1.0
    e2 = efunc(cosmo, z) ** 2
    om_a = cosmo.Omega_m * a**-3 / e2
    or_a = cosmo.Omega_r * a**-4 / e2
    dlnh = -1.5 * om_a - 2.0 * or_a  # dlnH/dlna for matter + radiation + Lambda
    d, dp = y
    return jnp.stack([dp, -(2.0 + dlnh) * dp + 1.5 * om_a * d])


def _rk4_step(cosmo, t, y, h):
    """One classical Runge-Kutta step of _growth_rhs from ln a = t, y [2, ...], step h."""
    k1 = _growth_rhs(cosmo, t, y)
    k2 = _growth_rhs(cosmo, t + 0.5 * h, y + 0.5 * h * k1)
    k3 = _growth_rhs(cosmo, t + 0.5 * h, y + 0.5 * h * k2)
    k4 = _growth_rhs(cosmo, t + h, y + h * k3)
    return y + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)


_LNA_START = float(np.log(1e-3))


def _growth_trajectory(cosmo, steps):
    """y = (D, dD/dln a) [steps + 1, 2] at ln a_i = ln 1e-3 + i h, h = -ln 1e-3 / steps, by
    fixed-step RK4 from matter-era initial conditions D = D' = a.

    Starting at a = 1e-3 puts a decaying-mode admixture into the solution; it falls as
    a^(-5/2) relative to the growing mode, i.e. below 1e-7 by z = 5, so D(z)/D(0) and
    f(z) at late times do not depend on the start.
    """
    h = -_LNA_START / steps
    y0 = jnp.full(2, 1e-3)

    def step(y, i):
        y = _rk4_step(cosmo, _LNA_START + i * h, y, h)
        return y, y

    _, ys = jax.lax.scan(step, y0, jnp.arange(steps, dtype=float))
    return jnp.concatenate([y0[None], ys])


@stored_jit
def growth(cosmo: Cosmology, z: ArrayLike) -> tuple[jax.Array, jax.Array]:
    """Linear growth D(z) normalised to D(0) = 1, and f(z) = dlnD/dlna.

    One trajectory of ``cosmo.growth_steps`` RK4 steps from a = 1e-3 to a = 1, then one
    step from the node below each ln a(z) to it: every z costs one step, not a whole
    integration, and the result is continuous in z.

    Parameters
    ----------
    cosmo : Cosmology
    z : array_like
        Redshift.

    Returns
    -------
    D, f : jax.Array
        The growth factor (D(0) = 1) and the growth rate, each shaped like ``z``.
    """
    z = jnp.asarray(z, dtype=float)
    steps = cosmo.growth_steps
    h = -_LNA_START / steps
    ys = _growth_trajectory(cosmo, steps)
    lna = -jnp.log1p(z)
    i = jnp.clip(jnp.floor((lna - _LNA_START) / h).astype(int), 0, steps - 1)
    t = _LNA_START + i * h
    y = _rk4_step(cosmo, t, jnp.moveaxis(ys[i], -1, 0), lna - t)
    return y[0] / ys[-1, 0], y[1] / y[0]


def growth_factor(cosmo: Cosmology, z: ArrayLike) -> jax.Array:
    """D(z), D(0) = 1 (:func:`growth`).

    Parameters
    ----------
    cosmo : Cosmology
    z : array_like
        Redshift.

    Returns
    -------
    jax.Array
        The linear growth factor, shaped like ``z``.
    """
    return growth(cosmo, z)[0]


def growth_rate(cosmo: Cosmology, z: ArrayLike) -> jax.Array:
    """f(z) = dlnD/dlna (:func:`growth`).

    Parameters
    ----------
    cosmo : Cosmology
    z : array_like
        Redshift.

    Returns
    -------
    jax.Array
        The linear growth rate, shaped like ``z``.
    """
    return growth(cosmo, z)[1]


def _jax_cosmo(cosmo: Cosmology):
    return _jax_cosmo_module().Cosmology(
        Omega_c=cosmo.Omega_c,
        Omega_b=cosmo.Omega_b,
        h=cosmo.h,
        n_s=cosmo.n_s,
        sigma8=cosmo.sigma8,
        Omega_k=0.0,
        w0=-1.0,
        wa=0.0,
    )


def eisenstein_hu_transfer(cosmo: Cosmology, k_h_mpc):
    """Eisenstein & Hu (1998) transfer function with BAO wiggles, from jax-cosmo."""
    transfer = _jax_cosmo_module().transfer
    return transfer.Eisenstein_Hu(_jax_cosmo(cosmo), jnp.asarray(k_h_mpc, dtype=float))


# sigma_8 integral: 1024 Gauss-Legendre nodes in ln k over [1e-5, 1e2] h/Mpc. The
# top-hat integrand falls as k^(n_s - 4) W^2 k^3 ~ k^-5 beyond k ~ 1, so the tail past
# 100 h/Mpc is below 1e-9; jax-cosmo's own normalisation integrates between log10 bounds
# used as ln bounds (its issue #109), which is why it is not used here.
_S8_NODES = 1024
_S8_LNK_LO, _S8_LNK_HI = np.log(1e-5), np.log(1e2)


def _tophat(x):
    small = x < 1e-3
    xs = jnp.where(small, 1.0, x)
    exact = 3.0 * (jnp.sin(xs) - xs * jnp.cos(xs)) / xs**3
    return jnp.where(small, 1.0 - x**2 / 10.0, exact)


def sigma_r_unnormalised(cosmo: Cosmology, r_mpc_h, transfer=eisenstein_hu_transfer):
    """sigma(R) of the un-normalised spectrum k^n_s T(k)^2 (the normalisation constant)."""
    s8_x, s8_w = gauss_legendre(_S8_NODES)
    lnk = 0.5 * (_S8_LNK_HI - _S8_LNK_LO) * (s8_x + 1.0) + _S8_LNK_LO
    k = jnp.exp(lnk)
    integrand = (
        k**3 * k**cosmo.n_s * transfer(cosmo, k) ** 2 * _tophat(k * r_mpc_h) ** 2 / (2 * np.pi**2)
    )
    return jnp.sqrt(0.5 * (_S8_LNK_HI - _S8_LNK_LO) * jnp.sum(s8_w * integrand))


def linear_power_eh(cosmo: Cosmology, k_h_mpc, z, with_growth: bool = True):
    """Linear P_m(k, z) in (Mpc/h)^3: Eisenstein-Hu, normalised to ``cosmo.sigma8`` at z=0.

    Broadcasts k against z: pass z[:, None] and k[None, :] for a table. ``with_growth``
    False: the z = 0 spectrum, z ignored (no growth integration traced).
    """
    k = jnp.asarray(k_h_mpc, dtype=float)
    amp = (cosmo.sigma8 / sigma_r_unnormalised(cosmo, 8.0)) ** 2
    p0 = amp * k**cosmo.n_s * eisenstein_hu_transfer(cosmo, k) ** 2
    return p0 * growth_factor(cosmo, z) ** 2 if with_growth else p0
