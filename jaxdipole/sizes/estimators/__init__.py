"""kappa from sizes and magnitudes: the intrinsic and measured scatter, the calibrated
estimators (paper cells, lensing-invariant, fundamental plane), the likelihood estimator
(its score and information from the galaxy model, or with its population fitted to the
catalogue), their response to magnification and its calibration from the data, their
response to a peculiar velocity (the observed redshift's part measured from the data), their
environment bias, and the per-estimator summary a forecast reads (sigma_kappa.json)."""

from jaxdipole._lazy import lazy_face

# public name -> its module (relative to this package); each imported on first use
_MODULES = {
    ".calibrated": (
        "ESTIMATORS",
        "PAPER",
    ),
    ".calibration": (
        "DEFAULT_DEGREE",
        "DEFAULT_STEPS",
        "ScoreEstimator",
        "bin_scatter",
        "data_response",
        "injection_response_fixed",
        "known_model_estimator",
        "paired_response",
        "response_from_kappa_hats",
    ),
    ".environment": (
        "BIAS_MODEL",
        "RED_OVER_BLUE",
        "SIZE_SLOPE",
        "bias_weights",
        "environment_bias",
        "projected",
    ),
    ".learned": (
        "fit_population",
        "learned_estimator",
        "load_population",
        "save_population",
    ),
    ".optimal": (
        "effective_sigma_kappa",
        "galaxy_scores",
        "information_per_bin",
        "injection_check",
    ),
    ".response": (
        "bin_means",
        "injection_response",
        "magnify",
        "model_response",
        "selected_mask",
    ),
    ".scatter": (
        "fine_curve",
        "intrinsic_scatter",
        "measured_scatter",
    ),
    ".sigma_kappa_file": (
        "INFORMATIVE_SIGMA",
        "is_informative",
        "read_redshift_response",
        "read_sigma_kappa",
        "validated_floor",
    ),
    ".velocity": (
        "DEFAULT_Z_STEPS",
        "K_CORRECTIONS",
        "VelocityCheck",
        "VelocityResponse",
        "doppler_kappa_per_velocity",
        "redshift_lever",
        "responses_from_kappa_hats",
        "velocity_check",
        "velocity_response",
    ),
    ".summary": (
        "RESPONSE_METHODS",
        "estimator_summary",
    ),
}
__all__, __getattr__, __dir__ = lazy_face(__name__, _MODULES)
