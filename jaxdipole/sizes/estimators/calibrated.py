"""Kappa estimators that compare a galaxy's size with a calibration made on the unlensed
sample (docs/physics.md section 5): what each conditions on decides its response to
magnification.

- ``paper`` (the paper, Section 2): kappa_hat = R / Rbar - 1 in cells of observed r
  magnitude (0.1 mag) and z (0.01). Lensing moves m_r, so a magnified galaxy is compared
  with the larger galaxies of a brighter cell: eta = 1 - 2 alpha for R ~ L^alpha.
- ``redshift``: cells in z only (what ``paper`` becomes with a single magnitude cell).
- ``invariant``: cells in quantities lensing does not change: z, observed g - r and the
  observed mean surface brightness within R, mu = m_r + 2.5 log10(2 pi R^2) (flux and area
  both grow by 1 + 2 kappa). Only the flux limit still acts: at fixed mu it is a cut in R.
- ``fundamental-plane``: for galaxies with a measured velocity dispersion (early types),
  ln R against the plane ln R = c0 + c1 ln sigma_v + c2 mu fitted by least squares in each
  redshift cell (0.02); kappa_hat = ln R - plane (sigma_v and mu are invariant). Galaxies
  without sigma_v use ``invariant`` cells calibrated on those galaxies alone.

Each estimator has ``calibrate(base, z_edges)`` (the unlensed selected sample) and
``kappa_hat(cat, calibration)``; ``scatter`` is the rms of kappa_hat on the calibration
sample with the degrees of freedom the calibration used restored (n/(n - p) per cell), so
that it estimates the population's scatter, not the in-sample one. The response of each to
kappa is measured by injection (``sizes/estimators/response.py``); the galaxy-model derivative exists
for ``paper``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from jaxdipole.errors import ConfigError
from jaxdipole.galaxies.catalogue import Catalogue


def observed_surface_brightness(cat: Catalogue) -> np.ndarray:
    """m_r + 2.5 log10(2 pi R_arcsec^2), mag/arcsec^2: the mean surface brightness within the
    half-light radius, unchanged by lensing."""
    return cat.mag_r + 2.5 * np.log10(2.0 * math.pi * cat.r_half_arcsec**2)


COORDINATES = {
    "mag_r": lambda cat: cat.mag_r,
    "z": lambda cat: cat.z,
    "g_r": lambda cat: cat.mag_g - cat.mag_r,
    "mu_obs": observed_surface_brightness,
}


def early_type(cat: Catalogue) -> np.ndarray:
    """Galaxies with a measured velocity dispersion."""
    return np.isfinite(cat.sigma_v_km_s)


@dataclasses.dataclass(frozen=True)
class CellCalibration:
    edges: tuple[np.ndarray, ...]
    mean_r: np.ndarray  # mean R_arcsec per flattened cell, NaN where empty
    count: np.ndarray  # galaxies per flattened cell


@dataclasses.dataclass(frozen=True)
class CellEstimator:
    """kappa_hat = R / Rbar(cell) - 1 in cells of ``coordinates`` with ``widths``; z cells
    start at the first bin edge. ``population``: 'all', or 'late' (galaxies without
    sigma_v; the others get NaN)."""

    name: str
    coordinates: tuple[str, ...]
    widths: tuple[float, ...]
    population: str = "all"

    def __post_init__(self):
        for c, w in zip(self.coordinates, self.widths, strict=True):
            if c not in COORDINATES:
                raise ConfigError(f"estimator {self.name!r}: unknown coordinate {c!r}")
            if not (isinstance(w, (int, float)) and math.isfinite(w) and w > 0):
                raise ConfigError(
                    f"estimator {self.name!r}: cell width for {c} = {w!r}: must be > 0"
                )

    def _members(self, cat):
        return ~early_type(cat) if self.population == "late" else np.ones(len(cat), dtype=bool)

    def _edges(self, base: Catalogue, z_edges) -> tuple[np.ndarray, ...]:
        out = []
        for c, w in zip(self.coordinates, self.widths):
            if c == "z":
                z = np.asarray(z_edges, dtype=float)
                out.append(np.round(np.arange(z[0], z[-1] + 1e-9, w), 10))
            else:
                v = COORDINATES[c](base)
                v = v[np.isfinite(v)]
                lo = (math.floor(float(np.min(v)) / w) - 1) * w
                out.append(np.arange(lo, float(np.max(v)) + 2 * w, w))
        return tuple(out)

    def _index(self, cat: Catalogue, edges):
        idx, ok = [], self._members(cat)
        for c, e in zip(self.coordinates, edges):
            i = np.digitize(COORDINATES[c](cat), e) - 1
            ok &= (i >= 0) & (i < len(e) - 1)
            idx.append(np.where(ok, i, 0))
        shape = tuple(len(e) - 1 for e in edges)
        return np.where(ok, np.ravel_multi_index(idx, shape), -1), int(np.prod(shape))

    def calibrate(self, base: Catalogue, z_edges, edges=None) -> CellCalibration:
        edges = self._edges(base, z_edges) if edges is None else edges
        flat, size = self._index(base, edges)
        use = flat >= 0
        n = np.bincount(flat[use], minlength=size)
        s = np.bincount(flat[use], weights=base.r_half_arcsec[use], minlength=size)
        with np.errstate(invalid="ignore", divide="ignore"):
            return CellCalibration(edges, np.where(n > 0, s / n, np.nan), n)

    def kappa_hat(self, cat: Catalogue, calib: CellCalibration) -> np.ndarray:
        flat, _ = self._index(cat, calib.edges)
        rbar = np.where(flat >= 0, calib.mean_r[np.maximum(flat, 0)], np.nan)
        return cat.r_half_arcsec / rbar - 1.0

    def dof_factor(self, cat: Catalogue, calib: CellCalibration) -> np.ndarray:
        """n / (n - 1) of each galaxy's cell (NaN for cells of one galaxy)."""
        flat, _ = self._index(cat, calib.edges)
        n = np.where(flat >= 0, calib.count[np.maximum(flat, 0)], 0).astype(float)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(n > 1, n / (n - 1), np.nan)


