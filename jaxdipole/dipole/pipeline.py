"""The forecast pipeline: kernels, signal, covariance and S/N as one jit-compiled function.

Two pure entry points:
- :func:`forecast_from_integrals` (numbers, integrals): the fast path at fixed cosmology;
- :func:`forecast_from_cosmology` (cosmo, numbers, geometry, tables): rebuilds the
  kernels and f(z) from the cosmology, so it is differentiable in cosmology too;
and the convenience :func:`forecast` (survey -> :class:`Forecast`), through the
preparation step of prepare.py. Static options (noise model, Xi_4, shell width, whether a
power table is used) are jit-static; everything else is a traced leaf, so new numbers
never retrace.
"""

from __future__ import annotations

import dataclasses
import functools
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from jaxdipole._pytree import pytree_dataclass
from jaxdipole._stored import stored_jit
from jaxdipole.cosmology import PLANCK18_PAPER, Cosmology, growth_rate
from jaxdipole.dipole.covariance import CovarianceTerms, covariance_terms
from jaxdipole.dipole.kernels import ForecastIntegrals
from jaxdipole.dipole.options import ForecastOptions
from jaxdipole.dipole.prepare import (
    Prepared,
    Tables,
    as_tables,
    integrals,
    prepare,
    prepared_integrals,
)
from jaxdipole.dipole.quadrature import KGrid
from jaxdipole.dipole.signal import xi_dipole
from jaxdipole.dipole.snr import (
    snr_combined,
    snr_per_separation,
    snr_total,
    template_amplitude,
)
from jaxdipole.errors import check_type
from jaxdipole.power import PowerTable
from jaxdipole.survey import Survey, SurveyNumbers


@pytree_dataclass
class ForecastResult:
    """Signal, covariance and S/N of one forecast (all dimensionless).

    Parameters
    ----------
    xi : jax.Array
        The dipole xi_dip(d) per bin, [n_bins, n_d] (paper Eq. xi_dip; docs/physics.md
        section 1).
    terms : CovarianceTerms
        The covariance's terms Xi_1 (cosmic variance), Xi_2 (kappa noise x clustering),
        Xi_3 (shot noise x kappa noise) and Xi_4 (kappa shot noise), each
        [n_bins, n_d, n_d] (paper Eqs. Xi_1-Xi_3; docs/physics.md section 2).
    cov : jax.Array
        Their total, Xi_1 + Xi_2 + Xi_3 (+ Xi_4 with ``kappa_shot``), [n_bins, n_d, n_d].
    snr_d : jax.Array
        S/N per separation, xi / sqrt(diag cov), [n_bins, n_d].
    snr_bins : jax.Array
        S/N per bin, sqrt(xi^T cov^-1 xi), [n_bins].
    snr_all : jax.Array
        The bins combined in quadrature (independent bins), scalar.
    """

    xi: jax.Array
    terms: CovarianceTerms
    cov: jax.Array
    snr_d: jax.Array
    snr_bins: jax.Array
    snr_all: jax.Array


@stored_jit(static_argnames=("noise", "kappa_shot", "lensing"))
def forecast_from_integrals(
    numbers: SurveyNumbers,
    integ: ForecastIntegrals,
    noise: str = "galaxy",
    kappa_shot: bool = False,
    lensing: bool = False,
) -> ForecastResult:
    """Signal, covariance and S/N for fixed k-integrals (fixed cosmology).

    Parameters
    ----------
    numbers : SurveyNumbers
        The survey's numbers per bin (b, f, sigma_kappa, densities, l_p, area).
    integ : ForecastIntegrals
        The k-integrals and geometry of each bin (dipole/kernels.py).
    noise : {"galaxy", "cell"}
        The kappa noise model: sigma_kappa^2 / nbar_kappa per galaxy, or the paper's
        sigma_kappa^2 l_p^3 per cell (docs/physics.md section 2).
    kappa_shot : bool
        Add Xi_4, the kappa shot-noise term, to the covariance.
    lensing : bool
        Add the lensing dipole b i_lens to the signal (the covariance stays the Doppler
        one).

    Returns
    -------
    ForecastResult
    """
    xi = xi_dipole(numbers, integ)
    if lensing:
        xi = xi + numbers.b[:, None] * integ.i_lens
    return result_of(xi, covariance_terms(numbers, integ, noise), kappa_shot)


