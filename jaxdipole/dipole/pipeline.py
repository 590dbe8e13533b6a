"""The forecast pipeline: kernels, signal, covariance and S/N as one jit-compiled function.

Two entry points, both pure:
- :func:`forecast_from_integrals` (numbers, integrals): the fast path at fixed cosmology;
- :func:`forecast_from_cosmology` (cosmo, numbers, geometry, kgrid): rebuilds the
  kernels and f(z) from the cosmology, so it is differentiable in cosmology too.
Static options (noise model, Xi_4, shell width, whether a power table is used) are
jit-static; everything else is a traced leaf, so new numbers never retrace.
"""

from __future__ import annotations

import dataclasses
from functools import partial

import jax
import jax.numpy as jnp

from jaxdipole._pytree import pytree_dataclass
from jaxdipole.cosmology import Cosmology, growth_rate
from jaxdipole.dipole.covariance import CovarianceTerms, check_noise_model, covariance_terms
from jaxdipole.dipole.kernels import ForecastIntegrals, integrate_kernels, make_kernels
from jaxdipole.power import PowerTable
from jaxdipole.dipole.quadrature import KGrid, make_kgrid
from jaxdipole.dipole.signal import xi_dipole
from jaxdipole.dipole.snr import snr_combined, snr_per_separation, snr_total
from jaxdipole.survey import Survey, SurveyNumbers, survey_numbers


@pytree_dataclass
class ForecastResult:
    """Signal [n_bins, n_d], covariance terms and total [n_bins, n_d, n_d], S/N."""

    xi: jax.Array
    terms: CovarianceTerms
    cov: jax.Array
    snr_d: jax.Array
    snr_bins: jax.Array
    snr_all: jax.Array


@partial(jax.jit, static_argnames=("noise", "kappa_shot"))
def forecast_from_integrals(numbers: SurveyNumbers, integ: ForecastIntegrals, noise="galaxy", kappa_shot=False):
    """Signal, covariance and S/N for fixed k-integrals (fixed cosmology)."""
    xi = xi_dipole(numbers, integ)
    terms = covariance_terms(numbers, integ, noise)
    cov = terms.total(kappa_shot)
    snr_bins = snr_total(xi, cov)
    return ForecastResult(
        xi=xi, terms=terms, cov=cov, snr_d=snr_per_separation(xi, cov), snr_bins=snr_bins, snr_all=snr_combined(snr_bins)
    )


@partial(jax.jit, static_argnames=("shell_width_mpc_h",))
def integrals_from_cosmology(cosmo, z_edges, d_mpc_h, kgrid, power_table=None, shell_width_mpc_h=None):
    """The k-integrals (:class:`ForecastIntegrals`) for a cosmology: kernels, then integrals."""
    return integrate_kernels(make_kernels(cosmo, z_edges, d_mpc_h, kgrid, power_table, shell_width_mpc_h))


@partial(jax.jit, static_argnames=("noise", "kappa_shot", "shell_width_mpc_h", "f_from_cosmology"))
def forecast_from_cosmology(
    cosmo: Cosmology,
    numbers: SurveyNumbers,
    z_edges,
    d_mpc_h,
    kgrid: KGrid,
    power_table: PowerTable | None = None,
    noise="galaxy",
    kappa_shot=False,
    shell_width_mpc_h=None,
    f_from_cosmology=True,
):
    """The full forecast from the cosmology; f(z) from ``cosmo`` unless ``f_from_cosmology`` is False."""
    integ = integrals_from_cosmology(cosmo, z_edges, d_mpc_h, kgrid, power_table, shell_width_mpc_h)
    if f_from_cosmology:
        z_mid = 0.5 * (z_edges[1:] + z_edges[:-1])
        numbers = dataclasses.replace(numbers, f=growth_rate(cosmo, z_mid))
    return forecast_from_integrals(numbers, integ, noise=noise, kappa_shot=kappa_shot)


def forecast(
    survey: Survey,
    cosmo: Cosmology,
    noise: str = "galaxy",
    kappa_shot: bool = False,
    kgrid: KGrid | None = None,
    power_table: PowerTable | None = None,
    shell_width_mpc_h: float | None = None,
) -> tuple[ForecastResult, SurveyNumbers, ForecastIntegrals]:
    """Convenience wrapper: the forecast for a :class:`Survey`, with its numbers and k-integrals."""
    check_noise_model(noise)
    kgrid = make_kgrid() if kgrid is None else kgrid
    numbers = survey_numbers(survey, cosmo)
    integ = integrals_from_cosmology(
        cosmo, jnp.asarray(survey.z_edges), jnp.asarray(survey.separations_mpc_h), kgrid, power_table,
        shell_width_mpc_h=shell_width_mpc_h,
    )
    return forecast_from_integrals(numbers, integ, noise=noise, kappa_shot=kappa_shot), numbers, integ
