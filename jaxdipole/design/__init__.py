"""Survey design by gradients: optax over the magnitude limit (area from a fixed number of
spectra), the cell size and the redshift bin edges, checked against a vmap grid scan."""

from jaxdipole._lazy import lazy_face

# public name -> its module (relative to this package); each imported on first use
_MODULES = {
    ".optimise": (
        "OBJECTIVES",
        "OptimiseConfig",
    ),
    ".report": ("format_summary",),
    ".run": ("run_optimise",),
}
__all__, __getattr__, __dir__ = lazy_face(__name__, _MODULES)