def result_of(xi, terms: CovarianceTerms, kappa_shot: bool) -> ForecastResult:
    """The :class:`ForecastResult` of a signal and its covariance terms (S/N from both)."""
    cov = terms.total(kappa_shot)
    snr_bins = snr_total(xi, cov)
    return ForecastResult(
        xi=xi,
        terms=terms,
        cov=cov,
        snr_d=snr_per_separation(xi, cov),
        snr_bins=snr_bins,
        snr_all=snr_combined(snr_bins),
    )


@stored_jit(static_argnames=("noise", "kappa_shot", "f_from_cosmology"))
def forecast_from_cosmology(
    cosmo: Cosmology,
    numbers: SurveyNumbers,
    z_edges: ArrayLike,
    d_mpc_h: ArrayLike,
    tables: Tables | KGrid,
    noise: str = "galaxy",
    kappa_shot: bool = False,
    f_from_cosmology: bool = True,
) -> ForecastResult:
    """The full forecast from the cosmology, differentiable in ``cosmo`` and ``numbers``.

    Parameters
    ----------
    cosmo : Cosmology
    numbers : SurveyNumbers
        The survey's numbers per bin.
    z_edges : array_like
        Redshift bin edges, [n_bins + 1].
    d_mpc_h : array_like
        Separations in Mpc/h, [n_d].
    tables : Tables or KGrid
        The k-grid and spectra options (a bare k-grid: linear spectra, no FoG).
    noise : {"galaxy", "cell"}
        The kappa noise model (:func:`forecast_from_integrals`).
    kappa_shot : bool
        Add Xi_4 to the covariance.
    f_from_cosmology : bool
        Take f(z) at the bin centres from ``cosmo`` (else ``numbers.f``).

    Returns
    -------
    ForecastResult
    """
    integ = integrals(cosmo, z_edges, d_mpc_h, as_tables(tables))
    if f_from_cosmology:
        z_mid = 0.5 * (z_edges[1:] + z_edges[:-1])
        numbers = dataclasses.replace(numbers, f=growth_rate(cosmo, z_mid))
    return forecast_from_integrals(numbers, integ, noise=noise, kappa_shot=kappa_shot)


