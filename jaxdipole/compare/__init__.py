"""Survey pairings: spectroscopic samples, imaging descriptions and their overlaps, and
``jaxdipole compare`` (which pairing gives the best dipole)."""

from jaxdipole._lazy import lazy_face

# public name -> its module (relative to this package); each imported on first use
_MODULES = {
    ".pairings": (
        "PAIRINGS",
        "load_pairing",
        "region_survey",
        "shipped_noise_table",
    ),
    ".report": (
        "format_compare_table",
        "plot_compare",
    ),
    ".run": (
        "CompareConfig",
        "run_compare",
    ),
    ".samples": ("SAMPLE_ESTIMATORS",),
}
__all__, __getattr__, __dir__ = lazy_face(__name__, _MODULES)
