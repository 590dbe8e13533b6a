"""The size-noise stage, by job: ``imaging/`` (the imaging descriptions, their photometry,
GalSim stamps), ``measurers/`` (HSM, jaxfit, galight; blending and PSF-model errors),
``estimators/`` (scatter, the kappa estimators, their response and its calibration from
the data, their response to a peculiar velocity, their environment bias, the summary a
forecast reads), and the two runners:
``run.py`` (the resumable size stage that writes sigma_kappa per bin) and ``kappa_run.py``
(``jaxdipole kappa``: kappa_hat per galaxy of a catalogue); ``plots.py``."""

from jaxdipole._lazy import lazy_face

# public name -> its module (relative to this package); each imported on first use
_MODULES = {
    ".estimators.calibrated": (
        "ESTIMATORS",
        "PAPER",
    ),
    ".estimators.calibration": (
        "DEFAULT_DEGREE",
        "DEFAULT_STEPS",
        "ScoreEstimator",
        "data_response",
        "injection_response_fixed",
        "known_model_estimator",
        "paired_response",
    ),
    ".estimators.environment": (
        "RED_OVER_BLUE",
        "bias_weights",
        "environment_bias",
        "projected",
    ),
    ".estimators.learned": (
        "fit_population",
        "learned_estimator",
        "load_population",
    ),
    ".estimators.optimal": (
        "effective_sigma_kappa",
        "galaxy_scores",
        "information_per_bin",
        "injection_check",
    ),
    ".estimators.response": (
        "bin_means",
        "injection_response",
        "magnify",
        "model_response",
        "selected_mask",
    ),
    ".estimators.scatter": (
        "intrinsic_scatter",
        "measured_scatter",
    ),
    ".estimators.sigma_kappa_file": (
        "read_sigma_kappa",
        "validated_floor",
    ),
    ".estimators.summary": ("RESPONSE_METHODS",),
    ".estimators.velocity": (
        "DEFAULT_Z_STEPS",
        "velocity_check",
        "velocity_response",
    ),
    ".imaging.descriptions": (
        "DEFAULT_IMAGING",
        "IMAGING",
        "load_imaging",
    ),
    ".imaging.stamps": (
        "ImagingDescription",
        "make_imaging",
        "noiseless_stamp",
        "simulate_stamp",
    ),
    ".kappa_run": (
        "KAPPA_ESTIMATORS",
        "KappaConfig",
        "estimator_of",
        "format_kappa_table",
        "run_kappa",
    ),
    ".measurers.methods": (
        "GALIGHT_MODES",
        "MEASURERS",
        "hsm_calibration",
        "measure_galight",
        "measure_hsm",
        "measure_jaxfit",
    ),
    ".run": (
        "SizesConfig",
        "galaxy_seed",
        "galight_mode_of",
        "load_results",
        "run_sizes",
        "select",
    ),
}
__all__, __getattr__, __dir__ = lazy_face(__name__, _MODULES)
