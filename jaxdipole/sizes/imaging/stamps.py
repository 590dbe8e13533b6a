"""Galaxy stamps with GalSim for one imaging description (runs outside JAX).

The description (:class:`ImagingDescription`; built-in ones in data/imaging/*.toml, read by
sizes/imaging/descriptions.py) fixes the band, pixels, PSF, zero point, sky, exposures and read
noise; the defaults below are the paper's Section 3.3 LSST Y1 set-up (``lsst-y1-paper``),
which is what the numbers in this docstring describe.

Each galaxy is a round Sersic profile (n = 1.5; n = 4 as an option) of half-light radius
R (arcsec) and r-band magnitude m, with flux in ADU from the paper's Eq. (galaxy_flux),

    F_gal = (t_exp / gain) 10^(-0.4 (m - Z)),   Z = 28.36, t_exp = 30 s, gain = 1.6 e-/ADU,

convolved with the PSF (Kolmogorov, FWHM 0.7 arcsec, times the GalSim LSST optical PSF:
lam/D = 0.017 arcsec, obscuration 0.4, 4 struts 0.03 thick at 10 degrees, aberrations
in waves defocus 0.06, astig1 0.02, astig2 -0.03, coma1 0.02, coma2 -0.04) and drawn on
0.2 arcsec pixels.

Noise: one 30 s visit has sky 18000 ADU/arcsec^2, Poisson noise on galaxy + sky and read
noise 3.4 e- rms (GalSim's CCDNoise: variance (S + B)/g + (RN/g)^2 in ADU^2; a visit of
several exposures has RN^2 times their number). The Y1 coadd
of 82.5 visits is emulated, as the paper does, by scaling that single-visit noise by
1/sqrt(82.5): every term, read noise included, averages down like independent visits.
The returned image is sky-subtracted; the rms map is sqrt([(S + B)/g + (RN/g)^2]/82.5)
from the noiseless galaxy S.

Stamp side: 25 R / pixel scale pixels (the paper), made odd so the galaxy sits on a pixel
centre, and clamped to [``min_stamp_px``, ``max_stamp_px``] = [41, 401]: below 41 px
(R < 0.33 arcsec) the PSF's Kolmogorov and strut wings would spill (a 31 px stamp keeps
only 99.3% of a point source's flux, 41 px keeps 99.6%); above 401 px
(R > 3.2 arcsec) the stamp still spans 12 R or more, which holds > 99.5% of an n = 1.5
profile's flux, and the cost of larger stamps buys nothing.

The PSF object and its image are built once (:func:`make_imaging`) and shared by every
galaxy; each galaxy's noise comes from its own seed.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from jaxdipole.errors import ConfigError, MissingDependencyError
from jaxdipole.ranges import is_integer


def require_galsim():
    """GalSim, or an ImportError that says how to install it (it is an optional extra)."""
    try:
        import galsim
    except ImportError:
        raise MissingDependencyError(
            "the size-noise stage needs GalSim: pip install -e '.[sizes]'"
        ) from None
    return galsim


# HSM's moments of the smallest calibration galaxies collapse at 1.2 pixels per FWHM (LSST
# PSF on 0.6 arcsec pixels) and hold at 1.6; every built-in description has 3.4 or more
MIN_PSF_FWHM_PX = 1.5
PSF_MODELS = ("kolmogorov", "gaussian")


def check_psf_sampling(fwhm_arcsec: float, pixel_arcsec: float, where: str, field: str) -> None:
    """Refuse a PSF of fewer than MIN_PSF_FWHM_PX pixels per FWHM, naming ``field`` of
    ``where`` (the description's fields, or a file's keys)."""
    if fwhm_arcsec < MIN_PSF_FWHM_PX * pixel_arcsec:
        raise ConfigError(
            f"{where}: field {field!r} = {fwhm_arcsec!r} is {fwhm_arcsec / pixel_arcsec:.2g} "
            f"pixels of pixel_scale_arcsec = {pixel_arcsec!r}: the PSF must span at least "
            f"{MIN_PSF_FWHM_PX:g} pixels (an under-sampled PSF leaves the smallest galaxies' "
            "moments singular)"
        )  # the atmosphere (ground) or a space telescope's core


OPTICS = ("galsim-lsst", "none")  # the GalSim LSST optical PSF of the paper, or none


@dataclasses.dataclass(frozen=True)
class ImagingDescription:
    """One imaging survey's observing set-up in one band (a coadd of ``n_visits`` visits of
    ``t_exp_s`` seconds, each of ``exposures_per_visit`` reads). The defaults are the
    paper's LSST Y1 set-up (Section 3.3, GalSim's examples/lsst.yaml), the built-in
    description ``lsst-y1-paper``; the others are TOML files (sizes/imaging/descriptions.py).

    ``sersic_n`` and the stamp sizes are the simulated galaxies', not the survey's.

    Parameters
    ----------
    name : str
        The description's name, recorded.
    band : str
        The band of the size measurement.
    pixel_scale_arcsec : float
        Pixel scale in arcsec.
    zero_point_mag : float
        The AB magnitude that gives 1 e-/s.
    t_exp_s : float
        Exposure time per visit in s.
    gain_e_per_adu : float
        Electrons per ADU.
    sky_adu_per_arcsec2 : float
        Sky level per visit in ADU per arcsec^2.
    read_noise_e : float
        Read noise rms per exposure in e-.
    exposures_per_visit : int
        Reads per visit (each adds read noise).
    n_visits : float
        Visits in the coadd (may be fractional: a mean over the footprint).
    seeing_fwhm_arcsec : float
        FWHM in arcsec of the ``psf_model`` profile.
    psf_model : {"kolmogorov", "gaussian"}
        The atmospheric PSF profile.
    optics : {"galsim-lsst", "none"}
        The GalSim LSST optical PSF of the paper (the parameters below), or none.
    footprint_area_deg2 : float or None
        The imaging survey's footprint in deg^2, where the description gives it.
    lam_over_diam_arcsec : float
        lambda / D of the optics in arcsec (galsim.OpticalPSF).
    obscuration : float
        Linear central obscuration, a fraction of the aperture.
    nstruts : int
        Number of support struts.
    strut_thick : float
        Strut thickness, a fraction of the aperture diameter.
    strut_angle_deg : float
        Strut angle in degrees.
    defocus, astig1, astig2, coma1, coma2 : float
        Aberrations in waves (galsim.OpticalPSF).
    sersic_n : float
        Sersic index of the simulated (round) galaxies.
    stamp_factor : float
        A galaxy's stamp is stamp_factor x its half-light radius, in pixels (odd).
    min_stamp_px, max_stamp_px : int
        The stamps' size bounds in pixels.
    psf_stamp_px : int
        The PSF image's size in pixels.
    """

    name: str = "lsst-y1-paper"
    band: str = "r"
    pixel_scale_arcsec: float = 0.2
    zero_point_mag: float = 28.36
    t_exp_s: float = 30.0
    gain_e_per_adu: float = 1.6
    sky_adu_per_arcsec2: float = 18000.0
    read_noise_e: float = 3.4
    exposures_per_visit: int = 1
    n_visits: float = 82.5
    seeing_fwhm_arcsec: float = 0.7
    psf_model: str = "kolmogorov"
    optics: str = "galsim-lsst"
    footprint_area_deg2: float | None = None
    lam_over_diam_arcsec: float = 0.017
    obscuration: float = 0.4
    nstruts: int = 4
    strut_thick: float = 0.03
    strut_angle_deg: float = 10.0
    defocus: float = 0.06
    astig1: float = 0.02
    astig2: float = -0.03
    coma1: float = 0.02
    coma2: float = -0.04
    sersic_n: float = 1.5
    stamp_factor: float = 25.0
    min_stamp_px: int = 41
    max_stamp_px: int = 401
    psf_stamp_px: int = 41

    def __post_init__(self):
        for name in (
            "pixel_scale_arcsec",
            "t_exp_s",
            "gain_e_per_adu",
            "sky_adu_per_arcsec2",
            "n_visits",
            "seeing_fwhm_arcsec",
            "sersic_n",
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not (
                isinstance(v, (int, float)) and math.isfinite(v) and v > 0
            ):
                raise ConfigError(
                    f"imaging {self.name!r}: {name} = {v!r}: must be a finite number > 0"
                )
        for name in ("zero_point_mag", "read_noise_e"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ConfigError(f"imaging {self.name!r}: {name} = {v!r}: must be a finite number")
        if self.read_noise_e < 0:
            raise ConfigError(
                f"imaging {self.name!r}: read_noise_e = {self.read_noise_e!r}: must be >= 0"
            )
        if not (is_integer(self.exposures_per_visit) and self.exposures_per_visit >= 1):
            raise ConfigError(
                f"imaging {self.name!r}: exposures_per_visit = {self.exposures_per_visit!r}: "
                "must be an integer >= 1"
            )
        object.__setattr__(self, "exposures_per_visit", int(self.exposures_per_visit))
        if self.psf_model not in PSF_MODELS:
            raise ConfigError(
                f"imaging {self.name!r}: psf model = {self.psf_model!r}: must be one of "
                f"{', '.join(PSF_MODELS)}"
            )
        if self.optics not in OPTICS:
            raise ConfigError(
                f"imaging {self.name!r}: psf optics = {self.optics!r}: must be one of "
                f"{', '.join(OPTICS)}"
            )
        check_psf_sampling(
            self.seeing_fwhm_arcsec,
            self.pixel_scale_arcsec,
            f"imaging {self.name!r}",
            "seeing_fwhm_arcsec",
        )
        if not 0.3 <= self.sersic_n <= 6.2:
            raise ConfigError(
                f"imaging sersic_n = {self.sersic_n!r}: GalSim's Sersic needs 0.3 <= n <= 6.2"
            )

    @property
    def read_noise_per_visit_e(self) -> float:
        """rms read noise of one visit: its exposures' reads add in quadrature."""
        return self.read_noise_e * math.sqrt(self.exposures_per_visit)

    def replace(self, **changes) -> ImagingDescription:
        """A copy with some fields changed (checked again).

        Parameters
        ----------
        **changes
            Fields and their new values.

        Returns
        -------
        ImagingDescription
        """
        return dataclasses.replace(self, **changes)


