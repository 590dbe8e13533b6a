"""The sky's geometry, below every stage: sky catalogues, comoving positions, footprints
(occupied equal-area pixels and polygon files), the exact and the gridded pair sums, a
bin's pair-count window through a footprint, the shell window in harmonics, and the
kappa-noise covariance of a pair sum. The forecast (``--footprint``), the measurement and
the validation's light cones all stand on it."""

from jaxdipole._lazy import lazy_face

# public name -> its module (relative to this package); each imported on first use
_MODULES = {
    ".catalogues": (
        "SkyCatalogue",
        "check_redshifts",
        "parse_mapping",
        "read_sky_catalogue",
    ),
    ".footprint": (
        "FOOTPRINTS",
        "check_inside",
        "footprint_area_deg2",
        "footprint_pixels",
        "in_pixel_footprint",
        "inside",
        "occupied_pixels",
        "pixel_centres",
        "pixel_index",
        "read_polygons",
    ),
    ".geometry": (
        "at_redshift",
        "background_table",
        "distance_table",
        "positions_mpc_h",
        "sky_coordinates",
        "unit_vectors",
    ),
    ".grid": ("grid_pair_sums",),
    ".noise": ("noise_covariance",),
    ".pairs": ("pair_sums", "pair_sums_by_region"),
    ".randoms": ("uniform_box",),
    ".regions": (
        "Regions",
        "equal_area_regions",
        "hartlap_factor",
        "jackknife_covariance",
        "region_index",
    ),
    ".shell_window": ("footprint_xi2_corrections",),
    ".window": (
        "N_DEC",
        "check_footprint",
        "footprint_mask",
        "footprint_mask_area_deg2",
        "footprint_windows",
    ),
}
__all__, __getattr__, __dir__ = lazy_face(__name__, _MODULES)
