"""Blended scenes: a BGS galaxy with the field galaxies in front of and behind it, its
size measured with and without deblending, and the kappa response of that measurement
(docs/sizes.md, "Blending and PSF-model errors").

Neighbours are a Poisson draw, uncorrelated with the central galaxy, from the differential
r-band counts of :class:`NeighbourCounts`, uniformly over a disk that covers the stamp and
its wings. Each is a round exponential of median half-light radius
R_med(m) = R_19.5 10^(slope (m - 19.5)) with a lognormal scatter. The central galaxy is
the stage's round Sersic (the description's n) at the stamp's centre, drawn with the same
PSF, pixels and stamp rule as every stamp of the stage (sizes/imaging/stamps.py).

The images are noiseless: the quantity asked for is what a neighbour does to the size,
not the noise (which the stage's stamps measure separately). The fit's weights are the
noise rms the scene would have. The sky estimate is taken to hold the neighbours' *mean*
light (a survey's background is fitted on scales far larger than a stamp, and the faint
galaxies below detection are part of it): that mean surface brightness, from the counts,
is subtracted from every scene, so what remains is the fluctuation of the neighbours.

Deblending ('sep'): sources are detected on the scene with sep (SExtractor's algorithm,
threshold ``DETECT_SIGMA`` per pixel over ``DETECT_MIN_AREA`` pixels, multi-threshold
deblending), and the pixels of every segment other than the central galaxy's, dilated by
``MASK_DILATE_PX``, are given zero weight in the fit. Neighbours below detection stay.

Lensing: a uniform convergence kappa magnifies the whole scene about the central galaxy
before the PSF: every size x (1 + kappa), every flux x (1 + 2 kappa) and every offset
x (1 + kappa). The same source-plane neighbours are used at every kappa, so the dilution
of their surface density and the brightening that lets fainter ones matter (their
magnification bias) are both in the response, as they are on the sky. Neighbours at other
redshifts than the central galaxy's have another kappa; taking one kappa for all is exact
for the central galaxy's own term and first order for the rest.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from jaxdipole.errors import ConfigError, MissingDependencyError
from jaxdipole.sizes.imaging.stamps import (
    Imaging,
    coadd_rms,
    galaxy_flux_adu,
    galaxy_profile,
    require_galsim,
    stamp_size_px,
)
from jaxdipole.sizes.measurers.methods import HsmCalibration, measure_jaxfit

DETECT_SIGMA = 1.5
DETECT_MIN_AREA = 5
DEBLEND_NTHRESH = 32
DEBLEND_CONT = 0.005
MASK_DILATE_PX = 2
# neighbours whose light can reach the fitted cutout: the stamp's half-diagonal plus this
NEIGHBOUR_MARGIN_ARCSEC = 5.0
DEBLENDERS = ("none", "sep")


def require_sep():
    """sep, or an ImportError that says how to install it (an optional extra)."""
    try:
        import sep
    except ImportError:
        raise MissingDependencyError("deblending needs sep: pip install -e '.[blending]'") from None
    return sep


@dataclasses.dataclass(frozen=True)
class NeighbourCounts:
    """Differential r-band galaxy counts dN/dm (per deg^2 per mag) and sizes.

    Faint end (r > ``r_join``): the LSST Science Book (2009, Eq. 3.7) cumulative i-band
    counts N(< i) = 46 x 10^(0.31 (i - 25)) arcmin^-2 (fitted over 20.5 < i < 25.5; used to
    ``m_max`` = 27, where the true counts flatten, so the faint end is if anything
    overcounted), with r = i + ``r_minus_i``. Bright end: N(< 19.5) = ``n_bgs_deg2``, the
    DESI BGS Bright density (the DESI FDR Table 2.5 dN/dz per unit z summed over
    z = 0-0.5 in 0.1 bins: (1165 + 3074 + 1909 + 732 + 120) x 0.1 = 700 deg^-2), joined to
    the faint law at r_join = 20.5 + r_minus_i (the faint fit's edge) by one power law;
    brighter than 19.5 the slope is the Euclidean 0.6, the steepest a non-evolving
    population has (Yasuda et al. 2001 measure it brighter than r = 16).
    Sizes: exponential profiles, R_med = ``r_half_19p5_arcsec`` at r = 19.5 falling by
    ``size_slope_dex_per_mag``, lognormal scatter ``size_scatter_dex``: an approximation
    (no published relation of the faint field is read here) near the package mock's BGS
    galaxies at the limit (median 1.11 arcsec at 19 < r < 19.5, 1.31 at 18.5-19: -0.14 dex
    per mag); docs/sizes.md varies it by 2x both ways.
    """

    m_min: float = 16.0
    m_max: float = 27.0
    n_bgs_deg2: float = 700.0
    euclidean_slope: float = 0.6
    faint_norm_arcmin2: float = 46.0
    faint_slope: float = 0.31
    faint_pivot_i: float = 25.0
    faint_edge_i: float = 20.5
    r_minus_i: float = 0.4
    r_half_19p5_arcsec: float = 1.2
    size_slope_dex_per_mag: float = -0.13
    size_scatter_dex: float = 0.25
    size_factor: float = 1.0

    def __post_init__(self):
        for name in (
            "n_bgs_deg2",
            "faint_norm_arcmin2",
            "faint_slope",
            "euclidean_slope",
            "r_half_19p5_arcsec",
            "size_factor",
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and v > 0):
                raise ConfigError(f"neighbour counts: {name} = {v!r}: must be a number > 0")
        if not self.m_min < 19.5 < self.r_join < self.m_max:
            raise ConfigError(
                f"neighbour counts: need m_min < 19.5 < r_join < m_max, got m_min = "
                f"{self.m_min!r}, r_join = {self.r_join!r}, m_max = {self.m_max!r}"
            )

    @property
    def r_join(self) -> float:
        return self.faint_edge_i + self.r_minus_i

    def _faint_cumulative_deg2(self, m):
        i = np.asarray(m, dtype=float) - self.r_minus_i
        return (
            3600.0 * self.faint_norm_arcmin2 * 10.0 ** (self.faint_slope * (i - self.faint_pivot_i))
        )

    @property
    def middle_slope(self) -> float:
        """The power-law slope between 19.5 and r_join that joins the two anchors."""
        n_join = float(self._faint_cumulative_deg2(self.r_join))
        return math.log10(n_join / self.n_bgs_deg2) / (self.r_join - 19.5)

    def cumulative_deg2(self, m):
        """N(< m) per deg^2."""
        m = np.asarray(m, dtype=float)
        bright = self.n_bgs_deg2 * 10.0 ** (self.euclidean_slope * (m - 19.5))
        middle = self.n_bgs_deg2 * 10.0 ** (self.middle_slope * (m - 19.5))
        return np.where(
            m < 19.5, bright, np.where(m < self.r_join, middle, self._faint_cumulative_deg2(m))
        )

    def slope(self, m):
        """s = d log10 N(< m) / dm, the magnification-bias slope of the neighbours."""
        m = np.asarray(m, dtype=float)
        return np.where(
            m < 19.5,
            self.euclidean_slope,
            np.where(m < self.r_join, self.middle_slope, self.faint_slope),
        )

    def total_deg2(self) -> float:
        return float(self.cumulative_deg2(self.m_max) - self.cumulative_deg2(self.m_min))

    def draw_magnitudes(self, n: int, rng) -> np.ndarray:
        """Inverse-CDF draws between m_min and m_max."""
        grid = np.linspace(self.m_min, self.m_max, 4001)
        cdf = self.cumulative_deg2(grid) - self.cumulative_deg2(self.m_min)
        return np.interp(rng.uniform(0.0, cdf[-1], n), cdf, grid)

    def median_r_half_arcsec(self, m):
        m = np.asarray(m, dtype=float)
        return (
            self.size_factor
            * self.r_half_19p5_arcsec
            * 10.0 ** (self.size_slope_dex_per_mag * (m - 19.5))
        )

    def mean_surface_brightness_adu_arcsec2(self, config, m_from: float | None = None) -> float:
        """The neighbours' mean light per arcsec^2 (ADU per visit), int dN/dm F(m) dm over
        m_from (default m_min) to m_max."""
        lo = self.m_min if m_from is None else max(self.m_min, float(m_from))
        grid = np.linspace(lo, self.m_max, 4001)
        n = self.cumulative_deg2(grid)
        mid = 0.5 * (grid[1:] + grid[:-1])
        return float(np.sum(np.diff(n) * galaxy_flux_adu(mid, config)) / 3600.0**2)


@dataclasses.dataclass(frozen=True)
class Neighbours:
    """One scene's neighbours in the source plane: offsets (arcsec) from the central
    galaxy, half-light radii (arcsec) and r magnitudes."""

    dx_arcsec: np.ndarray
    dy_arcsec: np.ndarray
    r_half_arcsec: np.ndarray
    mag: np.ndarray


def scene_radius_arcsec(r_half_arcsec: float, imaging: Imaging) -> float:
    n = stamp_size_px(r_half_arcsec, imaging.config)
    return n * imaging.config.pixel_scale_arcsec / math.sqrt(2.0) + NEIGHBOUR_MARGIN_ARCSEC


def draw_neighbours(
    r_half_arcsec: float, imaging: Imaging, counts: NeighbourCounts, rng
) -> Neighbours:
    """A Poisson draw of the neighbours around one central galaxy (module docstring)."""
    rho = scene_radius_arcsec(r_half_arcsec, imaging)
    mean = counts.total_deg2() * math.pi * rho**2 / 3600.0**2
    n = int(rng.poisson(mean))
    rad = rho * np.sqrt(rng.uniform(0.0, 1.0, n))
    phi = rng.uniform(0.0, 2.0 * math.pi, n)
    mag = counts.draw_magnitudes(n, rng)
    r = counts.median_r_half_arcsec(mag) * 10.0 ** (
        counts.size_scatter_dex * rng.standard_normal(n)
    )
    return Neighbours(rad * np.cos(phi), rad * np.sin(phi), r, mag)


def render_scene(
    r_half_arcsec: float,
    mag: float,
    neighbours: Neighbours | None,
    imaging: Imaging,
    kappa: float = 0.0,
    pedestal_adu_arcsec2: float = 0.0,
) -> np.ndarray:
    """The noiseless scene (ADU per visit, mean neighbour light subtracted) on the central
    galaxy's stamp, magnified by a uniform ``kappa`` before the PSF (module docstring)."""
    galsim = require_galsim()

    cfg = imaging.config
    n_px = stamp_size_px(r_half_arcsec, cfg)
    s, fl = 1.0 + kappa, 1.0 + 2.0 * kappa
    parts = [galaxy_profile(r_half_arcsec, mag, cfg, kappa)]
    if neighbours is not None and len(neighbours.mag):
        flux = galaxy_flux_adu(neighbours.mag, cfg) * fl
        for dx, dy, r, f in zip(
            neighbours.dx_arcsec, neighbours.dy_arcsec, neighbours.r_half_arcsec, flux
        ):
            parts.append(galsim.Exponential(half_light_radius=r * s, flux=f).shift(dx * s, dy * s))
    scene = galsim.Convolve(galsim.Add(parts) if len(parts) > 1 else parts[0], imaging.psf)
    img = scene.drawImage(nx=n_px, ny=n_px, scale=cfg.pixel_scale_arcsec, dtype=np.float64).array
    return img - pedestal_adu_arcsec2 * cfg.pixel_scale_arcsec**2


def scene_rms(model: np.ndarray, imaging: Imaging, pedestal_adu_arcsec2: float = 0.0) -> np.ndarray:
    """The coadd's noise rms of a scene (sizes/imaging/stamps.py), the neighbours' mean light
    counted as sky."""
    return coadd_rms(model, imaging, pedestal_adu_arcsec2 * imaging.config.pixel_scale_arcsec**2)


def _dilate(mask: np.ndarray, n_px: int) -> np.ndarray:
    out = mask.copy()
    for _ in range(n_px):
        grown = out.copy()
        grown[1:, :] |= out[:-1, :]
        grown[:-1, :] |= out[1:, :]
        grown[:, 1:] |= out[:, :-1]
        grown[:, :-1] |= out[:, 1:]
        out = grown
    return out


def neighbour_mask(image: np.ndarray, rms: np.ndarray) -> np.ndarray:
    """Pixels of every detected source other than the central one (module docstring)."""
    sep = require_sep()

    data = np.ascontiguousarray(image, dtype=np.float64)
    err = np.ascontiguousarray(rms, dtype=np.float64)
    _, seg = sep.extract(
        data,
        DETECT_SIGMA,
        err=err,
        minarea=DETECT_MIN_AREA,
        deblend_nthresh=DEBLEND_NTHRESH,
        deblend_cont=DEBLEND_CONT,
        segmentation_map=True,
    )
    c = image.shape[0] // 2
    own = seg[c, c]
    others = (seg > 0) & (seg != own)
    grown = _dilate(others, MASK_DILATE_PX)
    return grown & (seg != own) if own > 0 else grown


@dataclasses.dataclass(frozen=True)
class SceneSize:
    """The measured half-light radius (arcsec) of one scene, NaN where the fit failed."""

    r_half_arcsec: float
    ok: bool
    n_masked_px: int


def measure_scene(
    image: np.ndarray,
    rms: np.ndarray,
    imaging: Imaging,
    calib: HsmCalibration,
    tables: dict,
    deblender: str = "none",
) -> SceneSize:
    """The stage's jaxfit size of the central galaxy, with the detected neighbours' pixels
    given zero weight when ``deblender`` is 'sep'."""
    if deblender not in DEBLENDERS:
        raise ConfigError(f"deblender = {deblender!r}: must be one of {', '.join(DEBLENDERS)}")
    n_masked = 0
    if deblender == "sep":
        mask = neighbour_mask(image, rms)
        n_masked = int(mask.sum())
        if n_masked:
            image = np.where(mask, 0.0, image)
            rms = np.where(mask, 1e30, rms)
    m = measure_jaxfit(image, rms, imaging, calib, tables)
    return SceneSize(m.r_half_arcsec, m.ok, n_masked)


CONFIGURATIONS = ("isolated", "none", "sep")


def background_pedestal(imaging: Imaging, counts: NeighbourCounts) -> float:
    """The neighbours' light in the sky estimate (ADU per visit per arcsec^2): the mean
    light of those fainter than the coadd's 5 sigma point-source depth, which a survey's
    background fit, made with the detected sources masked, absorbs."""
    from jaxdipole.sizes.imaging.photometry import limiting_magnitude

    m_det = limiting_magnitude(imaging.config, n_sigma=5.0, photometry="psf")
    return counts.mean_surface_brightness_adu_arcsec2(imaging.config, m_from=m_det)


def scene_log_sizes(
    r_half_arcsec: float,
    mag: float,
    neighbours: Neighbours,
    imaging: Imaging,
    calib: HsmCalibration,
    tables: dict,
    pedestal_adu_arcsec2: float,
    kappa_step: float,
) -> np.ndarray:
    """ln R_meas [3 configurations (CONFIGURATIONS), 3 kappas (0, +k, -k)]: the galaxy
    alone, in its scene measured as is, and in its scene with the detected neighbours
    masked (sep); NaN where a fit failed."""
    out = np.full((3, 3), np.nan)
    for j, kappa in enumerate((0.0, kappa_step, -kappa_step)):
        iso = render_scene(r_half_arcsec, mag, None, imaging, kappa)
        scene = render_scene(r_half_arcsec, mag, neighbours, imaging, kappa, pedestal_adu_arcsec2)
        for i, (img, deblender) in enumerate(((iso, "none"), (scene, "none"), (scene, "sep"))):
            ped = 0.0 if i == 0 else pedestal_adu_arcsec2
            m = measure_scene(img, scene_rms(img, imaging, ped), imaging, calib, tables, deblender)
            if m.ok:
                out[i, j] = math.log(m.r_half_arcsec)
    return out


def summarise(log_sizes: np.ndarray, kappa_step: float, threshold: float = 0.01) -> dict:
    """Per configuration over galaxies [n, 3, 3], each over the galaxies whose isolated
    fits succeeded: the fits that failed (a survey loses or flags those galaxies), the
    fraction moved by more than ``threshold`` in ln R against the isolated fit or failed,
    the mean and rms of the shift and the mean kappa response d ln R_meas / d kappa with
    its error, over the galaxies whose fits in that configuration all succeeded."""
    ls = np.asarray(log_sizes, dtype=float)
    ls = ls[np.all(np.isfinite(ls[:, 0, :]), axis=1)]
    out = {"n": int(len(ls)), "threshold_ln_r": threshold}
    for i, name in enumerate(CONFIGURATIONS):
        ok = np.all(np.isfinite(ls[:, i, :]), axis=1)
        shift = ls[ok, i, 0] - ls[ok, 0, 0]
        r = (ls[ok, i, 1] - ls[ok, i, 2]) / (2.0 * kappa_step)
        moved = np.abs(shift) > threshold
        out[name] = {
            "n_failed": int((~ok).sum()),
            "fraction_moved_or_failed": float((moved.sum() + (~ok).sum()) / max(len(ls), 1)),
            "mean_shift_ln_r": float(np.mean(shift)),
            "rms_shift_ln_r": float(np.sqrt(np.mean(shift**2))),
            "response": float(np.mean(r)),
            "response_error": float(np.std(r, ddof=1) / math.sqrt(len(r)))
            if len(r) > 1
            else math.nan,
        }
    return out