@dataclasses.dataclass(frozen=True)
class Imaging:
    """The set-up with its PSF built: ``psf`` (GalSim object) and ``psf_image`` (array,
    drawn with method='no_pixel' and unit sum, what galight wants: a PSF image that
    already holds the pixel response would apply it twice)."""

    config: ImagingDescription
    psf: object
    psf_image: np.ndarray

    @property
    def sky_adu_per_pixel(self) -> float:
        return self.config.sky_adu_per_arcsec2 * self.config.pixel_scale_arcsec**2


def make_psf(cfg: ImagingDescription):
    """The GalSim PSF of a description: its profile, convolved with its optics."""
    galsim = require_galsim()

    if cfg.psf_model == "kolmogorov":
        profile = galsim.Kolmogorov(fwhm=cfg.seeing_fwhm_arcsec)
    else:
        profile = galsim.Gaussian(fwhm=cfg.seeing_fwhm_arcsec)
    if cfg.optics == "none":
        return profile
    optics = galsim.OpticalPSF(
        lam_over_diam=cfg.lam_over_diam_arcsec,
        obscuration=cfg.obscuration,
        nstruts=cfg.nstruts,
        strut_thick=cfg.strut_thick,
        strut_angle=cfg.strut_angle_deg * galsim.degrees,
        defocus=cfg.defocus,
        astig1=cfg.astig1,
        astig2=cfg.astig2,
        coma1=cfg.coma1,
        coma2=cfg.coma2,
    )
    return galsim.Convolve(profile, optics)


