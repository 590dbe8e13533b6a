"""jaxdipole: JAX-differentiable forecasts of the Doppler magnification dipole.

    import jaxdipole as jd
    res = jd.forecast(jd.load_preset("desi-bgs-lsst-y1"))   # a Forecast: S/N, signal, covariance

Stages (subpackages): ``dipole`` (signal, covariance, S/N), ``fisher``, ``design``
(survey optimisation), ``galaxies`` (the galaxy model and mock), ``sizes`` (the
size-noise stage and imaging descriptions), ``compare`` (survey pairings),
``validation`` (the simulation check), ``measure`` (the estimator on sky catalogues).

Importing the package is cheap: it sets float64 and the persistent compilation cache
(_jaxconfig.py; before JAX is loaded, through JAX's environment variables) and imports
nothing else; each name below is imported from its module on first use (PEP 562), so
``import jaxdipole`` does not pay for JAX, GalSim or matplotlib until they are needed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxdipole import _jaxconfig
from jaxdipole._lazy import lazy_face
from jaxdipole._version import __version__

_jaxconfig.configure()

# public name -> the module that defines it
_MODULES = {
    "jaxdipole.compare.pairings": ("PAIRINGS", "load_pairing"),
    "jaxdipole.compare.run": ("CompareConfig", "run_compare"),
    "jaxdipole.constants": ("FULL_SKY_DEG2", "GAMMA_FIDUCIAL"),
    "jaxdipole.cosmology": (
        "Cosmology",
        "PLANCK18_PAPER",
        "comoving_distance_mpc_h",
        "conformal_hubble_h_mpc",
        "growth",
        "growth_factor",
        "growth_rate",
        "shell_volume_mpc3_h3",
    ),
    "jaxdipole.design.optimise": ("OptimiseConfig",),
    "jaxdipole.design.run": ("run_optimise",),
    "jaxdipole.dipole.pipeline": (
        "Forecast",
        "ForecastResult",
        "forecast",
        "forecast_from_cosmology",
        "forecast_from_integrals",
        "run_prepared",
    ),
    "jaxdipole.dipole.options": ("Footprint", "ForecastOptions", "Nonlinear"),
    "jaxdipole.dipole.prepare": ("Prepared", "Tables", "prepare"),
    "jaxdipole.errors": (
        "ConfigError",
        "FisherError",
        "JaxdipoleError",
        "MissingDependencyError",
        "RunStateError",
    ),
    "jaxdipole.fisher.matrix": (
        "FisherSetup",
        "fisher_per_bin",
        "invert_fisher",
        "parameter_names",
    ),
    "jaxdipole.fisher.run": ("run_fisher",),
    "jaxdipole.fog": ("FOG_MODELS",),
    "jaxdipole.measure.estimator": ("MeasureConfig", "measure_dipole"),
    "jaxdipole.measure.expectation": ("footprint_expectation",),
    "jaxdipole.measure.run": ("run_measure",),
    "jaxdipole.power": (
        "PowerEmulator",
        "PowerTable",
        "camb_power_table",
        "linear_power",
        "load_power_emulator",
        "make_power_table",
    ),
    "jaxdipole.resolve": ("ResolvedSurvey", "resolve_survey"),
    "jaxdipole.sizes.imaging.descriptions": ("IMAGING", "load_imaging"),
    "jaxdipole.sizes.imaging.stamps": ("ImagingDescription",),
    "jaxdipole.sky.catalogues": ("SkyCatalogue", "read_sky_catalogue"),
    "jaxdipole.spectra": ("SPECTRA", "halofit_power", "spectra_table"),
    "jaxdipole.survey": (
        "KAPPA_ESTIMATORS",
        "PRESETS",
        "Survey",
        "SurveyNumbers",
        "load_config",
        "load_preset",
        "survey_from_dict",
    ),
    "jaxdipole.validation.estimator": (
        "SeparationBins",
        "dipole_estimator",
        "grid_catalogue",
        "make_separation_bins",
    ),
    "jaxdipole.validation.lightcone_cosmic_variance": (
        "LightconeCosmicVarianceConfig",
        "lightcone_cosmic_variance_check",
    ),
    "jaxdipole.validation.lightcone_covariance": (
        "LightconeCovarianceConfig",
        "lightcone_covariance_check",
    ),
    "jaxdipole.validation.lightcone_signal": ("LightconeSignalConfig", "lightcone_signal_check"),
    "jaxdipole.validation.simulate": ("Box",),
}
_names, __getattr__, __dir__ = lazy_face(__name__, _MODULES)
__all__ = ["__version__", *_names]


if TYPE_CHECKING:  # for type checkers and IDEs: the same names, imported eagerly
    from jaxdipole.compare.pairings import PAIRINGS, load_pairing
    from jaxdipole.compare.run import CompareConfig, run_compare
    from jaxdipole.constants import FULL_SKY_DEG2, GAMMA_FIDUCIAL
    from jaxdipole.cosmology import (
        PLANCK18_PAPER,
        Cosmology,
        comoving_distance_mpc_h,
        conformal_hubble_h_mpc,
        growth,
        growth_factor,
        growth_rate,
        shell_volume_mpc3_h3,
    )
    from jaxdipole.design.optimise import OptimiseConfig
    from jaxdipole.design.run import run_optimise
    from jaxdipole.dipole.options import Footprint, ForecastOptions, Nonlinear
    from jaxdipole.dipole.pipeline import (
        Forecast,
        ForecastResult,
        forecast,
        forecast_from_cosmology,
        forecast_from_integrals,
        run_prepared,
    )
    from jaxdipole.dipole.prepare import Prepared, Tables, prepare
    from jaxdipole.errors import (
        ConfigError,
        FisherError,
        JaxdipoleError,
        MissingDependencyError,
        RunStateError,
    )
    from jaxdipole.fisher.matrix import FisherSetup, fisher_per_bin, invert_fisher, parameter_names
    from jaxdipole.fisher.run import run_fisher
    from jaxdipole.fog import FOG_MODELS
    from jaxdipole.measure.estimator import MeasureConfig, measure_dipole
    from jaxdipole.measure.expectation import footprint_expectation
    from jaxdipole.measure.run import run_measure
    from jaxdipole.power import (
        PowerEmulator,
        PowerTable,
        camb_power_table,
        linear_power,
        load_power_emulator,
        make_power_table,
    )
    from jaxdipole.resolve import ResolvedSurvey, resolve_survey
    from jaxdipole.sizes.imaging.descriptions import IMAGING, load_imaging
    from jaxdipole.sizes.imaging.stamps import ImagingDescription
    from jaxdipole.sky.catalogues import SkyCatalogue, read_sky_catalogue
    from jaxdipole.spectra import SPECTRA, halofit_power, spectra_table
    from jaxdipole.survey import (
        KAPPA_ESTIMATORS,
        PRESETS,
        Survey,
        SurveyNumbers,
        load_config,
        load_preset,
        survey_from_dict,
    )
    from jaxdipole.validation.estimator import (
        SeparationBins,
        dipole_estimator,
        grid_catalogue,
        make_separation_bins,
    )
    from jaxdipole.validation.lightcone_cosmic_variance import (
        LightconeCosmicVarianceConfig,
        lightcone_cosmic_variance_check,
    )
    from jaxdipole.validation.lightcone_covariance import (
        LightconeCovarianceConfig,
        lightcone_covariance_check,
    )
    from jaxdipole.validation.lightcone_signal import LightconeSignalConfig, lightcone_signal_check
    from jaxdipole.validation.simulate import Box
