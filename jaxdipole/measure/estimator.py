"""The dipole estimator on sky catalogues with randoms (docs/physics.md section 12).

Per redshift bin [z_lo, z_hi) (number-count, random and kappa objects all in the bin, as
the forecast's bins), with alpha = sum_D w / sum_R w:

    xi_hat(d) = [ S_1(D, K kappa) - alpha S_1(R, K kappa) ] / [ alpha S_2(R, K) ],

S_m the pair sums of :mod:`jaxdipole.sky.pairs` (number-count side first: its line of
sight, the end-point one, is the paper's and the forecast's ``--sky full``). The numerator
is the pair sum of Delta kappa mu with Delta = D / (alpha R) - 1 estimated by D - alpha R;
the denominator counts the same pairs with the randoms in place of the galaxies and mu^2,
so that a correlation xi(d, mu) = xi_dip(d) mu is returned as xi_dip for any footprint,
weights and n(z), as the box estimator's 'counted' normalisation is for the periodic box.
The kappa catalogue's own positions serve as its randoms in the denominator: its
clustering is uncorrelated with the randoms, so sum_R sum_K averages to the unclustered
count.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxdipole._options import check_fields, choice, integer, number, switch
from jaxdipole.cosmology import Cosmology
from jaxdipole.errors import ConfigError
from jaxdipole.sky.catalogues import SkyCatalogue, check_redshifts
from jaxdipole.sky.footprint import check_inside, occupied_pixels
from jaxdipole.sky.geometry import distance_table, positions_mpc_h
from jaxdipole.sky.grid import grid_pair_sums
from jaxdipole.sky.grid_regions import grid_pair_sums_by_region
from jaxdipole.sky.noise import noise_covariance
from jaxdipole.sky.pairs import pair_sums, pair_sums_by_region

METHODS = ("hybrid", "grid", "pairs")
LINES_OF_SIGHT = ("end-point",)
WHAT = "measure option"
JACKKNIFE_CROSS = ("mohammad-percival", "delete-one")


def cross_pair_weight(rule: str, n_regions: int) -> float:
    """The weight of the pairs with one end in the region left out (MeasureConfig's
    ``jackknife_cross``): Mohammad & Percival (2022, MNRAS 514, 1289), alpha = n / (2 +
    sqrt(2) (n - 1)), or 1 for the plain delete-one jackknife."""
    if rule == "delete-one":
        return 1.0
    return n_regions / (2.0 + np.sqrt(2.0) * (n_regions - 1))


@dataclasses.dataclass(frozen=True)
class MeasureConfig:
    """What a measurement depends on besides its catalogues and cosmology.

    Parameters
    ----------
    z_edges : tuple of float
        Redshift bin edges.
    d_mpc_h : tuple of float
        Separation-bin centres in Mpc/h.
    width_mpc_h : float
        The separation bins' width in Mpc/h ([d - w/2, d + w/2), non-overlapping).
    method : {"hybrid", "grid", "pairs"}
        ``hybrid`` (default): the separation bins wholly below ``exact_below_mpc_h`` by the
        exact pair count, the others by FFT on the grid; ``grid``: every bin by FFT (any
        size; the cell smears the separations across the bins' edges, a few per cent of
        the signal at d = 10 Mpc/h on 4 Mpc/h cells); ``pairs``: every bin by the exact
        pair count (a cell list, sky/pairs.py; small catalogues or small separations).
    exact_below_mpc_h : float
        ``hybrid`` only: a bin [d - w/2, d + w/2) with d + w/2 <= this is summed by exact
        pairs, so that the pair count never reaches beyond it (default 25 Mpc/h: the
        preset's bins at 10 and 20 Mpc/h, where the S/N peaks; docs/analysis.md).
    cell_mpc_h : float
        The grid's cell in Mpc/h (grid and hybrid, and the noise covariance's).
    line_of_sight : {"end-point"}
        The line of sight at the number-count galaxy (the paper's estimator).
    noise_errors : bool
        Also the exact kappa-noise covariance of xi_hat per bin (noise.py, on the grid of
        ``cell_mpc_h`` whatever the method), every kappa object's noise variance taken as
        the variance of kappa_hat in the bin (noise-dominated: the Doppler convergence is
        ~1e-3 against a size noise of ~0.3).
    jackknife : int
        Number of equal-area jackknife regions drawn from the randoms (sky/regions.py; 0:
        none): xi with each region left out, per bin, and their covariance.
    jackknife_cross : {"mohammad-percival", "delete-one"}
        How much of the pairs with one end in the region left out goes with it: a weight
        n / (2 + sqrt(2) (n - 1)) (Mohammad & Percival 2022, for n regions; unbiased where
        the shot noise dominates, as the kappa noise does here) or all of them (the plain
        delete-one jackknife, which counts those pairs' noise twice).
    """

    z_edges: tuple[float, ...]
    d_mpc_h: tuple[float, ...]
    width_mpc_h: float = number(
        dataclasses.MISSING, "separation-bin width [Mpc/h]", "MPC_H", positive=True
    )
    method: str = choice(
        "hybrid",
        METHODS,
        "hybrid: exact pairs for the separation bins below the exact-below scale, FFT on the "
        "grid above (default); grid: FFT pair sums for every bin; pairs: exact pair count "
        "for every bin (small catalogues)",
    )
    exact_below_mpc_h: float = number(
        25.0,
        "hybrid: bins with d + w/2 at most this [Mpc/h] by exact pairs (default 25)",
        "MPC_H",
        positive=True,
    )
    cell_mpc_h: float = number(4.0, "grid cell [Mpc/h] (default 4)", "MPC_H", positive=True)
    line_of_sight: str = choice(
        "end-point", LINES_OF_SIGHT, "the line of sight at the number-count galaxy"
    )
    noise_errors: bool = switch(
        "also the exact kappa-noise covariance of xi per bin (xi_noise_err; the noise "
        "variance per object from kappa_hat's scatter; docs/physics.md section 13)"
    )
    jackknife: int = integer(
        0,
        0,
        100_000,
        "equal-area jackknife regions from the randoms (0: none; 100 or more for a "
        "covariance): xi with each region left out and the jackknife covariance per bin",
    )
    jackknife_cross: str = choice(
        "mohammad-percival",
        JACKKNIFE_CROSS,
        "the weight with which a pair with one end in the region left out goes with it: "
        "mohammad-percival (n / (2 + sqrt(2) (n - 1)), default) or delete-one (1)",
    )

    def __post_init__(self):
        check_fields(self, WHAT)
        z = np.asarray(self.z_edges, dtype=float)
        d = np.asarray(self.d_mpc_h, dtype=float)
        object.__setattr__(self, "z_edges", tuple(float(v) for v in z))
        object.__setattr__(self, "d_mpc_h", tuple(float(v) for v in d))
        if z.ndim != 1 or len(z) < 2 or not np.all(np.diff(z) > 0) or z[0] <= 0:
            raise ConfigError(
                f"{WHAT} 'z_edges' = {z.tolist()}: must be increasing, > 0, at least two",
                fields=("z_edges",),
            )
        if d.ndim != 1 or len(d) == 0 or not np.all(np.diff(d) >= self.width_mpc_h * (1 - 1e-9)):
            raise ConfigError(
                f"{WHAT} 'd_mpc_h' = {d.tolist()}: must be increasing and at least "
                f"'width_mpc_h' = {self.width_mpc_h:g} apart (bins [d - w/2, d + w/2) must not "
                "overlap)",
                fields=("d_mpc_h", "width_mpc_h"),
            )
        if self.jackknife == 1:
            raise ConfigError(
                f"{WHAT} 'jackknife' = 1: one region leaves nothing; 0 (none) or at least 2",
                fields=("jackknife",),
            )
        if d[0] - 0.5 * self.width_mpc_h <= 0:
            raise ConfigError(
                f"{WHAT} 'd_mpc_h' = {d.tolist()}: the first bin must start above 0 "
                f"(d - w/2 > 0 with 'width_mpc_h' = {self.width_mpc_h:g})",
                fields=("d_mpc_h", "width_mpc_h"),
            )

    @property
    def n_bins(self) -> int:
        """Number of redshift bins."""
        return len(self.z_edges) - 1

    @property
    def exact_bins(self) -> np.ndarray:
        """Which separation bins are summed by exact pairs (bool [n_d]): all with
        ``pairs``, none with ``grid``, those with d + w/2 <= exact_below with ``hybrid``."""
        d = np.asarray(self.d_mpc_h)
        if self.method == "hybrid":
            return d + 0.5 * self.width_mpc_h <= self.exact_below_mpc_h * (1 + 1e-12)
        return np.full(len(d), self.method == "pairs")


def _split_sums(config: MeasureConfig, exact_sums, grid_sums):
    """One result [..., n_d] from ``exact_sums(d)`` on the exact bins and ``grid_sums(d)``
    on the others (each called only when it has bins; each returns arrays with d last,
    or tuples and lists of them)."""
    d = np.asarray(config.d_mpc_h)
    exact = config.exact_bins
    parts = []
    if exact.any():
        parts.append((exact, exact_sums(d[exact])))
    if not exact.all():
        parts.append((~exact, grid_sums(d[~exact])))

    def merge(*pieces):
        first = pieces[0]
        if isinstance(first, (tuple, list)):
            return type(first)(merge(*group) for group in zip(*pieces))
        out = np.zeros(first.shape[:-1] + (len(d),))
        for (mask, _), piece in zip(parts, pieces):
            out[..., mask] = piece
        return out

    return merge(*(p for _, p in parts))


def check_catalogues(numbers: SkyCatalogue, randoms: SkyCatalogue, kappa: SkyCatalogue, config):
    """Every refusal before any pair is counted (module docstrings of catalogues and
    footprint): z inside the bins, kappa values present, galaxies inside the randoms.
    Returns the randoms' :func:`~jaxdipole.sky.footprint.occupied_pixels`."""
    if kappa.kappa_hat is None:
        raise ConfigError(f"{kappa.name}: no kappa_hat column")
    for cat in (numbers, randoms, kappa):
        check_redshifts(cat, config.z_edges)
    occupied = occupied_pixels(randoms)
    check_inside(numbers, randoms, occupied)
    check_inside(kappa, randoms, occupied)
    return occupied


def measure_bin(
    numbers, randoms, kappa, table, config: MeasureConfig, i: int, regions=None
) -> dict:
    """xi_hat [n_d] of redshift bin ``i`` and its parts (module docstring), NumPy arrays;
    with ``regions`` (sky/regions.Regions, when ``config.jackknife``) also
    ``xi_jackknife`` [n_regions, n_d], xi with each region left out."""
    lo, hi = config.z_edges[i], config.z_edges[i + 1]
    parts = []
    for cat in (numbers, randoms, kappa):
        rows = (cat.z >= lo) & (cat.z < hi)
        if not rows.any():
            raise ConfigError(f"{cat.name}: no rows in z bin {i} [{lo:g}, {hi:g})")
        parts.append(cat.take(rows))
    d_cat, r_cat, k_cat = parts
    (xd, nd), (xr, nr), (xk, _) = (positions_mpc_h(c, table) for c in (d_cat, r_cat, k_cat))
    alpha = d_cat.total_weight / r_cat.total_weight
    d, w = config.d_mpc_h, config.width_mpc_h

    def sums(x, n, weight, value, order):
        return _split_sums(
            config,
            lambda dd: pair_sums(x, n, weight, xk, value, dd, w, order),
            lambda dd: grid_pair_sums(x, n, weight, xk, value, dd, w, order, config.cell_mpc_h),
        )

    # D - alpha R in one pass: the sums are linear in the number-count weights
    x_dr, n_dr = np.concatenate([xd, xr]), np.concatenate([nd, nr])
    w_dr = np.concatenate([d_cat.weight, -alpha * r_cat.weight])
    signal = sums(x_dr, n_dr, w_dr, k_cat.weight * k_cat.kappa_hat, 1)
    norm = alpha * sums(xr, nr, r_cat.weight, k_cat.weight, 2)
    empty = np.flatnonzero(norm <= 0)
    if len(empty):
        raise ConfigError(
            f"z bin {i} [{lo:g}, {hi:g}): no random-kappa pairs at d = "
            f"{[d[j] for j in empty]} Mpc/h (the footprint is smaller than the separation)"
        )
    out = {
        "xi": signal / norm,
        "signal_sum": signal,
        "norm_sum": norm,
        "alpha": np.float64(alpha),
        "n_objects": np.array([len(d_cat.z), len(r_cat.z), len(k_cat.z)]),
    }
    if config.jackknife:
        out["xi_jackknife"] = _without_each_region(parts, (xd, nd, xr, nr, xk), regions, config)
    if config.noise_errors:
        var = float(np.var(k_cat.kappa_hat))
        out["kappa_hat_variance"] = np.float64(var)
        out["noise_cov"] = noise_covariance(
            x_dr, n_dr, w_dr, xk, k_cat.weight**2 * var, norm, d, w, config.cell_mpc_h
        )
    return out


def jackknife_regions(randoms: SkyCatalogue, config: MeasureConfig):
    """The jackknife's regions (sky/regions.py), drawn from every random so that they are
    the same sky cells for every bin and on a resumed run; None without a jackknife."""
    from jaxdipole.sky.regions import equal_area_regions

    if not config.jackknife:
        return None
    return equal_area_regions(randoms.ra_deg, randoms.dec_deg, config.jackknife)


def _without_each_region(parts, positions, regions, config: MeasureConfig) -> np.ndarray:
    """xi [n_regions, n_d] with region k left out (the jackknife): the pairs with both ends
    in k removed, those with one end in k removed with the weight of
    :func:`cross_pair_weight`, alpha recomputed without k's objects. Exact bins: one
    labelled pass (sky/pairs.pair_sums_by_region); grid bins: the per-cell correlations of
    sky/grid_regions.py, a cost that does not grow with the number of regions, and each
    region's own pairs on a grid of its own."""
    from jaxdipole.sky.regions import region_index

    d_cat, r_cat, k_cat = parts
    xd, nd, xr, nr, xk = positions
    lab_d, lab_r, lab_k = (region_index(regions, c.ra_deg, c.dec_deg) for c in parts)
    n_reg = regions.n_regions
    w = config.width_mpc_h
    value = k_cat.weight * k_cat.kappa_hat

    def by_region(x, n, weight, lab, orders_values):
        return _split_sums(
            config,
            lambda dd: pair_sums_by_region(
                x, n, weight, lab, xk, lab_k, n_reg, dd, w, orders_values
            ),
            lambda dd: grid_pair_sums_by_region(
                x, n, weight, lab, xk, lab_k, n_reg, dd, w, orders_values, config.cell_mpc_h
            ),
        )

    (sd,) = by_region(xd, nd, d_cat.weight, lab_d, ((1, value),))
    sr, nr2 = by_region(xr, nr, r_cat.weight, lab_r, ((1, value), (2, k_cat.weight)))
    a = cross_pair_weight(config.jackknife_cross, n_reg)

    def left(parts3):
        total, touched, inside = parts3
        return total[None, :] - inside - a * (touched - inside)

    wd_k = np.bincount(lab_d, weights=d_cat.weight, minlength=n_reg)
    wr_k = np.bincount(lab_r, weights=r_cat.weight, minlength=n_reg)
    alpha_k = ((d_cat.total_weight - wd_k) / (r_cat.total_weight - wr_k))[:, None]
    norm = alpha_k * left(nr2)
    if np.any(norm <= 0):
        k = int(np.argwhere(norm <= 0)[0, 0])
        raise ConfigError(
            f"'jackknife' = {n_reg} regions: with region {k} left out no random-kappa pairs "
            "remain in a separation bin (fewer regions, or a larger footprint)",
            fields=("jackknife",),
        )
    return (left(sd) - alpha_k * left(sr)) / norm


def measure_dipole(
    numbers: SkyCatalogue,
    randoms: SkyCatalogue,
    kappa: SkyCatalogue,
    cosmo: Cosmology,
    config: MeasureConfig,
    bins=None,
    on_bin=None,
) -> list[dict]:
    """:func:`measure_bin` for every redshift bin (or those in ``bins``), after
    :func:`check_catalogues`; ``on_bin(i, result)`` is called as each bin finishes.

    xi_hat = [S1(D, K kappa) - alpha S1(R, K kappa)] / [alpha S2(R, K)], the end-point line
    of sight at the number-count galaxy (docs/physics.md section 12).

    Parameters
    ----------
    numbers, randoms, kappa : SkyCatalogue
        The number-count catalogue, its randoms and the kappa catalogue.
    cosmo : Cosmology
        The cosmology of the redshift-distance relation.
    config : MeasureConfig
    bins : iterable of int or None
        The redshift bins to measure (None: all).
    on_bin : callable or None
        ``on_bin(i, result)`` after each bin.

    Returns
    -------
    list of dict
        Per bin: ``xi`` [n_d], ``signal_sum``, ``norm_sum``, ``alpha`` (numbers over
        randoms, by weight), ``n_objects`` and, with ``noise_errors``, ``noise_cov``
        [n_d, n_d] and ``kappa_hat_variance``; NumPy arrays.
    """
    check_catalogues(numbers, randoms, kappa, config)
    table = distance_table(cosmo, config.z_edges[-1])
    regions = jackknife_regions(randoms, config)
    out = []
    for i in range(config.n_bins) if bins is None else bins:
        result = measure_bin(numbers, randoms, kappa, table, config, i, regions)
        if on_bin is not None:
            on_bin(i, result)
        out.append(result)
    return out