@dataclasses.dataclass(frozen=True)
class Forecast:
    """A forecast and what it was made from: ``prepared`` (survey, cosmology, options,
    tables, numbers, integrals) and ``result`` (signal, covariance, S/N). With
    ``options.z_nodes`` > 1 the result is the pair-weighted average over the bins'
    sub-shells (zbins.py), ``centre`` the bin-centre forecast and ``amplitude_ratio`` the
    best-fit amplitude of the centre's signal to the averaged one, per bin.
    ``lensing_ratio``: the lensing dipole's best-fit amplitude in units of the Doppler
    dipole, per bin (the fractional bias a Doppler-only fit would take; bin centres).
    ``environment`` (computed on first use, one compiled call): where the survey gives its
    kappa estimator's environment bias, a dict of the terms of environment.py (``terms``,
    bin centres), ``ratio`` (the spurious dipole's best-fit amplitude in units of the
    Doppler one) and ``snr`` (the S/N per bin with its power added to the covariance);
    None otherwise.

    Parameters
    ----------
    prepared : Prepared
        What the forecast was made from.
    result : ForecastResult
        Its signal, covariance and S/N (bin-averaged with ``z_nodes`` > 1).
    centre : ForecastResult or None
        The bin-centre forecast, with ``z_nodes`` > 1.
    amplitude_ratio : numpy.ndarray or None
        Per bin, the bin-centre template's best-fit amplitude to the averaged signal.
    lensing_ratio : numpy.ndarray or None
        Per bin, the lensing dipole's best-fit amplitude in units of the Doppler one.
    """

    prepared: Prepared
    result: ForecastResult
    centre: ForecastResult | None = None
    amplitude_ratio: np.ndarray | None = None
    lensing_ratio: np.ndarray | None = None

    @functools.cached_property
    def environment(self) -> dict | None:
        """The environment-bias terms (class docstring), computed on first use; None
        where the survey gives no b_kappa / b."""
        centre = self.result if self.centre is None else self.centre
        return _environment(self.prepared, centre)

    @property
    def numbers(self) -> SurveyNumbers:
        """The survey numbers the forecast used (``prepared.numbers``)."""
        return self.prepared.numbers

    @property
    def integ(self) -> ForecastIntegrals:
        """The k-integrals the forecast used (``prepared.integ``)."""
        return self.prepared.integ

    @property
    def snr_bins(self) -> np.ndarray:
        """S/N per redshift bin, [n_bins] (NumPy)."""
        return np.asarray(self.result.snr_bins)

    @property
    def snr_all(self) -> float:
        """The bins' S/N combined in quadrature."""
        return float(self.result.snr_all)

    def __repr__(self) -> str:
        opts = self.prepared.options
        per_bin = ", ".join(f"{s:.2f}" for s in self.snr_bins)
        return (
            f"Forecast({self.prepared.survey.name!r}, noise={opts.noise!r}, power={opts.power!r}, "
            f"shells={opts.shells!r}, shell_width_mpc_h={opts.shell_width_mpc_h}, "
            f"spectra={opts.nonlinear.spectra!r}, fog={opts.nonlinear.fog!r}, "
            f"fog_sigma_v_mpc_h={opts.nonlinear.fog_sigma_v_mpc_h}, "
            f"kappa_shot={opts.kappa_shot}: "
            f"S/N per bin [{per_bin}], combined {self.snr_all:.2f})"
        )


@stored_jit(static_argnames=("noise", "kappa_shot", "lensing"))
def _centre(numbers, integ, noise, kappa_shot, lensing):
    """The bin-centre forecast and the lensing dipole's amplitude ratio, one compiled call."""
    res = forecast_from_integrals(numbers, integ, noise, kappa_shot, lensing)
    doppler = xi_dipole(numbers, integ)
    lens = template_amplitude(doppler, numbers.b[:, None] * integ.i_lens, res.cov)
    return res, lens


def run_prepared(prep: Prepared) -> Forecast:
    """Signal, covariance and S/N of a :class:`Prepared` survey (bin-averaged over
    ``options.z_nodes`` sub-shells per bin when that is > 1; docs/physics.md sections 7
    and 9).

    Parameters
    ----------
    prep : Prepared
        From :func:`prepare`: the survey, cosmology, options and their integrals.

    Returns
    -------
    Forecast
    """
    o = prep.options
    centre, lens = _centre(prep.numbers, prep.integ, o.noise, o.kappa_shot, o.lensing)
    lens = np.asarray(lens)
    if o.z_nodes == 1:
        return Forecast(prep, centre, lensing_ratio=lens)
    from jaxdipole.dipole import zbins

    run = partial(
        forecast_from_integrals, noise=o.noise, kappa_shot=o.kappa_shot, lensing=o.lensing
    )
    sub, w = zbins.prepare_sub_shells(prep, o.z_nodes)
    if o.depth == "slab":
        u, v, m = zbins.edge_weights(prep, sub, o.z_nodes)
        per_shell = lambda x: jnp.asarray(x).reshape(v.shape)  # noqa: E731
        # rho (in u) is the Doppler kappa's amplitude ratio; the lensing term has its own
        xi = jnp.einsum("bjd,bjd->bd", jnp.asarray(u), per_shell(xi_dipole(sub.numbers, sub.integ)))
        if o.lensing:
            lens_sub = sub.numbers.b[:, None] * sub.integ.i_lens
            xi = xi + jnp.einsum("bjd,bjd->bd", jnp.asarray(v), per_shell(lens_sub))
        unwindowed = dataclasses.replace(sub.integ, depth="infinite")
        terms = jax.tree_util.tree_map(
            lambda c: zbins.combine_cov_edges(c, v, m),
            covariance_terms(sub.numbers, unwindowed, o.noise),
        )
    else:
        res = run(sub.numbers, sub.integ)
        xi = zbins.combine_mean(res.xi, w)
        terms = jax.tree_util.tree_map(lambda c: zbins.combine_cov(c, w), res.terms)
    avg = result_of(xi, terms, o.kappa_shot)
    ratio = np.asarray(template_amplitude(centre.xi, avg.xi, avg.cov))
    return Forecast(prep, avg, centre=centre, amplitude_ratio=ratio, lensing_ratio=lens)


