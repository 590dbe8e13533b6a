"""The galaxy model in JAX (luminosity function, colours, K-corrections, sizes, bias), the
built-in BGS-like mock drawn from it, the independent mock, how their galaxies are
observed (at rest or moving), and catalogue reading and cuts."""

from jaxdipole._lazy import lazy_face

# public name -> its module (relative to this package); each imported on first use
_MODULES = {
    ".catalogue": (
        "BGS_BRIGHT",
        "COLUMNS",
        "Catalogue",
        "MAPPINGS",
        "bad_rows",
        "bgs_bright",
        "clean",
        "cuts_applied",
        "dropped_summary",
        "read_catalogue",
    ),
    ".cuts": ("QUANTITIES", "Cut", "cuts_mask", "parse_cut"),
    ".independent": (
        "VARIANTS",
        "independent_mock",
        "independent_mock_intrinsic",
        "true_scores",
    ),
    ".mock": (
        "FDR_DNDZ_PER_DEG2",
        "FDR_Z_EDGES",
        "bgs_mock",
        "bgs_mock_intrinsic",
        "bgs_mock_past_limit",
        "load_mock_params",
    ),
    ".observation": (
        "Intrinsic",
        "observe",
        "placed_at",
        "rest_frame",
    ),
    ".selection": (
        "BinStatistics",
        "GalaxyModel",
        "rest_colour",
    ),
}
__all__, __getattr__, __dir__ = lazy_face(__name__, _MODULES)
