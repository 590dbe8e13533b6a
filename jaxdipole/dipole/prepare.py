"""The one preparation step: (survey, cosmology, options) -> what every stage needs.

:func:`prepare` builds, once, the survey numbers, the k-integrals and the tables they
came from (:class:`Tables`: the k-grid, an optional tabulated P(k) and the separation-shell
convention). The forecast, the Fisher matrices, the optimiser and the simulation check all
start from a :class:`Prepared`; when one of them needs the integrals again for another
cosmology or other bin edges it calls :func:`integrals` or :func:`kernels` with the same
:class:`Tables`, so a CAMB table or a shell width chosen by the user is never dropped.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from jaxdipole._pytree import pytree_dataclass, static_field
from jaxdipole.cosmology import PLANCK18_PAPER, Cosmology
from jaxdipole.dipole.covariance import NOISE_MODELS
from jaxdipole.dipole.kernels import (
    ForecastIntegrals,
    ForecastKernels,
    integrate_kernels,
    make_kernels,
)
from jaxdipole.dipole.quadrature import KGrid, make_kgrid
from jaxdipole.errors import ConfigError
from jaxdipole.power import PowerTable
from jaxdipole.survey import Survey, SurveyNumbers, survey_numbers

POWER_SPECTRA = ("eh", "camb", "table")  # "table": a P(k) table the caller supplies


@dataclasses.dataclass(frozen=True)
class ForecastOptions:
    """The modelling choices of a forecast, recorded in every output file.

    noise: kappa noise power, 'galaxy' (sigma^2/nbar, default) or 'cell' (the paper's
    sigma^2 l_p^3; docs/physics.md section 2); kappa_shot: add Xi_4; power: linear P(k),
    'eh' (Eisenstein-Hu), 'camb' (a CAMB table of the cosmology, the ``camb`` extra) or
    'table' (a table the caller passes to :func:`prepare`); shell_width_mpc_h:
    None for the paper's separation shells (j1 at the bin centre, width l_p in Xi_3), else
    the width of contiguous separation shells used for both.
    """

    noise: str = "galaxy"
    kappa_shot: bool = False
    power: str = "eh"
    shell_width_mpc_h: float | None = None

    def __post_init__(self):
        if self.noise not in NOISE_MODELS:
            raise ConfigError(
                f"forecast option 'noise' (--noise) = {self.noise!r}: must be one of {', '.join(NOISE_MODELS)}"
            )
        if not isinstance(self.kappa_shot, bool):
            raise ConfigError(
                f"forecast option 'kappa_shot' (--kappa-shot) = {self.kappa_shot!r}: must be true or false"
            )
        if self.power not in POWER_SPECTRA:
            raise ConfigError(
                f"forecast option 'power' (--power) = {self.power!r}: must be one of {', '.join(POWER_SPECTRA)}"
            )
        w = self.shell_width_mpc_h
        if w is not None:
            if (
                isinstance(w, bool)
                or not isinstance(w, (int, float))
                or not (math.isfinite(w) and w > 0)
            ):
                raise ConfigError(
                    f"forecast option 'shell_width_mpc_h' (--shell-width) = {w!r}: must be a finite number > 0 (Mpc/h)"
                )
            object.__setattr__(self, "shell_width_mpc_h", float(w))

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@pytree_dataclass
class Tables:
    """What the k-integrals are built from besides the cosmology and the binning."""

    kgrid: KGrid
    power_table: PowerTable | None = None
    shell_width_mpc_h: float | None = static_field(default=None)


def as_tables(tables: Tables | KGrid | None) -> Tables | None:
    """``tables`` as :class:`Tables`: a bare k-grid becomes Tables(kgrid); None stays None."""
    return tables if tables is None or isinstance(tables, Tables) else Tables(kgrid=tables)


def kernels(cosmo: Cosmology, z_edges, d_mpc_h, tables: Tables) -> ForecastKernels:
    """:func:`~jaxdipole.dipole.kernels.make_kernels` with the tables of ``tables``."""
    return make_kernels(
        cosmo, z_edges, d_mpc_h, tables.kgrid, tables.power_table, tables.shell_width_mpc_h
    )


@jax.jit
def integrals(cosmo: Cosmology, z_edges, d_mpc_h, tables: Tables) -> ForecastIntegrals:
    """The k-integrals of the signal and covariance (:class:`ForecastIntegrals`) for a
    cosmology and binning; pure and differentiable in ``cosmo`` and ``z_edges``."""
    return integrate_kernels(kernels(cosmo, z_edges, d_mpc_h, tables))


@dataclasses.dataclass(frozen=True)
class Prepared:
    """A survey and cosmology made ready for every downstream stage (concrete, not traced)."""

    survey: Survey
    cosmo: Cosmology
    options: ForecastOptions
    tables: Tables
    numbers: SurveyNumbers
    integ: ForecastIntegrals

    @property
    def z_edges(self) -> jax.Array:
        return jnp.asarray(self.survey.z_edges)

    @property
    def d_mpc_h(self) -> jax.Array:
        return self.integ.d_mpc_h

    def with_survey(self, survey: Survey) -> Prepared:
        """The same cosmology, options and tables for another survey (integrals rebuilt)."""
        return prepare(survey, self.cosmo, self.options, tables=self.tables)


def make_tables(
    cosmo: Cosmology,
    options: ForecastOptions,
    kgrid: KGrid | None = None,
    power_table: PowerTable | None = None,
) -> Tables:
    """The k-grid (default :func:`make_kgrid`) and, for ``power='camb'``, a CAMB table of
    ``cosmo`` unless one is given."""
    if power_table is None and options.power == "camb":
        from jaxdipole.power import camb_power_table

        power_table = camb_power_table(cosmo)
    return Tables(
        kgrid=make_kgrid() if kgrid is None else kgrid,
        power_table=power_table,
        shell_width_mpc_h=options.shell_width_mpc_h,
    )


def prepare(
    survey: Survey,
    cosmo: Cosmology = PLANCK18_PAPER,
    options: ForecastOptions | None = None,
    *,
    tables: Tables | None = None,
    kgrid: KGrid | None = None,
    power_table: PowerTable | None = None,
) -> Prepared:
    """Survey numbers, tables and k-integrals for ``survey`` in ``cosmo``, built once.

    ``tables`` (or ``kgrid`` / ``power_table``) override the defaults the options imply.
    """
    options = ForecastOptions() if options is None else options
    w = options.shell_width_mpc_h
    if w is not None and not survey.l_p_mpc_h <= w <= 2.0 * survey.separations_mpc_h[0]:
        raise ConfigError(
            f"forecast option 'shell_width_mpc_h' (--shell-width) = {w!r}: must be in "
            f"[l_p, 2 d_min] = [{survey.l_p_mpc_h:g}, {2.0 * survey.separations_mpc_h[0]:g}] "
            "Mpc/h (no thinner than a grid cell; a shell about the smallest separation must "
            "not reach d = 0)"
        )
    given = power_table if tables is None else tables.power_table
    if given is not None and options.power == "eh":
        options = dataclasses.replace(options, power="table")
    if options.power == "table" and given is None:
        raise ConfigError(
            "option 'power' = 'table': pass the table (power_table=make_power_table(k, P))"
        )
    if tables is None:
        tables = make_tables(cosmo, options, kgrid, power_table)
    elif tables.shell_width_mpc_h != options.shell_width_mpc_h:
        raise ConfigError(
            f"prepare: tables have shell width {tables.shell_width_mpc_h}, options "
            f"{options.shell_width_mpc_h}"
        )
    numbers = survey_numbers(survey, cosmo)
    integ = integrals(
        cosmo, jnp.asarray(survey.z_edges), jnp.asarray(survey.separations_mpc_h), tables
    )
    return Prepared(
        survey=survey, cosmo=cosmo, options=options, tables=tables, numbers=numbers, integ=integ
    )
