"""A survey's own files as the package's catalogues: DESI LSS clustering catalogues and
randoms (:mod:`.desi`), Legacy Surveys Tractor and sweep photometry (:mod:`.legacy`), LSST
Object tables (:mod:`.lsst`), and the
conversions that write them out with a record of how (:mod:`.convert`; docs/formats.md)."""

from jaxdipole._lazy import lazy_face

# public name -> its module (relative to this package); each imported on first use
_MODULES = {
    ".convert": (
        "CONVERSIONS",
        "convert_desi_legacy",
        "convert_desi_lss",
        "convert_desi_lsst",
        "join_on_targetid",
        "write_table",
    ),
    ".desi": ("WEIGHTINGS", "decode_targetid", "encode_targetid", "read_lss"),
    ".legacy": ("RADII", "LegacyCuts", "ab_magnitude", "half_light_radius", "read_photometry"),
    ".lsst": ("match_on_sky", "moments_radius", "nanojansky_magnitude", "read_objects"),
}
__all__, __getattr__, __dir__ = lazy_face(__name__, _MODULES)
