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

from jaxdipole._options import check_fields, choice, number, switch
from jaxdipole.cosmology import Cosmology
from jaxdipole.errors import ConfigError
from jaxdipole.sky.catalogues import SkyCatalogue, check_redshifts
from jaxdipole.sky.footprint import check_inside, occupied_pixels
from jaxdipole.sky.geometry import distance_table, positions_mpc_h
from jaxdipole.sky.grid import grid_pair_sums
from jaxdipole.sky.noise import noise_covariance
from jaxdipole.sky.pairs import pair_sums

METHODS = ("grid", "pairs")
LINES_OF_SIGHT = ("end-point",)
WHAT = "measure option"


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
    method : {"grid", "pairs"}
        FFT on a grid (any size; smoothed by the cell at small d) or a k-d tree pair count
        (exact, for small catalogues).
    cell_mpc_h : float
        The grid's cell in Mpc/h (grid only, and the noise covariance's).
    line_of_sight : {"end-point"}
        The line of sight at the number-count galaxy (the paper's estimator).
    noise_errors : bool
        Also the exact kappa-noise covariance of xi_hat per bin (noise.py, on the grid of
        ``cell_mpc_h`` whatever the method), every kappa object's noise variance taken as
        the variance of kappa_hat in the bin (noise-dominated: the Doppler convergence is
        ~1e-3 against a size noise of ~0.3).
    """

    z_edges: tuple[float, ...]
    d_mpc_h: tuple[float, ...]
    width_mpc_h: float = number(
        dataclasses.MISSING, "separation-bin width [Mpc/h]", "MPC_H", positive=True
    )
    method: str = choice(
        "grid",
        METHODS,
        "grid: FFT pair sums on cells of the grid's cell (default); pairs: exact k-d tree "
        "pair count (small catalogues)",
    )
    cell_mpc_h: float = number(4.0, "grid cell [Mpc/h] (default 4)", "MPC_H", positive=True)
    line_of_sight: str = choice(
        "end-point", LINES_OF_SIGHT, "the line of sight at the number-count galaxy"
    )
    noise_errors: bool = switch(
        "also the exact kappa-noise covariance of xi per bin (xi_noise_err; the noise "
        "variance per object from kappa_hat's scatter; docs/physics.md section 13)"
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


def measure_bin(numbers, randoms, kappa, table, config: MeasureConfig, i: int) -> dict:
    """xi_hat [n_d] of redshift bin ``i`` and its parts (module docstring), NumPy arrays."""
    lo, hi = config.z_edges[i], config.z_edges[i + 1]
    parts = []
    for cat in (numbers, randoms, kappa):
        sel = cat.take((cat.z >= lo) & (cat.z < hi))
        if len(sel.z) == 0:
            raise ConfigError(f"{cat.name}: no rows in z bin {i} [{lo:g}, {hi:g})")
        parts.append(sel)
    d_cat, r_cat, k_cat = parts
    (xd, nd), (xr, nr), (xk, _) = (positions_mpc_h(c, table) for c in (d_cat, r_cat, k_cat))
    alpha = d_cat.total_weight / r_cat.total_weight
    d, w = config.d_mpc_h, config.width_mpc_h

    def sums(x, n, weight, value, order):
        if config.method == "pairs":
            return pair_sums(x, n, weight, xk, value, d, w, order)
        return grid_pair_sums(x, n, weight, xk, value, d, w, order, config.cell_mpc_h)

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
    if config.noise_errors:
        var = float(np.var(k_cat.kappa_hat))
        out["kappa_hat_variance"] = np.float64(var)
        out["noise_cov"] = noise_covariance(
            x_dr, n_dr, w_dr, xk, k_cat.weight**2 * var, norm, d, w, config.cell_mpc_h
        )
    return out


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
    out = []
    for i in range(config.n_bins) if bins is None else bins:
        result = measure_bin(numbers, randoms, kappa, table, config, i)
        if on_bin is not None:
            on_bin(i, result)
        out.append(result)
    return out
