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
import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole._memo import Memo
from jaxdipole._pytree import pytree_dataclass, static_field
from jaxdipole._stored import stored_jit
from jaxdipole.cosmology import PLANCK18_PAPER, Cosmology, comoving_distance_mpc_h
from jaxdipole.dipole.environment import EnvironmentIntegrals, environment_integrals
from jaxdipole.dipole.kernels import (
    ForecastIntegrals,
    ForecastKernels,
    integrate_kernels,
    make_kernels,
)
from jaxdipole.dipole.options import ForecastOptions
from jaxdipole.dipole.quadrature import KGrid, Separations, make_kgrid, make_separations
from jaxdipole.errors import ConfigError, check_type
from jaxdipole.power import (
    PowerEmulator,
    PowerTable,
    check_emulator_range,
    load_power_emulator,
)
from jaxdipole.spectra import check_velocity_fit_range
from jaxdipole.survey import Survey, SurveyNumbers, survey_numbers


@pytree_dataclass
class Tables:
    """What the k-integrals are built from besides the cosmology and the binning (an
    explicit input, never module state).

    Parameters
    ----------
    kgrid : KGrid
        The k-grid of every integral (dipole/kgrid.py).
    power_table : PowerTable or PowerEmulator or None
        A linear P(k) table or the CAMB-correction emulator (None: Eisenstein-Hu).
    fog_sigma_v_mpc_h : jax.Array or float
        The fingers-of-god velocity dispersion in Mpc/h; a leaf, so the forecast is
        differentiable in it.
    shell_width_mpc_h : float or None
        The separation shells' width in Mpc/h (None: the paper's convention); static.
    spectra : str
        The spectra P_dd, P_dt, P_tt (spectra.py); static.
    fog : str
        The fingers-of-god model (fog.py); static.
    depth : {"slab", "infinite"}
        The radial pair-count window; static.
    sky : {"flat", "full"}
        The line-of-sight geometry; static.
    """

    kgrid: KGrid
    power_table: PowerTable | PowerEmulator | None = None
    fog_sigma_v_mpc_h: jax.Array | float = 0.0
    shell_width_mpc_h: float | None = static_field(default=None)
    spectra: str = static_field(default="linear")
    fog: str = static_field(default="gaussian")
    depth: str = static_field(default="slab")
    sky: str = static_field(default="flat")


# the options the Tables carry as static fields, under the same names
_STATIC_CHOICES = ("shell_width_mpc_h", "spectra", "fog", "depth", "sky")


def _static_choices(options: ForecastOptions) -> dict:
    """The options the Tables carry as static fields, by name."""
    flat = options.as_dict()
    return {name: flat[name] for name in _STATIC_CHOICES}


def as_tables(tables: Tables | KGrid | None) -> Tables | None:
    """``tables`` as :class:`Tables`: a bare k-grid becomes Tables(kgrid); None stays None."""
    return tables if tables is None or isinstance(tables, Tables) else Tables(kgrid=tables)


def kernels(cosmo: Cosmology, z_edges, d_mpc_h, tables: Tables) -> ForecastKernels:
    """:func:`~jaxdipole.dipole.kernels.make_kernels` with the tables of ``tables``."""
    return make_kernels(
        cosmo,
        z_edges,
        d_mpc_h,
        tables.kgrid,
        tables.power_table,
        tables.shell_width_mpc_h,
        tables.spectra,
        tables.fog,
        tables.fog_sigma_v_mpc_h,
        tables.depth,
        tables.sky,
    )


@stored_jit
def integrals(cosmo: Cosmology, z_edges, d_mpc_h, tables: Tables) -> ForecastIntegrals:
    """The k-integrals of the signal and covariance (:class:`ForecastIntegrals`) for a
    cosmology and binning; pure and differentiable in ``cosmo`` and ``z_edges``.
    ``d_mpc_h``: the separations or, faster, their :func:`separations` (Bessel tables)."""
    return integrate_kernels(kernels(cosmo, z_edges, d_mpc_h, tables))


@stored_jit(static_argnames=("environment",))
def _integrals_of(cosmo, z_edges, seps: Separations, tables: Tables, environment: bool):
    kern = kernels(cosmo, z_edges, seps, tables)
    env = None
    if environment:
        z_mid = 0.5 * (z_edges[1:] + z_edges[:-1])
        env = environment_integrals(kern, cosmo, z_mid)
    return integrate_kernels(kern), env


