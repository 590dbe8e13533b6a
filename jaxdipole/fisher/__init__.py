"""Fisher forecasts on the growth rate: the clustering multipoles, Fisher matrices of the
dipole, the multipoles and both by autodiff, and vmap / sharded survey sweeps."""

from jaxdipole._lazy import lazy_face

# public name -> its module (relative to this package); each imported on first use
_MODULES = {
    ".matrix": (
        "FisherSetup",
        "add_priors",
        "clustering_integrals",
        "fiducial_values",
        "fisher_per_bin",
        "invert_fisher",
        "parameter_names",
    ),
    ".multipoles": (
        "ClusteringIntegrals",
        "integrate_clustering",
        "jl_tables",
    ),
    ".report": (
        "format_fisher_table",
        "plot_ellipses",
        "write_fisher_outputs",
    ),
    ".run": (
        "check_b_prior",
        "run_fisher",
    ),
    ".sweep": (
        "snr_sweep",
        "stack_numbers",
    ),
}
__all__, __getattr__, __dir__ = lazy_face(__name__, _MODULES)
