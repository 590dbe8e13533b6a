"""Imaging: the descriptions of a survey's images (pixel scale, PSF, sky, depth; the TOML
files of data/imaging), their point-source photometry, and GalSim stamps of galaxies
observed through them."""

from jaxdipole._lazy import lazy_face

# public name -> its module (relative to this package); each imported on first use
_MODULES = {
    ".descriptions": (
        "DEFAULT_IMAGING",
        "IMAGING",
        "check_published_depth",
        "load_imaging",
    ),
    ".photometry": ("limiting_magnitude",),
    ".stamps": (
        "Imaging",
        "ImagingDescription",
        "check_stamps_hold_psf",
        "coadd_rms",
        "galaxy_flux_adu",
        "galaxy_profile",
        "make_imaging",
        "noiseless_stamp",
        "require_galsim",
        "simulate_stamp",
        "stamp_size_px",
    ),
}
__all__, __getattr__, __dir__ = lazy_face(__name__, _MODULES)
