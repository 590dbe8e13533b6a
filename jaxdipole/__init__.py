"""jaxdipole: JAX-differentiable forecasts of the Doppler magnification dipole.

    import jaxdipole as jd
    res = jd.forecast(jd.load_preset("desi-bgs-lsst-y1"))   # a Forecast: S/N, signal, covariance

Stages (subpackages): ``dipole`` (signal, covariance, S/N), ``fisher``, ``design``
(survey optimisation), ``galaxies`` (the galaxy model and mock), ``sizes`` (the
size-noise stage and imaging descriptions), ``compare`` (survey pairings),
``validation`` (the simulation check). Importing the package sets
``jax_enable_x64`` and nothing else (no matplotlib backend, no caches).
"""

import jax

# float64 everywhere: the covariance spans ~8 decades and FD gradient checks need it.
jax.config.update("jax_enable_x64", True)

from jaxdipole.compare.pairings import PAIRINGS, load_pairing  # noqa: E402
from jaxdipole.compare.run import CompareConfig, run_compare  # noqa: E402
from jaxdipole.constants import FULL_SKY_DEG2, GAMMA_FIDUCIAL  # noqa: E402
from jaxdipole.cosmology import (  # noqa: E402
    PLANCK18_PAPER,
    Cosmology,
    comoving_distance_mpc_h,
    conformal_hubble_h_mpc,
    growth,
    growth_factor,
    growth_rate,
    shell_volume_mpc3_h3,
)
from jaxdipole.design.optimise import OptimiseConfig  # noqa: E402
from jaxdipole.design.run import run_optimise  # noqa: E402
from jaxdipole.dipole.pipeline import (  # noqa: E402
    Forecast,
    ForecastResult,
    forecast,
    forecast_from_cosmology,
    forecast_from_integrals,
    run_prepared,
)
from jaxdipole.dipole.prepare import ForecastOptions, Prepared, Tables, prepare  # noqa: E402
from jaxdipole.errors import (  # noqa: E402
    ConfigError,
    FisherError,
    JaxdipoleError,
    MissingDependencyError,
    RunStateError,
)
from jaxdipole.fisher.matrix import FisherSetup, fisher_per_bin, invert_fisher, parameter_names  # noqa: E402
from jaxdipole.fisher.run import run_fisher  # noqa: E402
from jaxdipole.fog import FOG_MODELS  # noqa: E402
from jaxdipole.power import (  # noqa: E402
    PowerEmulator,
    PowerTable,
    camb_power_table,
    linear_power,
    load_power_emulator,
    make_power_table,
)
from jaxdipole.sizes.descriptions import IMAGING, load_imaging  # noqa: E402
from jaxdipole.sizes.imaging import ImagingDescription  # noqa: E402
from jaxdipole.spectra import SPECTRA, halofit_power, spectra_table  # noqa: E402
from jaxdipole.survey import (  # noqa: E402
    KAPPA_ESTIMATORS,
    PRESETS,
    Survey,
    SurveyNumbers,
    load_config,
    load_preset,
    survey_from_dict,
)
from jaxdipole.validation.estimator import (  # noqa: E402
    SeparationBins,
    dipole_estimator,
    grid_catalogue,
    make_separation_bins,
)
from jaxdipole.validation.simulate import Box  # noqa: E402

__all__ = [
    "FOG_MODELS",
    "IMAGING",
    "PAIRINGS",
    "FULL_SKY_DEG2",
    "GAMMA_FIDUCIAL",
    "KAPPA_ESTIMATORS",
    "PLANCK18_PAPER",
    "PRESETS",
    "SPECTRA",
    "Box",
    "CompareConfig",
    "ImagingDescription",
    "ConfigError",
    "Cosmology",
    "FisherError",
    "FisherSetup",
    "Forecast",
    "ForecastOptions",
    "PowerEmulator",
    "ForecastResult",
    "JaxdipoleError",
    "MissingDependencyError",
    "OptimiseConfig",
    "PowerTable",
    "Prepared",
    "RunStateError",
    "SeparationBins",
    "Survey",
    "SurveyNumbers",
    "Tables",
    "camb_power_table",
    "load_power_emulator",
    "comoving_distance_mpc_h",
    "conformal_hubble_h_mpc",
    "dipole_estimator",
    "fisher_per_bin",
    "forecast",
    "forecast_from_cosmology",
    "forecast_from_integrals",
    "grid_catalogue",
    "growth",
    "growth_factor",
    "growth_rate",
    "halofit_power",
    "invert_fisher",
    "linear_power",
    "load_imaging",
    "load_pairing",
    "load_config",
    "load_preset",
    "make_power_table",
    "make_separation_bins",
    "parameter_names",
    "prepare",
    "run_fisher",
    "run_compare",
    "run_optimise",
    "run_prepared",
    "shell_volume_mpc3_h3",
    "spectra_table",
    "survey_from_dict",
]
