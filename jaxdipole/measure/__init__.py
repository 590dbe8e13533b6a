"""The measurement: the dipole estimator on sky catalogues with randoms (``jaxdipole
measure``), its jackknife, the fit of its amplitude (``jaxdipole fit``) and its null tests
(``jaxdipole nulls``)."""

from jaxdipole._lazy import lazy_face

# public name -> its module (relative to this package); each imported on first use
_MODULES = {
    ".estimator": (
        "JACKKNIFE_CROSS",
        "MeasureConfig",
        "cross_pair_weight",
        "measure_dipole",
    ),
    ".expectation": (
        "b0_bias",
        "footprint_expectation",
        "tabulated_power",
    ),
    ".fit": ("FitConfig", "fit_amplitudes", "gls_amplitude"),
    ".fit_run": ("fit_template", "run_fit"),
    ".nulls": ("NullConfig", "mark_null", "run_nulls", "shuffle_nulls", "split_null"),
    ".run": ("run_measure",),
}
__all__, __getattr__, __dir__ = lazy_face(__name__, _MODULES)