@functools.lru_cache(maxsize=1)
def default_kgrid() -> KGrid:
    """:func:`~jaxdipole.dipole.quadrature.make_kgrid` with its defaults, built once."""
    return make_kgrid()


# What depends only on the separations, or only on the cosmology, binning and tables, is
# built once per distinct value (_memo.py: keyed by value, nothing traced kept), so that a
# new survey with the same binning skips it (benchmarks/bench_startup.py).
_SEPARATIONS = Memo(
    lambda kgrid, d, width: make_separations(kgrid, d, width, orders=(0, 1, 2, 3)), size=8
)


def separations(tables: Tables, d_mpc_h) -> Separations:
    """The Bessel tables j_0..j_3 of ``d_mpc_h`` on the tables' k-grid and shells, built
    once per distinct (k-grid, separations, shell width) in a process."""
    d = np.asarray(d_mpc_h, dtype=float)
    return _SEPARATIONS(tables.kgrid, d, tables.shell_width_mpc_h)


def _build_integrals(cosmo, z_edges, d_mpc_h, tables, environment):
    seps = separations(tables, d_mpc_h)
    return _integrals_of(cosmo, np.asarray(z_edges, dtype=float), seps, tables, environment)


_INTEGRALS = Memo(_build_integrals, size=16)


def prepared_integrals(
    cosmo: Cosmology, z_edges, d_mpc_h, tables: Tables, environment: bool = False
) -> tuple[ForecastIntegrals, EnvironmentIntegrals | None]:
    """The :class:`ForecastIntegrals` and, with ``environment``, the kappa estimator's
    :class:`~jaxdipole.dipole.environment.EnvironmentIntegrals`, for concrete inputs: one
    compiled call, made once per distinct (cosmology, z_edges, separations, tables) in a
    process (the Bessel tables once per separations)."""
    return _INTEGRALS(
        cosmo,
        np.asarray(z_edges, dtype=float),
        np.asarray(d_mpc_h, dtype=float),
        tables,
        bool(environment),
    )


def clear_caches() -> None:
    """Forget the memoised Bessel tables and integrals (tests; memory)."""
    _SEPARATIONS.clear()
    _INTEGRALS.clear()


@dataclasses.dataclass(frozen=True)
class Prepared:
    """A survey and cosmology made ready for every downstream stage (concrete, not traced).

    Parameters
    ----------
    survey : Survey
    cosmo : Cosmology
    options : ForecastOptions
    tables : Tables
        The k-grid and spectra the integrals were built from.
    numbers : SurveyNumbers
        The survey's numbers per bin in ``cosmo`` (f from the cosmology).
    integ : ForecastIntegrals
        The k-integrals and geometry per bin (dipole/kernels.py).
    environment_integrals : EnvironmentIntegrals or None
        The environment-bias integrals, where the survey gives b_kappa / b and they were
        built (else computed on first use).
    """

    survey: Survey
    cosmo: Cosmology
    options: ForecastOptions
    tables: Tables
    numbers: SurveyNumbers
    integ: ForecastIntegrals
    environment_integrals: EnvironmentIntegrals | None = None

    @property
    def z_edges(self) -> jax.Array:
        """The survey's redshift bin edges, [n_bins + 1]."""
        return jnp.asarray(self.survey.z_edges)

    @property
    def d_mpc_h(self) -> jax.Array:
        """The separations in Mpc/h, [n_d]."""
        return self.integ.d_mpc_h

    def with_survey(self, survey: Survey) -> Prepared:
        """The same cosmology, options and tables for another survey (integrals rebuilt).

        Parameters
        ----------
        survey : Survey

        Returns
        -------
        Prepared
        """
        return prepare(survey, self.cosmo, self.options, tables=self.tables)


def make_tables(
    cosmo: Cosmology,
    options: ForecastOptions,
    kgrid: KGrid | None = None,
    power_table: PowerTable | None = None,
) -> Tables:
    """The k-grid (default :func:`make_kgrid`) and, for ``power='camb'``, a CAMB table of
    ``cosmo`` unless one is given; for 'camb-emu' the shipped CAMB correction."""
    if power_table is None and options.power == "camb":
        from jaxdipole.power import camb_power_table

        power_table = camb_power_table(cosmo)
    if power_table is None and options.power == "camb-emu":
        power_table = load_power_emulator()
    return Tables(
        kgrid=default_kgrid() if kgrid is None else kgrid,
        power_table=power_table,
        fog_sigma_v_mpc_h=options.nonlinear.fog_sigma_v_mpc_h,
        **_static_choices(options),
    )


