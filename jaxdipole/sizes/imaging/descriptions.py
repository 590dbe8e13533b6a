"""Imaging-survey descriptions: TOML files (built in: data/imaging/NAME.toml) read into an
:class:`~jaxdipole.sizes.imaging.stamps.ImagingDescription` and the published depth it must
reproduce, with every number's source.

A file holds the band's pixel scale, zero point (AB mag for 1 e-/s), sky brightness
(``sky_mag_arcsec2``, or ``sky_adu_per_arcsec2`` per visit where the source gives that),
exposure time per visit, reads per visit, visits in the coadd, gain, read noise, footprint
area, a ``[psf]`` table (model, fwhm_arcsec, optics), a ``[depth]`` table (the published
point-source depth: mag, n_sigma, photometry psf or aperture, aperture_diameter_arcsec,
n_visits it refers to) and a ``[sources]`` table that names where each of those numbers
was read (keys as written, ``psf.fwhm_arcsec`` for table entries). A number without a
source, an unknown key or a value outside its range is a ConfigError naming the file and
the field.
"""

from __future__ import annotations

import dataclasses
import functools

from jaxdipole.errors import ConfigError
from jaxdipole.ranges import check_number, check_strings, is_integer
from jaxdipole.sizes.imaging.photometry import PHOTOMETRY
from jaxdipole.sizes.imaging.stamps import (
    OPTICS,
    PSF_MODELS,
    ImagingDescription,
    check_psf_sampling,
)

IMAGING = (
    "lsst-y1",
    "lsst-y1-paper",
    "lsst-y10",
    "des-y6",
    "decals-dr10",
    "bass-mzls",
    "hsc-wide",
)
# Euclid VIS is not built in: with the numbers this project could source, its computed
# depth misses the published one by +0.52 mag (docs/pairings.md)
DEFAULT_IMAGING = IMAGING[0]

_NUMBERS = (
    "pixel_scale_arcsec",
    "zero_point_mag",
    "t_exp_s",
    "n_visits",
    "gain_e_per_adu",
    "read_noise_e",
    "footprint_area_deg2",
)
_TOP = {"name", "description", "band", "exposures_per_visit", "sky_mag_arcsec2"}
_TOP |= {"sky_adu_per_arcsec2", "psf", "depth", "sources"} | set(_NUMBERS)
_PSF = {"model", "fwhm_arcsec", "optics"}
_DEPTH = {"mag", "n_sigma", "photometry", "n_visits", "aperture_diameter_arcsec"}
_DEPTH |= {"galaxy_r_half_arcsec"}


@dataclasses.dataclass(frozen=True)
class PublishedDepth:
    """A depth the description's source publishes: a point source at S/N = n_sigma has
    magnitude ``mag`` with PSF or aperture photometry in a coadd of ``n_visits``."""

    mag: float
    n_sigma: float
    photometry: str
    n_visits: float
    aperture_diameter_arcsec: float | None = None
    galaxy_r_half_arcsec: float | None = None


@dataclasses.dataclass(frozen=True)
class ImagingFile:
    """A description as read: the set-up, its published depth, and every field's source."""

    imaging: ImagingDescription
    depth: PublishedDepth
    description: str
    sources: dict
    origin: str


def _sky_adu(config: dict, numbers: dict, where: str) -> float:
    has_mag, has_adu = "sky_mag_arcsec2" in config, "sky_adu_per_arcsec2" in config
    if has_mag == has_adu:
        raise ConfigError(
            f"{where}: give exactly one of 'sky_mag_arcsec2' or 'sky_adu_per_arcsec2'"
        )
    if has_adu:
        return check_number("sky_adu_per_arcsec2", config["sky_adu_per_arcsec2"], where)
    mu = check_number("sky_mag_arcsec2", config["sky_mag_arcsec2"], where)
    # e- per arcsec^2 in one visit, over the gain (``numbers``: the file's checked numbers)
    zp, t, gain = (numbers[k] for k in ("zero_point_mag", "t_exp_s", "gain_e_per_adu"))
    return 10.0 ** (-0.4 * (mu - zp)) * t / gain


