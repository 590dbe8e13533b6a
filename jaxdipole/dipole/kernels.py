"""Cosmology-dependent tables of the forecast, built once and passed explicitly.

Two stages, both pure:
- :class:`ForecastKernels` (:func:`make_kernels`): the k-quadrature, the j1(k d) table,
  P_m(k, z) at each bin centre, calH and r there, and the shell volume per deg^2;
- :class:`ForecastIntegrals` (:func:`integrate_kernels`): the four k-integrals the
  signal and covariance are made of, per bin. They do not depend on any survey number
  (b, f, sigma_kappa, nbar, area, l_p enter only as coefficients), so holding them
  fixed and changing :class:`~jaxdipole.survey.SurveyNumbers` is the fast path for
  survey-design work.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxdipole._pytree import pytree_dataclass, static_field
from jaxdipole.cosmology import (
    Cosmology,
    comoving_distance_mpc_h,
    conformal_hubble_h_mpc,
    shell_volume_mpc3_h3,
)
from jaxdipole.dipole.quadrature import KGrid, j1_table
from jaxdipole.power import PowerTable, linear_power


@pytree_dataclass
class ForecastKernels:
    """Tables for one cosmology and binning. Shapes: n_bins, n_d separations, n_k nodes.

    d_mpc_h [n_d]; kgrid (nodes, weights) [n_k]; j1 [n_d, n_k]; p_mpc3_h3 [n_bins, n_k]
    (linear P_m at each bin centre); p_tail_mpc3_h3 [n_bins, n_tail] (the same at the
    grid's tail nodes, see quadrature.py); calH_h_mpc, r_mpc_h, vol_per_deg2_mpc3_h3 [n_bins].
    ``shell_width_mpc_h`` (static): None for the paper's convention (j1 at the bin
    centre, separation shells of width l_p in Xi_3), else the width of the separation
    shells, used for both the j1 average and Xi_3.
    """

    d_mpc_h: jax.Array
    kgrid: KGrid
    j1: jax.Array
    p_mpc3_h3: jax.Array
    p_tail_mpc3_h3: jax.Array
    calH_h_mpc: jax.Array
    r_mpc_h: jax.Array
    vol_per_deg2_mpc3_h3: jax.Array
    shell_width_mpc_h: float | None = static_field(default=None)


def make_kernels(
    cosmo: Cosmology,
    z_edges,
    d_mpc_h,
    kgrid: KGrid,
    power_table: PowerTable | None = None,
    shell_width_mpc_h: float | None = None,
) -> ForecastKernels:
    """Evaluate the tables at the bin centres z_mid = (z_lo + z_hi) / 2.

    Pure and jittable in ``cosmo``, ``z_edges``, ``d_mpc_h``, ``kgrid`` and the table.
    """
    z_edges = jnp.asarray(z_edges, dtype=float)
    z_mid = 0.5 * (z_edges[1:] + z_edges[:-1])
    k = kgrid.k_h_mpc
    return ForecastKernels(
        d_mpc_h=jnp.asarray(d_mpc_h, dtype=float),
        kgrid=kgrid,
        j1=j1_table(k, d_mpc_h, shell_width_mpc_h),
        p_mpc3_h3=linear_power(cosmo, k[None, :], z_mid[:, None], power_table),
        p_tail_mpc3_h3=linear_power(
            cosmo, kgrid.k_tail_h_mpc[None, :], z_mid[:, None], power_table, extrapolate=True
        ),
        calH_h_mpc=conformal_hubble_h_mpc(cosmo, z_mid),
        r_mpc_h=comoving_distance_mpc_h(cosmo, z_mid),
        vol_per_deg2_mpc3_h3=shell_volume_mpc3_h3(cosmo, z_edges[:-1], z_edges[1:], 1.0),
        shell_width_mpc_h=shell_width_mpc_h,
    )


@pytree_dataclass
class ForecastIntegrals:
    """The k-integrals per bin, [n_bins, n_d] or [n_bins, n_d, n_d], and the geometry.

    i_nu    = int dk k P_m j1(kd)                 (signal, (Mpc/h)^2)
    i_pp    = int dk P_m^2 j1(kd) j1(kd')        (Xi_1, (Mpc/h)^5)
    i_k2p   = int dk k^2 P_m j1(kd) j1(kd')      (Xi_2, 1)
    i_p     = int dk P_m j1(kd) j1(kd')          (Xi_4, (Mpc/h)^2)
    """

    d_mpc_h: jax.Array
    i_nu: jax.Array
    i_pp: jax.Array
    i_k2p: jax.Array
    i_p: jax.Array
    calH_h_mpc: jax.Array
    r_mpc_h: jax.Array
    vol_per_deg2_mpc3_h3: jax.Array
    shell_width_mpc_h: float | None = static_field(default=None)


def velocity_integral(kern: ForecastKernels):
    """I_nu(d) = int dk k P_m(k) j1(k d), shape [n_bins, n_d], in (Mpc/h)^2."""
    g = kern.kgrid.w * kern.kgrid.k_h_mpc * kern.p_mpc3_h3  # [n_bins, n_k]
    return g @ kern.j1.T


def kk_integral(kern: ForecastKernels, g, g_tail):
    """int dk g(k) j1(k d) j1(k d') -> [n_bins, n_d, n_d], for g on the grid [n_bins, n_k]
    and on its tail nodes [n_bins, n_tail].

    Past k_max the product j1 j1 is replaced by its oscillation average
    delta_dd' / (2 k^2 d^2) (quadrature.py); with shell-averaged kernels it falls as
    k^-4 instead and the tail is dropped.
    """
    jw = kern.j1[None, :, :] * (kern.kgrid.w * g)[:, None, :]
    body = jw @ kern.j1.T
    if kern.shell_width_mpc_h is not None:
        return body
    tail = jnp.sum(kern.kgrid.w_tail * g_tail / kern.kgrid.k_tail_h_mpc**2, axis=-1)  # [n_bins]
    d = kern.d_mpc_h
    return body + tail[:, None, None] * jnp.diag(0.5 / d**2)[None]


def integrate_kernels(kern: ForecastKernels) -> ForecastIntegrals:
    """Do the k-integrals of the signal and of Xi_1, Xi_2, Xi_4 (Xi_3 is analytic)."""
    k, p = kern.kgrid.k_h_mpc, kern.p_mpc3_h3
    kt, pt = kern.kgrid.k_tail_h_mpc, kern.p_tail_mpc3_h3
    return ForecastIntegrals(
        d_mpc_h=kern.d_mpc_h,
        i_nu=velocity_integral(kern),
        i_pp=kk_integral(kern, p**2, pt**2),
        i_k2p=kk_integral(kern, k**2 * p, kt**2 * pt),
        i_p=kk_integral(kern, p, pt),
        calH_h_mpc=kern.calH_h_mpc,
        r_mpc_h=kern.r_mpc_h,
        vol_per_deg2_mpc3_h3=kern.vol_per_deg2_mpc3_h3,
        shell_width_mpc_h=kern.shell_width_mpc_h,
    )