def resolve_shells(options: ForecastOptions, survey: Survey) -> ForecastOptions:
    """The options with the contiguous shells' width filled in (the separation spacing),
    or refused where the separations are not evenly spaced or the width does not fit."""
    if options.shells == "paper":
        return options
    d = list(survey.separations_mpc_h)
    w = options.shell_width_mpc_h
    if w is None:
        if len(d) < 2:
            raise ConfigError(
                f"survey field 'separations_mpc_h' = {d!r}: contiguous shells (the default) need "
                "two or more separations to set their width; give 'shell_width_mpc_h' or "
                "'shells' 'paper'",
                fields=("shell_width_mpc_h", "shells"),
            )
        steps = [b - a for a, b in zip(d[:-1], d[1:])]
        if max(steps) - min(steps) > 1e-9 * max(steps):
            raise ConfigError(
                f"survey field 'separations_mpc_h': spacings {min(steps):g} to {max(steps):g} "
                "Mpc/h are uneven, so contiguous shells (the default) have no single width; give "
                "'shell_width_mpc_h' or 'shells' 'paper'",
                fields=("shell_width_mpc_h", "shells"),
            )
        w = float(steps[0])
    if not survey.l_p_mpc_h <= w <= 2.0 * d[0]:
        raise ConfigError(
            f"forecast option 'shell_width_mpc_h' = {w!r}: must be in "
            f"[l_p, 2 d_min] = [{survey.l_p_mpc_h:g}, {2.0 * d[0]:g}] "
            "Mpc/h (no thinner than a grid cell; a shell about the smallest separation must "
            "not reach d = 0)",
            fields=("shell_width_mpc_h",),
        )
    return dataclasses.replace(options, shell_width_mpc_h=w)


def _footprint_windows(options, cosmo, survey, numbers, integ, tables):
    """The integrals with the footprint's pair-count window (sky/window.py), the
    choice of Xi_1's window (Footprint.xi1_window) and, for
    xi2_window 'shells', Xi_2's kept-shell correction (sky/shell_window.py) at
    the survey's b and f: geometry, held fixed by everything downstream."""
    from jaxdipole.sky.window import footprint_windows

    d_eff = np.asarray(integ.d_eff_mpc_h)
    fp = options.footprint
    window = footprint_windows(fp.name, cosmo, survey.z_edges, d_eff)
    integ = dataclasses.replace(integ, pair_window=jnp.asarray(window), xi1_window=fp.xi1_window)
    if fp.xi2_window != "shells":
        return integ
    from jaxdipole.sky.shell_window import footprint_xi2_corrections

    corr = footprint_xi2_corrections(
        fp.name,
        cosmo,
        survey.z_edges,
        np.asarray(integ.d_mpc_h),
        d_eff,
        integ.shell_width_mpc_h,
        np.asarray(numbers.b),
        np.asarray(numbers.f),
        tables.power_table,
    )
    return dataclasses.replace(integ, xi2_window_correction=jnp.asarray(corr))


def _check_power(cosmo: Cosmology, options: ForecastOptions, tables: Tables) -> None:
    """The P(k) the tables carry is the one the options name (and, for the emulator, the
    cosmology is inside the box it was fitted in)."""
    emulated = isinstance(tables.power_table, PowerEmulator)
    if emulated != (options.power == "camb-emu"):
        carried = type(tables.power_table).__name__ if tables.power_table is not None else "none"
        raise ConfigError(
            f"prepare: option 'power' = {options.power!r} but the tables carry P(k) {carried}"
        )
    if emulated:
        check_emulator_range(cosmo, tables.power_table)


# the full sky's kappa galaxy sits at r2 >= r - d: keep it well away from the observer,
# where 1 - 1/(calH r2) diverges (the default preset reaches d / r = 0.71)
MAX_D_OVER_R_FULL_SKY = 0.9


