"""Cosmology-dependent tables of the forecast, built once and passed explicitly.

Two stages, both pure:
- :class:`ForecastKernels` (:func:`make_kernels`): the k-quadrature, the j1(k d) table,
  the matter and velocity spectra at each bin centre (spectra.py), the fingers-of-god
  model (fog.py), calH and r there, and the shell volume per deg^2;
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
from jaxdipole.dipole.depth import effective_separation
from jaxdipole.dipole.lensing import lensing_amplitude
from jaxdipole.dipole.quadrature import KGrid, Separations, make_separations
from jaxdipole.dipole.wide_angle import sky_coefficients
from jaxdipole.errors import ConfigError
from jaxdipole.fog import MU_NODES, mu_weights
from jaxdipole.power import PowerTable, linear_power
from jaxdipole.spectra import spectra_table


@pytree_dataclass
class ForecastKernels:
    """Tables for one cosmology and binning. Shapes: n_bins, n_d separations, n_k nodes.

    d_mpc_h [n_d]; kgrid (nodes, weights) [n_k]; j1, j3 [n_d, n_k] (j0, j2 too where the
    :class:`~jaxdipole.dipole.quadrature.Separations` given carry them) and their folds onto
    the smooth nodes, jj1 [n_s, n_d, n_d], kj1, kj3 [n_s, n_d] (quadrature.py); p_mpc3_h3
    [n_bins, n_s] (linear P_m at each bin centre) and spectra_mpc3_h3 [n_bins, 3, n_s]
    (P_dd, P_dt, P_tt of spectra.py, all P_m for 'linear'), both on the n_s smooth nodes
    kgrid.k_smooth_h_mpc (quadrature.on_grid takes them to the n_k nodes);
    spectra_tail_mpc3_h3 [n_bins, 3, n_tail] (the same at the grid's tail nodes); calH_h_mpc, r_mpc_h, vol_per_deg2_mpc3_h3
    [n_bins]; depth_mpc_h [n_bins] the bins' radial extent r(z_hi) - r(z_lo) (depth.py);
    fog_sigma_v_mpc_h (a leaf) with the static ``fog`` model (fog.py); sky_b, sky_f1,
    sky_f3 [n_bins, n_d] the full-sky coefficients of wide_angle.py (None for sky 'flat').
    ``shell_width_mpc_h`` (static): None for the paper's convention (j1 at the bin
    centre, separation shells of width l_p in Xi_3), else the width of the separation
    shells, used for both the j1 average and Xi_3.
    """

    d_mpc_h: jax.Array
    kgrid: KGrid
    j1: jax.Array
    j3: jax.Array
    p_mpc3_h3: jax.Array
    spectra_mpc3_h3: jax.Array
    spectra_tail_mpc3_h3: jax.Array
    calH_h_mpc: jax.Array
    r_mpc_h: jax.Array
    vol_per_deg2_mpc3_h3: jax.Array
    lens_amp_h2_mpc2: jax.Array
    depth_mpc_h: jax.Array
    jj1: jax.Array
    kj1: jax.Array
    kj3: jax.Array
    fog_sigma_v_mpc_h: jax.Array | float = 0.0
    j0: jax.Array | None = None
    j2: jax.Array | None = None
    sky_b: jax.Array | None = None
    sky_f1: jax.Array | None = None
    sky_f3: jax.Array | None = None
    shell_width_mpc_h: float | None = static_field(default=None)
    spectra: str = static_field(default="linear")
    fog: str = static_field(default="gaussian")
    depth: str = static_field(default="slab")
    sky: str = static_field(default="flat")


def make_kernels(
    cosmo: Cosmology,
    z_edges,
    d_mpc_h,
    kgrid: KGrid,
    power_table: PowerTable | None = None,
    shell_width_mpc_h: float | None = None,
    spectra: str = "linear",
    fog: str = "gaussian",
    fog_sigma_v_mpc_h=0.0,
    depth: str = "slab",
    sky: str = "flat",
) -> ForecastKernels:
    """Evaluate the tables at the bin centres z_mid = (z_lo + z_hi) / 2.

    Pure and jittable in ``cosmo``, ``z_edges``, ``d_mpc_h``, ``kgrid``, the table and
    ``fog_sigma_v_mpc_h``. ``d_mpc_h``: the separations, or their
    :class:`~jaxdipole.dipole.quadrature.Separations` (Bessel tables built once on this
    ``kgrid`` with this shell width; without them the tables are built here, most of the
    cost of a call). ``depth``: 'slab' (the bins' pair-count window, depth.py) or
    'infinite' (no window, the paper's and a periodic box's); ``sky``: 'full' (the
    wide-angle geometry of the estimator's line of sight, wide_angle.py) or 'flat'.
    """
    z_edges = jnp.asarray(z_edges, dtype=float)
    z_mid = 0.5 * (z_edges[1:] + z_edges[:-1])
    k = kgrid.k_h_mpc
    ks = kgrid.k_smooth_h_mpc
    seps = d_mpc_h
    if not isinstance(seps, Separations):
        seps = make_separations(kgrid, d_mpc_h, shell_width_mpc_h, orders=(1, 3))
    elif seps.shell_width_mpc_h != shell_width_mpc_h or seps.table(1).shape[-1] != k.shape[0]:
        raise ConfigError(
            f"make_kernels: Separations built with shell width {seps.shell_width_mpc_h} on "
            f"{seps.table(1).shape[-1]} k nodes, used with shell width {shell_width_mpc_h} and "
            f"{k.shape[0]} nodes"
        )
    d_mpc_h = seps.d_mpc_h
    # one call for the grid and its tail: the growth and halofit's nonlinear scale once
    spec = spectra_table(
        cosmo, jnp.concatenate([ks, kgrid.k_tail_h_mpc]), z_mid, spectra, power_table
    )
    r_mid = comoving_distance_mpc_h(cosmo, z_mid)
    depth_mpc_h = comoving_distance_mpc_h(cosmo, z_edges[1:]) - comoving_distance_mpc_h(
        cosmo, z_edges[:-1]
    )
    sky_b = sky_f1 = sky_f3 = None
    if sky == "full":
        d_eff = effective_separation(d_mpc_h, shell_width_mpc_h, shell_width_mpc_h is not None)
        sky_b, sky_f1, sky_f3 = sky_coefficients(
            cosmo, z_mid, r_mid, d_eff, depth_mpc_h, depth == "slab"
        )
    return ForecastKernels(
        d_mpc_h=d_mpc_h,
        kgrid=kgrid,
        j1=seps.table(1),
        j3=seps.table(3),
        jj1=seps.jj1,
        kj1=seps.kj1,
        kj3=seps.kj3,
        j0=seps.j0,
        j2=seps.j2,
        # linear spectra: P_m is the table's first row (one Eisenstein-Hu / emulator call)
        p_mpc3_h3=(
            spec[:, 0, : ks.shape[0]]
            if spectra == "linear"
            else linear_power(cosmo, ks[None, :], z_mid[:, None], power_table)
        ),
        spectra_mpc3_h3=spec[..., : ks.shape[0]],
        spectra_tail_mpc3_h3=spec[..., ks.shape[0] :],
        calH_h_mpc=conformal_hubble_h_mpc(cosmo, z_mid),
        r_mpc_h=r_mid,
        vol_per_deg2_mpc3_h3=shell_volume_mpc3_h3(cosmo, z_edges[:-1], z_edges[1:], 1.0),
        lens_amp_h2_mpc2=lensing_amplitude(cosmo, z_mid),
        depth_mpc_h=depth_mpc_h,
        fog_sigma_v_mpc_h=fog_sigma_v_mpc_h,
        sky_b=sky_b,
        sky_f1=sky_f1,
        sky_f3=sky_f3,
        shell_width_mpc_h=shell_width_mpc_h,
        spectra=spectra,
        fog=fog,
        depth=depth,
        sky=sky,
    )


@pytree_dataclass
class ForecastIntegrals:
    """The k-integrals per bin and the geometry. With P_dd, P_dt, P_tt (spectra.py),
    <.> the mu-average and G the fingers-of-god damping (fog.py), G = 1 and every P = P_m
    in linear theory:

    i_nu  [n_bins, 2, n_d]       signal, (Mpc/h)^2: the coefficients of b and f,
          3 int dk k j1(kd) (P_dt <mu^2 G>, P_tt <mu^4 G>)          (linear: 1, 3/5 of I_nu)
    i_pp  [n_bins, 3, n_d, n_d]  Xi_1, (Mpc/h)^5: of b^2, b f, f^2,
          int dk j1 j1' ((P_dd P_tt + P_dt^2) <mu^4 G^2>, 4 P_dt P_tt <mu^6 G^2>,
          2 P_tt^2 <mu^8 G^2>)                                    (linear: 2/5, 4/7, 2/9)
    i_k2p [n_bins, 3, n_d, n_d]  Xi_2, 1: of b^2, b f, f^2,
          int dk k^2 j1 j1' (P_dd <mu^2 G^2>, 2 P_dt <mu^4 G^2>, P_tt <mu^6 G^2>)
                                                                  (linear: 1/3, 2/5, 1/7)
    i_p   [n_bins, n_d, n_d]     Xi_4, (Mpc/h)^2: int dk P_tt j1 j1'
    i_lens [n_bins, n_d]         the lensing dipole per unit b, dimensionless:
          (3/(4 pi)) A_L int dk P_dd j1(kd), A_L = (3/2) Omega_m (H0/c)^2 (1 + z) (lensing.py)
    i_oct [n_bins, 2, n_d]       the signal's octupole, (Mpc/h)^2: of b and f,
          7 int dk k j3(kd) (P_dt <mu L3 G>, P_tt <mu^3 L3 G>)      (linear: 0, 2/5 of I_nu3)
    depth_mpc_h [n_bins], d_eff_mpc_h [n_d]: the bins' radial extent and the separations'
          pair-weighted <s^3>/<s^2>, for the pair-count window (static ``depth``, depth.py)
    sky_b, sky_f1, sky_f3 [n_bins, n_d]: the full-sky coefficients of i_nu[:, 0], i_nu[:, 1]
          and i_oct[:, 1] (wide_angle.py, with the window), None for static ``sky`` 'flat'
    pair_window [n_bins, n_d]: the footprint's pair-count window K(d) (sky/window.py)
          that the covariance uses in place of the slab's, None without a footprint
    xi2_window_correction [n_bins, n_d, n_d]: the footprint's Xi_2 beyond the aligned-pair
          factor, in units of the unbounded Xi_2's diagonal (sky/shell_window.py), None
          without a footprint or with its xi2_window 'aligned-pair'
    xi1_window (static): 'aligned-pair' (the window's factor on Xi_1 as on the other terms:
          the slab's rule) or 'volume' (no factor on Xi_1: a footprint's default,
          dipole/options.Footprint.xi1_window)
    """

    d_mpc_h: jax.Array
    i_nu: jax.Array
    i_pp: jax.Array
    i_k2p: jax.Array
    i_p: jax.Array
    i_lens: jax.Array
    i_oct: jax.Array
    calH_h_mpc: jax.Array
    r_mpc_h: jax.Array
    vol_per_deg2_mpc3_h3: jax.Array
    depth_mpc_h: jax.Array
    d_eff_mpc_h: jax.Array
    sky_b: jax.Array | None = None
    sky_f1: jax.Array | None = None
    sky_f3: jax.Array | None = None
    pair_window: jax.Array | None = None
    xi2_window_correction: jax.Array | None = None
    shell_width_mpc_h: float | None = static_field(default=None)
    depth: str = static_field(default="slab")
    sky: str = static_field(default="flat")
    xi1_window: str = static_field(default="aligned-pair")


def velocity_integral(kern: ForecastKernels, g, order: int = 1):
    """int dk g(k) k j_order(k d) for g on the smooth nodes [..., n_s]: [..., n_d], in
    (Mpc/h)^2 x units of g / Mpc/h^3; ``order`` 1 or 3 (quadrature.py's folded tables)."""
    return g @ (kern.kj1 if order == 1 else kern.kj3)


def kk_integral(kern: ForecastKernels, g, g_tail):
    """int dk g(k) j1(k d) j1(k d') -> [..., n_d, n_d], for g on the smooth nodes
    [..., n_s] and on the grid's tail nodes [..., n_tail].

    Past k_max the product j1 j1 is replaced by its oscillation average
    delta_dd' / (2 k^2 d^2) (quadrature.py); with shell-averaged kernels it falls as
    k^-4 instead and the tail is dropped.
    """
    body = jnp.tensordot(g, kern.jj1, axes=1)
    if kern.shell_width_mpc_h is not None:
        return body
    tail = jnp.sum(kern.kgrid.w_tail * g_tail / kern.kgrid.k_tail_h_mpc**2, axis=-1)
    d = kern.d_mpc_h
    return body + tail[..., None, None] * jnp.diag(0.5 / d**2)


def mu_moments(kern: ForecastKernels, k, power: int, orders):
    """<mu^n G^power(k mu sigma_v)> for n in ``orders``: [len(orders), n_k]."""
    w = mu_weights(k, kern.fog_sigma_v_mpc_h, kern.fog, power)
    return jnp.stack([w @ MU_NODES**n for n in orders])


def _dipole_integrands(kern: ForecastKernels, k, s):
    """(signal [n_bins, 2, n_k], Xi_1 [n_bins, 3, n_k], Xi_2 [n_bins, 3, n_k], Xi_4,
    octupole [n_bins, 2, n_k]) for spectra ``s`` [n_bins, 3, n_k] on nodes k (class
    docstring)."""
    dd, dt, tt = s[:, 0], s[:, 1], s[:, 2]
    g1 = mu_moments(kern, k, 1, (2, 4, 6))
    g2 = mu_moments(kern, k, 2, (2, 4, 6, 8))
    sig = 3.0 * jnp.stack([dt * g1[0], tt * g1[1]], axis=1)
    xi1 = jnp.stack([(dd * tt + dt**2) * g2[1], 4 * dt * tt * g2[2], 2 * tt**2 * g2[3]], axis=1)
    xi2 = k**2 * jnp.stack([dd * g2[0], 2 * dt * g2[1], tt * g2[2]], axis=1)
    # 7 <mu L3(mu) mu^n G>, L3 = (5 mu^3 - 3 mu) / 2, for n = 0 (b) and 2 (f)
    oct_ = 3.5 * jnp.stack([dt * (5 * g1[1] - 3 * g1[0]), tt * (5 * g1[2] - 3 * g1[1])], axis=1)
    return sig, xi1, xi2, tt, oct_


def integrate_kernels(kern: ForecastKernels) -> ForecastIntegrals:
    """Do the k-integrals of the signal and of Xi_1, Xi_2, Xi_4 (Xi_3 is analytic)."""
    ks = kern.kgrid.k_smooth_h_mpc
    sig, xi1, xi2, xi4, oct_ = _dipole_integrands(kern, ks, kern.spectra_mpc3_h3)
    _, xi1_t, xi2_t, xi4_t, _ = _dipole_integrands(
        kern, kern.kgrid.k_tail_h_mpc, kern.spectra_tail_mpc3_h3
    )
    return ForecastIntegrals(
        d_mpc_h=kern.d_mpc_h,
        i_nu=velocity_integral(kern, sig),
        i_pp=kk_integral(kern, xi1, xi1_t),
        i_k2p=kk_integral(kern, xi2, xi2_t),
        i_p=kk_integral(kern, xi4, xi4_t),
        i_lens=kern.lens_amp_h2_mpc2[:, None]
        * (3.0 / (4.0 * jnp.pi))
        * velocity_integral(kern, kern.spectra_mpc3_h3[:, 0] / ks),
        i_oct=velocity_integral(kern, oct_, order=3),
        calH_h_mpc=kern.calH_h_mpc,
        r_mpc_h=kern.r_mpc_h,
        vol_per_deg2_mpc3_h3=kern.vol_per_deg2_mpc3_h3,
        depth_mpc_h=kern.depth_mpc_h,
        d_eff_mpc_h=effective_separation(
            kern.d_mpc_h, kern.shell_width_mpc_h, kern.shell_width_mpc_h is not None
        ),
        sky_b=kern.sky_b,
        sky_f1=kern.sky_f1,
        sky_f3=kern.sky_f3,
        shell_width_mpc_h=kern.shell_width_mpc_h,
        depth=kern.depth,
        sky=kern.sky,
    )
