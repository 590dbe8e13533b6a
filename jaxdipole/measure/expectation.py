"""The mean of the catalogue estimator for a footprint: the linear-theory correlation
averaged over the survey's own pairs (docs/physics.md section 12).

For the estimator of :mod:`jaxdipole.measure.estimator`,

    <xi_hat(d)> = sum_pairs xi(x1, x2) mu1 / sum_pairs mu1^2,

the sums over number-count x kappa pairs in the separation bin, distributed as the
randoms' pairs (the unclustered pair density). xi(x1, x2) is
:func:`jaxdipole.dipole.wide_angle.pair_correlation`, the exact linear full-sky
correlation the forecast's ``--sky full`` is built from (b, f, calH, A and D at each end,
P(k) at the number-count galaxy), with J_l(d) = int dk k P(k) W(k) j_l(k d) / (2 pi^2) for a
Gaussian smoothing W(k) = exp(-k^2 R^2 / 2) of the number counts (R = 0: none; the
light-cone mocks smooth Delta, validation/lightcone.py). The sums are a Monte Carlo over
pairs of two random subsamples (``n_numbers`` number-count and ``n_kappa`` kappa
positions per bin, seeded), so the footprint's window in separation and orientation (the
loss of line-of-sight pairs at the edges and in thin bins, and the wide-angle geometry)
enters exactly, up to the subsample's noise.
"""

from __future__ import annotations

import numpy as np

from jaxdipole.cosmology import Cosmology
from jaxdipole.errors import ConfigError
from jaxdipole.measure.estimator import MeasureConfig
from jaxdipole.separations import bin_membership
from jaxdipole.sky.catalogues import SkyCatalogue
from jaxdipole.sky.geometry import (
    at_redshift,
    background_table,
    distance_table,
    positions_mpc_h,
)

CHUNK = 1 << 20  # pairs per compiled call (one shape: one compilation)
# P(k) is evaluated once on these nodes and interpolated (log-log, linear): one array shape
# for any grid or table, and steps of 0.0035 in ln k put the interpolation error below 1e-5
# of P at the BAO wiggles
K_NODES = np.geomspace(1e-5, 30.0, 4096)


def tabulated_power(power_z0):
    """P(k) by log-log interpolation of ``power_z0`` on :data:`K_NODES` (a NumPy function)."""
    ln_k, ln_p = np.log(K_NODES), np.log(np.asarray(power_z0(K_NODES)))

    def power(k):
        k = np.asarray(k, dtype=float)
        return np.exp(np.interp(np.log(k).ravel(), ln_k, ln_p)).reshape(k.shape)

    return power


def j_tables(power_z0, d_max_mpc_h: float, smoothing_mpc_h: float = 0.0, step_mpc_h=0.5):
    """(d [n], 2 pi^2 J_1 [n], 2 pi^2 J_3 [n]) at z = 0 on d = step, 2 step, ..., by the
    trapezoid rule on k = 1e-4 .. k_max: ln-spaced below 0.02 h/Mpc, every 0.001 h/Mpc
    above (30 nodes per period of j_l(k d) at d = 200 Mpc/h), k_max = 10 h/Mpc, or 9 / R
    with smoothing (W = 2.6e-18 there)."""
    from scipy.special import spherical_jn

    k_max = 10.0 if smoothing_mpc_h <= 0 else min(10.0, 9.0 / smoothing_mpc_h)
    k = np.concatenate(
        [np.geomspace(1e-4, 0.02, 400, endpoint=False), np.arange(0.02, k_max, 1e-3)]
    )
    p = tabulated_power(power_z0)(k) * np.exp(-0.5 * (k * smoothing_mpc_h) ** 2)
    d = np.arange(step_mpc_h, d_max_mpc_h + 2 * step_mpc_h, step_mpc_h)
    kd = k[None, :] * d[:, None]
    w = np.gradient(k)  # trapezoid-like weights on the uneven grid
    j1 = (spherical_jn(1, kd) * (k * p * w)[None, :]).sum(axis=1)
    j3 = (spherical_jn(3, kd) * (k * p * w)[None, :]).sum(axis=1)
    return d, j1, j3