def _table(config: dict, key: str, allowed: set, where: str) -> dict:
    table = config.get(key)
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: missing the [{key}] table")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ConfigError(
            f"{where}: unknown key '{key}.{unknown[0]}' (known: {', '.join(sorted(allowed))})"
        )
    return table


def _choice(value, choices, field: str, where: str) -> str:
    if value not in choices:
        raise ConfigError(
            f"{where}: field '{field}' = {value!r}: must be one of {', '.join(choices)}"
        )
    return value


def imaging_from_dict(config: dict, origin: str) -> ImagingFile:
    """Validate a parsed description (module docstring); errors name ``origin``."""
    where = f"imaging {origin}"
    if not isinstance(config, dict):
        raise ConfigError(f"{where}: expected a table of imaging fields")
    unknown = sorted(set(config) - _TOP)
    if unknown:
        raise ConfigError(f"{where}: unknown key {unknown[0]!r} (known: {', '.join(sorted(_TOP))})")
    for key in ("name", "band", *_NUMBERS):
        if key not in config:
            raise ConfigError(f"{where}: missing required key {key!r}")
    check_strings(config, ("name", "band", "description"), where)
    numbers = {k: check_number(k, config[k], where) for k in _NUMBERS}
    sky_adu = _sky_adu(config, numbers, where)
    psf = _table(config, "psf", _PSF, where)
    depth = _table(config, "depth", _DEPTH, where)
    for key in ("model", "fwhm_arcsec"):
        if key not in psf:
            raise ConfigError(f"{where}: missing required key 'psf.{key}'")
    for key in ("mag", "n_sigma", "photometry", "n_visits"):
        if key not in depth:
            raise ConfigError(f"{where}: missing required key 'depth.{key}'")
    photometry = _choice(depth["photometry"], PHOTOMETRY, "depth.photometry", where)
    aperture = depth.get("aperture_diameter_arcsec")
    if (photometry == "aperture") != (aperture is not None):
        raise ConfigError(
            f"{where}: 'depth.aperture_diameter_arcsec' is needed with, and only with, "
            "depth.photometry = 'aperture'"
        )
    r_half = depth.get("galaxy_r_half_arcsec")
    if (photometry == "galaxy") != (r_half is not None):
        raise ConfigError(
            f"{where}: 'depth.galaxy_r_half_arcsec' is needed with, and only with, "
            "depth.photometry = 'galaxy'"
        )
    published = PublishedDepth(
        mag=check_number("depth.mag", depth["mag"], where),
        n_sigma=check_number("depth.n_sigma", depth["n_sigma"], where),
        photometry=photometry,
        n_visits=check_number("depth.n_visits", depth["n_visits"], where),
        aperture_diameter_arcsec=None
        if aperture is None
        else check_number("depth.aperture_diameter_arcsec", aperture, where),
        galaxy_r_half_arcsec=None
        if r_half is None
        else check_number("depth.galaxy_r_half_arcsec", r_half, where),
    )
    n_exp = config.get("exposures_per_visit", 1)
    if not is_integer(n_exp) or not 1 <= n_exp <= 100:
        raise ConfigError(
            f"{where}: field 'exposures_per_visit' = {n_exp!r}: must be an integer in [1, 100]"
        )

    sources = config.get("sources")
    if not isinstance(sources, dict):
        raise ConfigError(f"{where}: missing the [sources] table (where each number was read)")
    needed = [k for k in config if k not in ("name", "description", "psf", "depth", "sources")]
    needed += [f"psf.{k}" for k in psf] + [f"depth.{k}" for k in depth]
    for key in needed:
        text = sources.get(key)
        if not (isinstance(text, str) and text.strip()):
            raise ConfigError(f"{where}: field '{key}' has no source (add it to [sources])")
    extra = sorted(set(sources) - set(needed))
    if extra:
        raise ConfigError(
            f"{where}: [sources] names {extra[0]!r}, which is not a field of the file"
        )

    fwhm = check_number("psf.fwhm_arcsec", psf["fwhm_arcsec"], where)
    check_psf_sampling(fwhm, numbers["pixel_scale_arcsec"], where, "psf.fwhm_arcsec")
    imaging = ImagingDescription(
        name=str(config["name"]),
        band=str(config["band"]),
        pixel_scale_arcsec=numbers["pixel_scale_arcsec"],
        zero_point_mag=numbers["zero_point_mag"],
        t_exp_s=numbers["t_exp_s"],
        gain_e_per_adu=numbers["gain_e_per_adu"],
        sky_adu_per_arcsec2=sky_adu,
        read_noise_e=numbers["read_noise_e"],
        exposures_per_visit=n_exp,
        n_visits=numbers["n_visits"],
        seeing_fwhm_arcsec=fwhm,
        psf_model=_choice(psf["model"], PSF_MODELS, "psf.model", where),
        optics=_choice(psf.get("optics", "none"), OPTICS, "psf.optics", where),
        footprint_area_deg2=numbers["footprint_area_deg2"],
    )
    return ImagingFile(
        imaging=imaging,
        depth=published,
        description=str(config.get("description", "")),
        sources=dict(sources),
        origin=origin,
    )