def _invariant_basis(cat):
    """A cubic in mu and a quadratic in g - r (centred near the sample's means)."""
    mu = observed_surface_brightness(cat) - 21.0
    c = cat.mag_g - cat.mag_r - 1.0
    return np.stack([np.ones(len(cat)), mu, mu**2, mu**3, c, c**2, mu * c], axis=1)


def _plane_basis(cat):
    """The fundamental plane's (1, ln sigma_v, mu)."""
    with np.errstate(invalid="ignore"):
        ln_sv = np.log(cat.sigma_v_km_s)
    return np.stack([np.ones(len(cat)), ln_sv, observed_surface_brightness(cat)], axis=1)


BASES = {"invariant": _invariant_basis, "plane": _plane_basis}


@dataclasses.dataclass(frozen=True)
class RegressionCalibration:
    z_cells: np.ndarray
    coef: np.ndarray  # [n_cells, n_basis], NaN where a cell has too few galaxies
    count: np.ndarray


@dataclasses.dataclass(frozen=True)
class RegressionEstimator:
    """kappa_hat = ln R - E[ln R | z cell, basis], the conditional mean a least-squares fit
    of ln R on ``basis`` (BASES) in each redshift cell of ``z_cell``; no galaxy falls in an
    uncalibrated cell, as it can in sparse cells of several quantities (where a galaxy that
    the magnification lets in would be dropped, the most biased ones first). ``population``:
    'all', 'early' (with sigma_v) or 'late'; the others get NaN. A cell with fewer than
    ``min_galaxies`` uses the nearest calibrated cell's relation."""

    name: str
    basis: str
    population: str = "all"
    z_cell: float = 0.02
    min_galaxies: int = 50

    def _members(self, cat):
        early = early_type(cat)
        return {"all": np.ones(len(cat), dtype=bool), "early": early, "late": ~early}[
            self.population
        ]

    def _cell(self, cat, z_cells):
        i = np.digitize(cat.z, z_cells) - 1
        return np.where(self._members(cat) & (i >= 0) & (i < len(z_cells) - 1), i, -1)

    def calibrate(self, base: Catalogue, z_edges, edges=None) -> RegressionCalibration:
        z = np.asarray(z_edges, dtype=float)
        z_cells = np.round(np.arange(z[0], z[-1] + 1e-9, self.z_cell), 10)
        cell = self._cell(base, z_cells)
        x, y = BASES[self.basis](base), np.log(base.r_half_arcsec)
        coef = np.full((len(z_cells) - 1, x.shape[1]), np.nan)
        count = np.bincount(cell[cell >= 0], minlength=len(z_cells) - 1)
        fitted = np.flatnonzero(count >= max(self.min_galaxies, x.shape[1] + 1))
        if fitted.size == 0:
            raise ConfigError(
                f"estimator {self.name!r}: no redshift cell has {self.min_galaxies} galaxies to "
                "calibrate on"
            )
        for i in fitted:
            m = cell == i
            coef[i] = np.linalg.lstsq(x[m], y[m], rcond=None)[0]
        # a sparse cell takes the nearest calibrated cell's relation (and its count)
        near = fitted[np.argmin(np.abs(np.arange(len(coef))[:, None] - fitted[None, :]), axis=1)]
        return RegressionCalibration(z_cells, coef[near], count[near])

    def kappa_hat(self, cat: Catalogue, calib: RegressionCalibration) -> np.ndarray:
        cell = self._cell(cat, calib.z_cells)
        coef = np.where((cell >= 0)[:, None], calib.coef[np.maximum(cell, 0)], np.nan)
        with np.errstate(invalid="ignore"):
            return np.log(cat.r_half_arcsec) - np.sum(BASES[self.basis](cat) * coef, axis=1)

    def dof_factor(self, cat: Catalogue, calib: RegressionCalibration) -> np.ndarray:
        cell = self._cell(cat, calib.z_cells)
        n = np.where(cell >= 0, calib.count[np.maximum(cell, 0)], 0).astype(float)
        k = calib.coef.shape[1]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(n > k, n / (n - k), np.nan)