def footprint_expectation(
    randoms: SkyCatalogue,
    cosmo: Cosmology,
    config: MeasureConfig,
    bias,
    power_z0,
    smoothing_mpc_h: float = 0.0,
    n_numbers: int = 2000,
    n_kappa: int = 20000,
    seed: int = 0,
    kappa_positions: SkyCatalogue | None = None,
    redshift_response=None,
):
    """<xi_hat(d)> [n_bins, n_d] for the footprint and n(z) of ``randoms`` (module
    docstring).

    Parameters
    ----------
    randoms : SkyCatalogue
        The number counts' randoms: the footprint and n(z).
    cosmo : Cosmology
    config : MeasureConfig
        The measurement's bins (its method is not used: the sums here are by pairs).
    bias : callable
        ``bias(z)``, the number counts' linear bias (NumPy in, NumPy out).
    power_z0 : callable
        ``power_z0(k_h_mpc)``, the linear P(k) at z = 0 in (Mpc/h)^3.
    smoothing_mpc_h : float
        The Gaussian smoothing R in Mpc/h of the number counts (0: none).
    n_numbers, n_kappa : int
        Random subsample sizes per bin of the number-count and kappa positions (the Monte
        Carlo over pairs).
    seed : int
        The subsamples' seed.
    kappa_positions : SkyCatalogue or None
        The kappa sample (None: the randoms, for a kappa sample that is the number-count
        sample).
    redshift_response : sequence of float or None
        epsilon_z per bin, the kappa estimator's redshift response over its response
        (dipole/doppler.py); None: 0, kappa_hat = kappa_v.

    Returns
    -------
    numpy.ndarray
        [n_bins, n_d], the estimator's linear-theory mean.
    """
    import jax
    from scipy.interpolate import CubicSpline
    from scipy.spatial import cKDTree

    from jaxdipole.dipole.wide_angle import pair_correlation

    d_bins, width = np.asarray(config.d_mpc_h), config.width_mpc_h
    r_max = float(d_bins.max() + 0.5 * width)
    d_tab, j1_tab, j3_tab = j_tables(power_z0, r_max, smoothing_mpc_h)
    j1s, j3s = CubicSpline(d_tab, j1_tab), CubicSpline(d_tab, j3_tab)
    table = distance_table(cosmo, config.z_edges[-1])
    kcat = randoms if kappa_positions is None else kappa_positions
    rng = np.random.default_rng(seed)

    eps_bins = (
        np.zeros(config.n_bins)
        if redshift_response is None
        else np.asarray(redshift_response, dtype=float)
    )
    if eps_bins.shape != (config.n_bins,):
        raise ConfigError(
            f"'redshift_response' = {eps_bins.tolist()}: one value per redshift bin "
            f"({config.n_bins})",
            fields=("redshift_response",),
        )

    @jax.jit
    def xi_mu(b1, z1, z2, r1, r2, cos_t, d, j1, j3, eps):
        return pair_correlation(cosmo, b1, z1, r1, r2, cos_t, d, j1, j3, 0.0, z2=z2, epsilon_z=eps)

    out = np.zeros((config.n_bins, len(d_bins)))
    for i in range(config.n_bins):
        lo, hi = config.z_edges[i], config.z_edges[i + 1]
        sub = []
        for cat, n in ((randoms, n_numbers), (kcat, n_kappa)):
            idx = np.flatnonzero((cat.z >= lo) & (cat.z < hi))
            sub.append(cat.take(rng.choice(idx, size=min(n, len(idx)), replace=False)))
        (x1, n1), (x2, _) = (positions_mpc_h(c, table) for c in sub)
        pairs = cKDTree(x1).sparse_distance_matrix(cKDTree(x2), r_max, output_type="ndarray")
        a, b, dist = pairs["i"], pairs["j"], pairs["v"]
        bins = bin_membership(dist, d_bins, width)
        keep = (bins < len(d_bins)) & (dist > 0)
        a, b, dist, bins = a[keep], b[keep], dist[keep], bins[keep]
        r1, r2 = np.linalg.norm(x1[a], axis=1), np.linalg.norm(x2[b], axis=1)
        mu1 = np.einsum("pa,pa->p", x2[b] - x1[a], n1[a]) / dist
        cos_t = np.einsum("pa,pa->p", x1[a], x2[b]) / (r1 * r2)
        z1, z2 = sub[0].z[a], sub[1].z[b]
        num = np.zeros(len(d_bins))
        for s in range(0, len(a), CHUNK):
            sl = slice(s, s + CHUNK)
            m = len(dist[sl])
            pad = lambda v, fill: np.concatenate([v, np.full(CHUNK - m, fill)])  # noqa: E731
            xi = xi_mu(
                pad(bias(z1[sl]), 1.0),
                pad(z1[sl], z1[0]),
                pad(z2[sl], z1[0]),
                pad(r1[sl], r1[0]),
                pad(r2[sl], r2[0]),
                pad(cos_t[sl], 1.0),
                pad(dist[sl], 10.0),
                pad(j1s(dist[sl]), 0.0),
                pad(j3s(dist[sl]), 0.0),
                eps_bins[i],
            )
            num += np.bincount(
                bins[sl], weights=np.asarray(xi)[:m] * mu1[sl], minlength=len(d_bins)
            )
        den = np.bincount(bins, weights=mu1**2, minlength=len(d_bins))
        out[i] = num / den
    return out


def b0_bias(b0: float, cosmo: Cosmology, z_max: float = 1.0):
    """b(z) = b0 / D(z) (the DESI convention for BGS), as a NumPy function of z."""
    table = background_table(cosmo, z_max)
    return lambda z: b0 / at_redshift(table, "D", z)
