"""Galaxy size measurement: a fast calibrated-moments measurer, and galight.

Fast measurer ('hsm'): GalSim's adaptive moments (``hsm.FindAdaptiveMom``) give the
Gaussian-weighted size sigma of the PSF-convolved galaxy. Subtracting the PSF in
quadrature is biased for a Sersic profile (+31% for n = 1.5, dependencies notes), so
instead sigma is mapped to a half-light radius through a table built from noiseless
renders of the same Sersic profile with the same PSF, pixels and stamp rule
(:func:`hsm_calibration`): R_meas = interp(sigma_meas). The table is monotonic in R;
sizes outside it are reported as failures, not extrapolated.

galight ('galight'): a single-Sersic fit with n fixed, fitting_level 'shallow' (PSO), as
the paper, by default with every pixel supersampled and PSO's result refined by a simplex
(:func:`measure_galight`, mode 'polished'; 'paper' is galight's own numerics); run
outside JAX, 5-10 s a galaxy. Its failures on faint sources (detection
finds nothing: TypeError or ValueError from photutils) are caught and reported.

Round Sersic fit in JAX ('jaxfit', sersicfit.py): maximum likelihood on the stamp's
pixels with the stamps' own Sersic, PSF and pixel model, started from the HSM size; as
efficient as a galight fit and ~300x faster (benchmarks/bench_sizes.py).

All return a :class:`Measurement` with ``ok`` False and a ``reason`` when they fail; a
failed galaxy is counted, never dropped silently.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math

import numpy as np

from jaxdipole.errors import ConfigError, MissingDependencyError
from jaxdipole.sizes.imaging.stamps import Imaging, noiseless_stamp, require_galsim

MEASURERS = ("hsm", "jaxfit", "galight")
GALIGHT_MODES = ("polished", "paper")


@dataclasses.dataclass(frozen=True)
class Measurement:
    r_half_arcsec: float
    ok: bool
    reason: str = ""


@dataclasses.dataclass(frozen=True)
class HsmCalibration:
    """sigma_hsm (arcsec) of noiseless renders against their true R (arcsec), increasing."""

    r_half_arcsec: np.ndarray
    sigma_arcsec: np.ndarray


def _hsm_sigma_arcsec(image: np.ndarray, pixel_scale: float) -> float:
    galsim = require_galsim()

    res = galsim.hsm.FindAdaptiveMom(
        galsim.Image(np.ascontiguousarray(image), scale=pixel_scale), strict=False
    )
    if res.moments_status != 0 or not res.moments_sigma > 0:
        raise RuntimeError(res.error_message or f"moments status {res.moments_status}")
    if not res.moments_amp > 0:  # HSM converges on negative images too; that is no galaxy
        raise RuntimeError(f"moments amplitude {res.moments_amp:.3g} is not positive")
    return float(res.moments_sigma) * pixel_scale


def hsm_calibration(
    imaging: Imaging, r_min_arcsec=0.02, r_max_arcsec=20.0, n_nodes=140, mag=18.0
) -> HsmCalibration:
    """The sigma(R) table from noiseless renders on a log grid of R (module docstring).

    Up to 20 arcsec: the mock's largest galaxies reach ~10 arcsec (an 8 arcsec table
    failed 10 of 10,000). Beyond 3.2 arcsec the stamp is capped at 401 px and truncates
    the profile; the table is built with the same stamps, so the mapping stays consistent.
    """
    r = np.geomspace(r_min_arcsec, r_max_arcsec, n_nodes)
    sig = np.array(
        [
            _hsm_sigma_arcsec(noiseless_stamp(x, mag, imaging), imaging.config.pixel_scale_arcsec)
            for x in r
        ]
    )
    if not np.all(np.diff(sig) > 0):
        raise RuntimeError(
            "HSM calibration: sigma(R) is not increasing; check the PSF and stamp settings"
        )
    return HsmCalibration(r_half_arcsec=r, sigma_arcsec=sig)


def measure_hsm(image: np.ndarray, imaging: Imaging, calib: HsmCalibration) -> Measurement:
    """Half-light radius from calibrated adaptive moments."""
    try:
        sig = _hsm_sigma_arcsec(image, imaging.config.pixel_scale_arcsec)
    except (RuntimeError, ValueError) as exc:
        return Measurement(math.nan, False, f"hsm: {exc}"[:200])
    if not calib.sigma_arcsec[0] <= sig <= calib.sigma_arcsec[-1]:
        return Measurement(
            math.nan, False, f"hsm: sigma {sig:.4g} arcsec outside the calibration table"
        )
    r = np.exp(np.interp(np.log(sig), np.log(calib.sigma_arcsec), np.log(calib.r_half_arcsec)))
    return Measurement(float(r), True)


def measure_jaxfit(
    image: np.ndarray, rms: np.ndarray, imaging: Imaging, calib: HsmCalibration, tables: dict
) -> Measurement:
    """Round Sersic fit (sersicfit.py) started from calibrated HSM; where HSM finds no
    galaxy (no positive flux, moments that fail) the fit fails too, as galight's does when
    its detection finds nothing. ``tables`` maps (fitted side, padded grid) to its
    :class:`sersicfit.FitTables`; missing ones are built and added (one per pair, shared
    by every galaxy that needs it)."""
    from jaxdipole.sizes.measurers.sersicfit import fit_pad_px, fit_side_px, fit_stamp, fit_tables

    start = measure_hsm(image, imaging, calib)
    if not start.ok:
        return Measurement(math.nan, False, f"jaxfit: no starting size ({start.reason})"[:200])
    r0 = start.r_half_arcsec
    p = imaging.config.pixel_scale_arcsec
    side = fit_side_px(image.shape[0])
    key = (side, fit_pad_px(side, r0, p, imaging.config.sersic_n))
    if key not in tables:
        tables[key] = fit_tables(side, imaging, pad_px=key[1])
    r, chi2, iters, converged = fit_stamp(image, rms, r0, tables[key], p)
    if not (converged and math.isfinite(r) and r > 0 and math.isfinite(chi2)):
        return Measurement(
            math.nan,
            False,
            f"jaxfit: not converged after {iters} iterations (R {r:.4g}, chi2 {chi2:.4g})",
        )
    return Measurement(r, True)


def _import_galight():
    np.int0 = np.intp  # galight uses the alias removed in NumPy 2 (dependencies notes)
    from galight.data_process import DataProcess
    from galight.fitting_process import FittingProcess
    from galight.fitting_specify import FittingSpecify

    return DataProcess, FittingSpecify, FittingProcess


def measure_galight(
    image: np.ndarray,
    rms: np.ndarray,
    imaging: Imaging,
    cutout_frac: float = 0.5,
    mode: str = "polished",
    level: str = "shallow",
    supersampling: int = 2,
) -> Measurement:
    """galight single-Sersic fit, n fixed, 'shallow' PSO (the paper's set-up; ``level``
    'deep' runs 100 particles x 150 iterations instead of 50 x 50, 6x the cost;
    ``supersampling`` is galight's model supersampling factor, its default 2).

    ``mode`` 'paper' is galight as it comes: its 'adaptive' numerics supersample only the
    central fifth of the cutout (outside it the model is sampled at pixel centres, not
    pixel-integrated), and PSO's best particle is the answer. On 12 noiseless mock stamps
    that leaves R +0.04% high on average, 0.058% rms. ``mode`` 'polished' (default)
    supersamples every pixel and refines PSO's best with lenstronomy's Nelder-Mead
    ('SIMPLEX'): 0.025% rms (docs/sizes.md, benchmarks/galight_noiseless.py).

    galight fits a centred square of ``cutout_frac`` times the stamp side (at least 31 px).
    The default 0.5 spans +-6 R of a 25 R stamp; the inscribed circle holds 99.4% of an
    n = 1.5 profile's flux, and a model fit to the pixels it sees is not biased by the wings
    it does not. PSO's cost grows with the pixels fitted: the half-side cutout is 2-4x
    faster than the whole stamp (benchmarks/bench_galight_cutout.py); docs/sizes.md
    compares the two galaxy by galaxy.
    """
    if mode not in GALIGHT_MODES:
        raise ConfigError(f"galight mode {mode!r}: must be one of {', '.join(GALIGHT_MODES)}")
    try:
        DataProcess, FittingSpecify, FittingProcess = _import_galight()
    except ImportError as exc:
        raise MissingDependencyError(
            f"galight is not installed ({exc}); pip install 'jaxdipole[galight]' (or -e '.[galight]')"
        ) from None
    cfg = imaging.config
    n = image.shape[0]
    half = min(n // 2, max(15, int(round(cutout_frac * n / 2))))
    c = n // 2
    image, rms = (
        image[c - half : c + half + 1, c - half : c + half + 1],
        rms[c - half : c + half + 1, c - half : c + half + 1],
    )
    n = image.shape[0]
    try:
        # galight and photutils print progress for every fit: keep it off the terminal
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            dp = DataProcess(
                fov_image=image,
                target_pos=[n // 2, n // 2],
                pos_type="pixel",
                header=None,
                rm_bkglight=False,
                if_plot=False,
                zp=cfg.zero_point_mag,
                fov_noise_map=rms,
            )
            dp.deltaPix = cfg.pixel_scale_arcsec  # read from a FITS header otherwise
            dp.generate_target_materials(
                radius=n // 2, create_mask=False, if_select_obj=False, if_plot=False
            )
            dp.PSF_list = [imaging.psf_image]
            # sersic_major_axis=False: R is the circularised half-light radius, GalSim's convention
            fs = FittingSpecify(dp, sersic_major_axis=False)
            fs.prepare_fitting_seq(
                point_source_num=0,
                fix_n_list=[[0, cfg.sersic_n]],
                supersampling_factor=supersampling,
            )
            if mode == "polished":
                # the fitting sequence is built from this dict at run time
                fs.kwargs_numerics.pop("supersampled_indexes", None)
                fs.kwargs_numerics["compute_mode"] = "regular"
            fp = FittingProcess(fs, savename=None, fitting_level=level)
            if mode == "polished":
                fp.run(
                    algorithm_list=["PSO", "SIMPLEX"],
                    setting_list=[None, {"n_iterations": 2000}],
                    fitting_level=level,
                )
            else:
                fp.run(algorithm_list=["PSO"], fitting_level=level)
        r = float(fp.final_result_galaxy[0]["R_sersic"])
    except (TypeError, ValueError, IndexError, KeyError, AttributeError) as exc:
        return Measurement(math.nan, False, f"galight: {type(exc).__name__}: {exc}"[:200])
    if not (math.isfinite(r) and r > 0):
        return Measurement(math.nan, False, f"galight: R_sersic = {r!r}")
    return Measurement(r, True)