def _check_wide_angles(cosmo: Cosmology, survey: Survey, z_nodes: int) -> None:
    """The largest separation against MAX_D_OVER_R_FULL_SKY r at the nearest centre the
    forecast evaluates: the first bin's, or with ``z_nodes`` > 1 its lowest sub-shell's."""
    z0, z1 = survey.z_edges[0], survey.z_edges[1]
    z = z0 + 0.5 * (z1 - z0) / z_nodes
    r = float(comoving_distance_mpc_h(cosmo, z))
    d = max(survey.separations_mpc_h)
    if d > MAX_D_OVER_R_FULL_SKY * r:
        where = (
            "the first bin's centre"
            if z_nodes == 1
            else f"the centre of the first bin's lowest sub-shell ('z_nodes' {z_nodes}: "
            f"z = {z:.4g})"
        )
        raise ConfigError(
            f"survey field 'separations_mpc_h': the largest, {d:g} Mpc/h, exceeds "
            f"{MAX_D_OVER_R_FULL_SKY} r = {MAX_D_OVER_R_FULL_SKY * r:.0f} Mpc/h at {where}, "
            "where the full-sky kappa galaxy would reach the observer; use smaller "
            "separations" + (", fewer 'z_nodes'" if z_nodes > 1 else "") + " or 'sky' 'flat'",
            fields=("z_nodes", "sky"),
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

    Parameters
    ----------
    survey : Survey
    cosmo : Cosmology
    options : ForecastOptions or None
        The forecast's choices (defaults if None).
    tables : Tables or None
        The k-grid and spectra (else made from the options).
    kgrid : KGrid or None
        The k-grid, when ``tables`` is not given.
    power_table : PowerTable or None
        A linear P(k) table of your own (options.power "table").

    Returns
    -------
    Prepared
        Ready for :func:`run_prepared`, ``run_fisher`` and ``run_optimise``.
    """
    check_type("survey", survey, Survey, "jd.load_preset(name) or jd.survey_from_dict(...)")
    check_type("cosmo", cosmo, Cosmology, "e.g. jd.PLANCK18_PAPER")
    if options is not None:
        check_type("options", options, ForecastOptions)
    options = resolve_shells(ForecastOptions() if options is None else options, survey)
    given = power_table if tables is None else tables.power_table
    if isinstance(given, PowerTable) and options.power in ("eh", "camb-emu"):
        options = dataclasses.replace(options, power="table")
    if options.power == "table" and given is None:
        raise ConfigError(
            "option 'power' = 'table': pass the table (power_table=make_power_table(k, P))"
        )
    if tables is None:
        tables = make_tables(cosmo, options, kgrid, power_table)
    elif (
        any(getattr(tables, name) != v for name, v in _static_choices(options).items())
        or float(tables.fog_sigma_v_mpc_h) != options.nonlinear.fog_sigma_v_mpc_h
    ):
        raise ConfigError(
            f"prepare: tables (shell width {tables.shell_width_mpc_h}, spectra {tables.spectra}, "
            f"fog {tables.fog} {float(tables.fog_sigma_v_mpc_h)}, depth {tables.depth}, sky "
            f"{tables.sky}) do not "
            f"match the options {options}"
        )
    _check_power(cosmo, options, tables)
    check_velocity_fit_range(options.nonlinear.spectra, cosmo, survey.z_edges)
    if options.sky == "full":
        _check_wide_angles(cosmo, survey, options.z_nodes)
    if options.footprint is not None:
        from jaxdipole.sky.window import footprint_mask_area_deg2

        area = footprint_mask_area_deg2(options.footprint.name)
        seen = f"through footprint {options.footprint.name} ({area:,.0f} deg^2)"
        text = survey.description
        if seen not in text:  # a survey prepared again (Prepared.with_survey) keeps one
            text = f"{text}; {seen}" if text else seen
        survey = survey.replace(area_deg2=area, description=text)
    numbers = survey_numbers(survey, cosmo, velocity=options.doppler_response == "velocity")
    integ, env = prepared_integrals(
        cosmo,
        survey.z_edges,
        survey.separations_mpc_h,
        tables,
        environment=survey.b_kappa_over_b is not None,
    )
    if options.footprint is not None:
        integ = _footprint_windows(options, cosmo, survey, numbers, integ, tables)
    return Prepared(
        survey=survey,
        cosmo=cosmo,
        options=options,
        tables=tables,
        numbers=numbers,
        integ=integ,
        environment_integrals=env,
    )
