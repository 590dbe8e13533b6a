"""Size measurers on the stamps: HSM moments, the JAX Sersic fit (jaxfit) and galight, and
the measurement's systematics (blending with neighbours, PSF-model errors)."""

from jaxdipole._lazy import lazy_face

# public name -> its module (relative to this package); each imported on first use
_MODULES = {
    ".methods": (
        "GALIGHT_MODES",
        "MEASURERS",
        "hsm_calibration",
        "measure_galight",
        "measure_hsm",
        "measure_jaxfit",
    ),
}
__all__, __getattr__, __dir__ = lazy_face(__name__, _MODULES)