def _environment(prep: Prepared, centre) -> dict | None:
    """Forecast.environment (environment.py) for a survey that gives b_kappa / b."""
    s = prep.survey
    if s.b_kappa_over_b is None:
        return None
    env_integ = prep.environment_integrals
    if env_integ is None:
        env_integ = prepared_integrals(
            prep.cosmo, s.z_edges, s.separations_mpc_h, prep.tables, environment=True
        )[1]
    env, ratio, snr = _environment_terms(
        env_integ,
        prep.integ,
        prep.numbers,
        np.asarray(s.z_mid, dtype=float),
        np.asarray(s.b_kappa_over_b, dtype=float),
        np.asarray(s.db_kappa_over_b_dz, dtype=float),
        centre,
        prep.options.noise,
    )
    return {"terms": env, "ratio": np.asarray(ratio), "snr": np.asarray(snr)}


@stored_jit(static_argnames=("noise",))
def _environment_terms(env_integ, integ, numbers, z_mid, bk, slope, centre, noise):
    """One compiled call: the environment terms (environment.py), the spurious dipole's
    amplitude ratio and the S/N with its power in the covariance."""
    from jaxdipole.dipole.environment import environment_terms_from

    env = environment_terms_from(env_integ, integ, numbers, z_mid, bk, slope, noise)
    doppler = xi_dipole(numbers, integ)
    ratio = template_amplitude(doppler, env.xi_env, centre.cov)
    return env, ratio, snr_total(centre.xi, centre.cov + env.cov_env)


def forecast(
    survey: Survey,
    cosmo: Cosmology = PLANCK18_PAPER,
    options: ForecastOptions | None = None,
    *,
    kgrid: KGrid | None = None,
    power_table: PowerTable | None = None,
    **option_values,
) -> Forecast:
    """The forecast for a :class:`Survey`: ``jd.forecast(jd.load_preset("desi-bgs-lsst-y1"))``.

    Options come as a :class:`ForecastOptions` or by keyword, under their flat keys
    (``noise="cell"``, ``shells="paper"``, ``spectra="bel2019"``, ``footprint="des"``,
    ``footprint_window="aligned-pair"``: ForecastOptions.as_dict's) or as a group
    (``footprint=jd.Footprint(...)``, ``nonlinear=jd.Nonlinear(...)``); ``power_table`` supplies a P(k) table
    of your own (recorded as power 'table').

    Parameters
    ----------
    survey : Survey
    cosmo : Cosmology
        The paper's Planck 2018 cosmology by default.
    options : ForecastOptions or None
        The forecast's choices (noise model, P(k), shells, depth, sky, spectra, ...).
    kgrid : KGrid or None
        The k-grid of the integrals (prepare's default if None).
    power_table : PowerTable or None
        A linear P(k) table of your own in place of ``options.power``.
    **option_values
        Options by flat key or group, replacing those of ``options``.

    Returns
    -------
    Forecast
        ``snr_all``, ``snr_bins``, the signal and covariance (``result``) and what they
        were made from (``prepared``).
    """
    if options is not None:
        check_type("options", options, ForecastOptions, "or give its fields by keyword")
    options = options or ForecastOptions()
    if option_values:
        options = ForecastOptions.from_flat(option_values, base=options)
    return run_prepared(prepare(survey, cosmo, options, kgrid=kgrid, power_table=power_table))
