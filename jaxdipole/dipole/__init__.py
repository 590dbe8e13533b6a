"""The forecast stage: the preparation step, k-integrals, the dipole signal (paper Eq.
(xi_dipole)), its Gaussian covariance (Eqs. (cov)-(cov3)), S/N, reports and figures."""

from jaxdipole._lazy import lazy_face

# public name -> its module (relative to this package); each imported on first use
_MODULES = {
    ".covariance": (
        "NOISE_MODELS",
        "covariance_terms",
    ),
    ".depth": (
        "DEPTHS",
        "covariance_factor",
        "effective_separation",
    ),
    ".kernels": (
        "ForecastIntegrals",
        "ForecastKernels",
        "integrate_kernels",
        "make_kernels",
    ),
    ".pipeline": (
        "Forecast",
        "ForecastResult",
        "forecast",
        "forecast_from_cosmology",
        "forecast_from_integrals",
        "run_prepared",
    ),
    ".plots": ("write_forecast_figures",),
    ".options": (
        "FOOTPRINT_WINDOWS",
        "FOOTPRINT_XI1_WINDOWS",
        "POWER_SPECTRA",
        "SHELLS",
        "Footprint",
        "ForecastOptions",
        "Nonlinear",
    ),
    ".prepare": (
        "Prepared",
        "Tables",
        "as_tables",
    ),
    ".quadrature": (
        "jl_table",
        "make_kgrid",
        "make_separations",
        "on_grid",
        "shell_measure",
    ),
    ".report": (
        "PAPER_SNR",
        "summary_rows",
        "write_outputs",
    ),
    ".signal": (
        "doppler_prefactor",
        "xi_dipole",
    ),
    ".wide_angle": (
        "SKIES",
        "pair_correlation",
    ),
}
__all__, __getattr__, __dir__ = lazy_face(__name__, _MODULES)