def make_imaging(config: ImagingDescription | None = None) -> Imaging:
    """The set-up with its PSF built (default: the paper's, ``lsst-y1-paper``)."""
    cfg = ImagingDescription() if config is None else config
    psf = make_psf(cfg)
    img = psf.drawImage(
        nx=cfg.psf_stamp_px,
        ny=cfg.psf_stamp_px,
        scale=cfg.pixel_scale_arcsec,
        method="no_pixel",
        dtype=np.float64,
    ).array
    return Imaging(config=cfg, psf=psf, psf_image=img / img.sum())


def galaxy_flux_adu(mag, config: ImagingDescription):
    """Paper Eq. (galaxy_flux): (t_exp / gain) 10^(-0.4 (m - Z)), ADU per visit."""
    return (
        config.t_exp_s
        / config.gain_e_per_adu
        * 10.0 ** (-0.4 * (np.asarray(mag, dtype=float) - config.zero_point_mag))
    )


# The smallest stamp must hold this much of a point source's flux through the PSF: the
# built-ins' 41 px hold 99.26% (decals-dr10) to 99.63% (bass-mzls); a stamp that cuts
# more of the PSF away leaves the smallest galaxies' moments to the stamp's edge (HSM
# fails on the noiseless renders of its calibration table: pixels of 0.01 arcsec under a
# 5 arcsec PSF give stamps of 0.41 arcsec).
MIN_STAMP_PSF_FLUX = 0.99


@functools.lru_cache(maxsize=32)
def _smallest_stamp_psf_fraction(config: ImagingDescription) -> float:
    # a pure function of a frozen description (a GalSim PSF drawn, ~0.3 s): checked once
    # per description in a process that runs the stage many times
    psf = make_psf(config)
    n = config.min_stamp_px
    img = psf.drawImage(nx=n, ny=n, scale=config.pixel_scale_arcsec, dtype=np.float64)
    return float(img.array.sum() / psf.flux)