# How far a description's own numbers may put its depth from the depth its source
# publishes. Published depths differ from one another by convention (aperture, sky
# estimate, coadd weighting) at the 0.2-0.3 mag level, and the built-ins reproduce theirs
# within 0.25 mag (tests/test_pairings.py); 0.5 mag, a factor 1.6 in flux noise, means the
# numbers and the published depth describe different images (Euclid VIS, not built in for
# this reason, misses by 0.52).
DEPTH_CONSISTENCY_MAG = 0.5


@functools.lru_cache(maxsize=32)
def _limiting_magnitude(*args) -> float:
    # a pure function of a frozen description (GalSim draws its PSF, ~0.4 s): a process
    # that checks one description many times (a notebook, a test suite) draws it once
    from jaxdipole.sizes.imaging.photometry import limiting_magnitude

    return limiting_magnitude(*args)


def check_published_depth(f: ImagingFile) -> float:
    """The depth the description's numbers give (sizes/photometry.limiting_magnitude, with
    the published depth's own S/N, visits and photometry), refused when it is more than
    DEPTH_CONSISTENCY_MAG from the published one; needs GalSim (the PSF's pixels)."""
    d = f.depth
    m = _limiting_magnitude(
        f.imaging,
        d.n_sigma,
        d.n_visits,
        d.photometry,
        d.aperture_diameter_arcsec,
        d.galaxy_r_half_arcsec,
    )
    if not abs(m - d.mag) <= DEPTH_CONSISTENCY_MAG:
        raise ConfigError(
            f"imaging {f.origin}: field 'depth.mag' = {d.mag!r}: the description's own numbers give "
            f"{m:.2f} ({d.n_sigma:g} sigma, {d.photometry} photometry, {d.n_visits:g} visits), "
            f"{m - d.mag:+.2f} mag away (at most {DEPTH_CONSISTENCY_MAG} allowed): check the "
            "zero point, sky, exposure and PSF against the source"
        )
    return m


def load_imaging(name_or_path: str) -> ImagingFile:
    """A built-in description by name (IMAGING) or a TOML file by path (docs/sizes.md).

    Parameters
    ----------
    name_or_path : str
        A name of ``IMAGING`` or an imaging-description TOML file.

    Returns
    -------
    ImagingFile
        The set-up (``imaging``, an :class:`ImagingDescription`), its published depth,
        description, every field's source and the file it came from.
    """
    from jaxdipole.survey import read_builtin_or_file

    config, origin = read_builtin_or_file(
        name_or_path,
        IMAGING,
        "imaging",
        f"'imaging' = {name_or_path!r}: not a built-in description "
        f"({', '.join(IMAGING)}) nor a TOML file",
        fields=("imaging",),
    )
    return imaging_from_dict(config, origin)
