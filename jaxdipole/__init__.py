"""jaxdipole: JAX-differentiable forecasts of the Doppler magnification dipole."""

import jax

# float64 everywhere: the covariance spans ~8 decades and FD gradient checks need it.
jax.config.update("jax_enable_x64", True)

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
from jaxdipole.validation.estimator import SeparationBins, dipole_estimator, grid_catalogue, make_separation_bins  # noqa: E402
from jaxdipole.validation.lattice import lattice_covariance, lattice_mean, lattice_spectra  # noqa: E402
from jaxdipole.power import PowerTable, camb_power_table, linear_power, make_power_table  # noqa: E402
from jaxdipole.validation.simulate import Box, FieldParams, cell_noise, galaxy_noise, gaussian_fields, make_lattice_power  # noqa: E402

__all__ = [
    "PLANCK18_PAPER",
    "Box",
    "Cosmology",
    "FieldParams",
    "PowerTable",
    "SeparationBins",
    "cell_noise",
    "dipole_estimator",
    "galaxy_noise",
    "gaussian_fields",
    "grid_catalogue",
    "lattice_covariance",
    "lattice_mean",
    "lattice_spectra",
    "make_lattice_power",
    "make_separation_bins",
    "camb_power_table",
    "comoving_distance_mpc_h",
    "conformal_hubble_h_mpc",
    "growth",
    "growth_factor",
    "growth_rate",
    "linear_power",
    "make_power_table",
    "shell_volume_mpc3_h3",
]