def check_stamps_hold_psf(config: ImagingDescription, where: str) -> float:
    """The fraction of a point source's flux in the smallest stamp (``min_stamp_px`` of
    ``pixel_scale_arcsec``), refused below MIN_STAMP_PSF_FLUX, naming the fields."""
    n = config.min_stamp_px
    frac = _smallest_stamp_psf_fraction(config)
    if not frac >= MIN_STAMP_PSF_FLUX:
        raise ConfigError(
            f"{where}: the smallest stamp ({n} px of pixel_scale_arcsec = "
            f"{config.pixel_scale_arcsec!r}, {n * config.pixel_scale_arcsec:.3g} arcsec) holds "
            f"{frac:.1%} of a point source's flux through the PSF (fwhm "
            f"{config.seeing_fwhm_arcsec!r} arcsec; at least {MIN_STAMP_PSF_FLUX:.0%} needed): "
            "use coarser pixels for this PSF"
        )
    return frac


def stamp_size_px(r_half_arcsec: float, config: ImagingDescription) -> int:
    """25 R / pixel scale, odd, within [min_stamp_px, max_stamp_px] (module docstring)."""
    n = int(math.ceil(config.stamp_factor * r_half_arcsec / config.pixel_scale_arcsec))
    n += 1 - n % 2
    return int(min(max(n, config.min_stamp_px), config.max_stamp_px))


def galaxy_profile(r_half_arcsec: float, mag: float, config: ImagingDescription, kappa=0.0):
    """The stage's round Sersic (``config.sersic_n``) of half-light radius R (arcsec) and
    r magnitude m, flux in ADU per visit, seen through a uniform convergence ``kappa``
    (R x (1 + kappa), flux x (1 + 2 kappa)); not yet convolved with the PSF."""
    galsim = require_galsim()

    return galsim.Sersic(
        n=config.sersic_n,
        half_light_radius=r_half_arcsec * (1.0 + kappa),
        flux=float(galaxy_flux_adu(mag, config)) * (1.0 + 2.0 * kappa),
    )


def noiseless_stamp(
    r_half_arcsec: float, mag: float, imaging: Imaging, n_px: int | None = None, psf=None
) -> np.ndarray:
    """The PSF-convolved, pixel-integrated galaxy in ADU per visit (no sky, no noise);
    ``psf``: a GalSim PSF to draw with instead of the description's (a PSF-model error)."""
    galsim = require_galsim()

    cfg = imaging.config
    if not (math.isfinite(r_half_arcsec) and r_half_arcsec > 0):
        raise ConfigError(f"galaxy half-light radius {r_half_arcsec!r} arcsec: must be > 0")
    n = stamp_size_px(r_half_arcsec, cfg) if n_px is None else n_px
    return (
        galsim.Convolve(
            galaxy_profile(r_half_arcsec, mag, cfg), imaging.psf if psf is None else psf
        )
        .drawImage(nx=n, ny=n, scale=cfg.pixel_scale_arcsec, dtype=np.float64)
        .array
    )


@dataclasses.dataclass(frozen=True)
class Stamp:
    """One simulated galaxy: image (sky-subtracted, ADU), its noise rms map, the noiseless
    model, and the inputs."""

    image: np.ndarray
    rms: np.ndarray
    model: np.ndarray
    r_half_arcsec: float
    mag: float
    seed: int


def coadd_rms(model: np.ndarray, imaging: Imaging, extra_sky_adu_per_pixel: float = 0.0):
    """The coadd's noise rms per pixel (ADU) of a noiseless image ``model`` (module
    docstring): sqrt([(S + B)/g + (RN/g)^2] / n_visits), B the sky plus any extra light the
    background holds."""
    cfg = imaging.config
    sky = imaging.sky_adu_per_pixel + extra_sky_adu_per_pixel
    var = (
        np.clip(model + sky, 0.0, None) / cfg.gain_e_per_adu
        + (cfg.read_noise_per_visit_e / cfg.gain_e_per_adu) ** 2
    ) / cfg.n_visits
    return np.sqrt(var)


def simulate_stamp(r_half_arcsec: float, mag: float, seed: int, imaging: Imaging) -> Stamp:
    """A noisy Y1-coadd stamp of one galaxy; the noise depends only on ``seed``."""
    galsim = require_galsim()

    cfg = imaging.config
    model = noiseless_stamp(r_half_arcsec, mag, imaging)
    sky = imaging.sky_adu_per_pixel
    visit = galsim.Image(model + sky, scale=cfg.pixel_scale_arcsec)
    visit.addNoise(
        galsim.CCDNoise(
            galsim.BaseDeviate(int(seed)),
            gain=cfg.gain_e_per_adu,
            read_noise=cfg.read_noise_per_visit_e,
        )
    )
    noise = (visit.array - model - sky) / math.sqrt(cfg.n_visits)
    return Stamp(
        image=model + noise,
        rms=coadd_rms(model, imaging),
        model=model,
        r_half_arcsec=float(r_half_arcsec),
        mag=float(mag),
        seed=int(seed),
    )
