"""Cosmology-dependent tables of the forecast, built once and passed explicitly.

:class:`ForecastKernels` holds everything the signal and covariance need that does not
depend on the survey numbers: the k-quadrature, the j1(k d) table, P_m(k, z) at each
bin centre, calH and r at each bin centre, and the shell volume per deg^2. Holding it
fixed and changing only :class:`~jaxdipole.survey.SurveyNumbers` is the fast path for
survey-design work (no background, growth or transfer-function evaluation).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._pytree import pytree_dataclass, static_field
from .cosmology import Cosmology, comoving_distance_mpc_h, conformal_hubble_h_mpc, shell_volume_mpc3_h3
from .power import PowerTable, linear_power
from .quadrature import KGrid, j1_table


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
        p_tail_mpc3_h3=linear_power(cosmo, kgrid.k_tail_h_mpc[None, :], z_mid[:, None], power_table, extrapolate=True),
        calH_h_mpc=conformal_hubble_h_mpc(cosmo, z_mid),
        r_mpc_h=comoving_distance_mpc_h(cosmo, z_mid),
        vol_per_deg2_mpc3_h3=shell_volume_mpc3_h3(cosmo, z_edges[:-1], z_edges[1:], 1.0),
        shell_width_mpc_h=shell_width_mpc_h,
    )
