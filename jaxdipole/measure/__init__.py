"""The measurement: the dipole estimator on sky catalogues with randoms (``jaxdipole measure``)."""

from jaxdipole._lazy import lazy_face

# public name -> its module (relative to this package); each imported on first use
_MODULES = {
    ".estimator": (
        "MeasureConfig",
        "measure_dipole",
    ),
    ".expectation": (
        "b0_bias",
        "footprint_expectation",
        "tabulated_power",
    ),
    ".run": ("run_measure",),
}
__all__, __getattr__, __dir__ = lazy_face(__name__, _MODULES)
