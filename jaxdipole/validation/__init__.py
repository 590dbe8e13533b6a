"""The simulation check: Gaussian boxes with cell or Poisson-galaxy noise, the dipole
estimator by FFT, exact lattice theory, and the resumable runner that compares them."""

from jaxdipole._lazy import lazy_face

# public name -> its module (relative to this package); each imported on first use
_MODULES = {
    ".estimator": (
        "SeparationBins",
        "dipole_estimator",
        "dipole_pair_sum",
        "grid_catalogue",
        "make_separation_bins",
    ),
    ".lattice": (
        "lattice_covariance",
        "lattice_spectra",
    ),
    ".lightcone": ("LightconeConfig", "lightcone_mock"),
    ".lightcone_cosmic_variance": (
        "LightconeCosmicVarianceConfig",
        "lightcone_cosmic_variance_check",
    ),
    ".lightcone_covariance": (
        "LightconeCovarianceConfig",
        "lightcone_covariance_check",
    ),
    ".lightcone_signal": (
        "LightconeSignalConfig",
        "lightcone_signal_check",
    ),
    ".magnified": (
        "MagnifiedConfig",
        "format_magnified",
        "run_magnified",
    ),
    ".report": (
        "format_validation_table",
        "write_validation_outputs",
    ),
    ".run": (
        "ValidationConfig",
        "case_key",
        "case_params",
        "run_validation",
    ),
    ".simulate": (
        "Box",
        "cell_noise",
        "gaussian_fields",
        "make_lattice_power",
    ),
    ".slab": (
        "constant_profile",
        "lightcone_profile",
        "plane_redshifts",
        "run_slabs",
    ),
}
__all__, __getattr__, __dir__ = lazy_face(__name__, _MODULES)