@dataclasses.dataclass(frozen=True)
class SplitEstimator:
    """``early`` for galaxies with sigma_v, ``late`` for the others."""

    name: str
    early: RegressionEstimator
    late: RegressionEstimator

    def calibrate(self, base, z_edges, edges=None):
        return (self.early.calibrate(base, z_edges), self.late.calibrate(base, z_edges))

    def kappa_hat(self, cat, calib):
        e = early_type(cat)
        return np.where(e, self.early.kappa_hat(cat, calib[0]), self.late.kappa_hat(cat, calib[1]))

    def dof_factor(self, cat, calib):
        e = early_type(cat)
        return np.where(
            e, self.early.dof_factor(cat, calib[0]), self.late.dof_factor(cat, calib[1])
        )


PAPER = CellEstimator("paper", ("mag_r", "z"), (0.1, 0.01))
ESTIMATORS = {
    "paper": PAPER,
    "redshift": CellEstimator("redshift", ("z",), (0.01,)),
    "invariant": RegressionEstimator("invariant", "invariant"),
    "fundamental-plane": SplitEstimator(
        "fundamental-plane",
        RegressionEstimator("plane", "plane", "early"),
        RegressionEstimator("invariant-late", "invariant", "late"),
    ),
}


def paper_estimator(mag_cell: float = 0.1, z_cell: float = 0.01) -> CellEstimator:
    return CellEstimator("paper", ("mag_r", "z"), (mag_cell, z_cell))


def scatter_per_bin(estimator, base: Catalogue, calib, z_edges) -> tuple[np.ndarray, np.ndarray]:
    """rms kappa_hat per redshift bin on the calibration sample, with the calibration's
    degrees of freedom restored, and the number of galaxies it used."""
    k = estimator.kappa_hat(base, calib)
    w = estimator.dof_factor(base, calib)
    ok = np.isfinite(k) & np.isfinite(w)
    ib = np.digitize(base.z, z_edges) - 1
    nb = len(z_edges) - 1
    ok &= (ib >= 0) & (ib < nb)
    n = np.bincount(ib[ok], minlength=nb)
    s = np.bincount(ib[ok], weights=(w * k**2)[ok], minlength=nb)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sqrt(s / n), n
