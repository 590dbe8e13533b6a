"""Where a survey comes from: a preset, a config file or a one-region pairing, with a
sigma_kappa file from ``jaxdipole sizes`` or ``jaxdipole kappa`` applied.

Every command that takes one survey resolves it here (the CLI maps the field names its
errors name, ``preset``, ``config``, ``pairing``, ``sigma_kappa`` and ``estimator``, to its
flags). The sigma_kappa file's estimator is not the preset's, so none of what the preset
says of its own estimator is kept (``Survey.kappa_estimator`` and the ESTIMATOR_FIELDS); the
file's response error is its catalogue's, at the survey's area, and the method's verified
floor is added where the checks cover the estimator and the bins
(sizes/sigma_kappa_file.validated_floor).
"""

from __future__ import annotations

import dataclasses

from jaxdipole.cosmology import PLANCK18_PAPER, Cosmology
from jaxdipole.errors import ConfigError
from jaxdipole.survey import ESTIMATOR_FIELDS, PRESETS, Survey, load_config, load_preset

NO_INFORMATION_SIGMA = 1e6  # a bin whose estimator does not respond to kappa: S/N ~ 0 there


@dataclasses.dataclass(frozen=True)
class ResolvedSurvey:
    """A survey, its cosmology and what the caller should tell the user about it.

    Parameters
    ----------
    survey : Survey
    cosmo : Cosmology
        The config's cosmology, or the paper's.
    notes : tuple of str
        One line each (e.g. a bin whose estimator carries no kappa information).
    """

    survey: Survey
    cosmo: Cosmology
    notes: tuple[str, ...] = ()


def kappa_estimator_of(what: str) -> str:
    """The estimator name in read_sigma_kappa's description ('eta1' for an old file)."""
    return what.split("'")[1] if what.startswith("estimator '") else "eta1"


def resolve_survey(
    preset: str | None = None,
    config: str | None = None,
    pairing: str | None = None,
    sigma_kappa: str | None = None,
    estimator: str | None = None,
) -> ResolvedSurvey:
    """The survey of one of ``preset``, ``config`` or ``pairing`` (none: the default preset),
    with the sigma_kappa file ``sigma_kappa`` applied (module docstring).

    Parameters
    ----------
    preset : str or None
        A built-in survey (PRESETS).
    config : str or None
        A TOML survey file (docs/conventions.md).
    pairing : str or None
        A one-region pairing (a built-in name or a TOML file): its sample, imaging noise and
        overlap area.
    sigma_kappa : str or None
        A sigma_kappa.json or kappa.json whose estimator's sigma_kappa_effective per bin
        replaces the survey's (not with ``pairing``).
    estimator : str or None
        With ``sigma_kappa``: which estimator's values of the file (default: the file's);
        with ``pairing``: "optimal" (default) or "optimal-sigma-v".

    Returns
    -------
    ResolvedSurvey
    """
    given = [n for n, v in (("preset", preset), ("config", config), ("pairing", pairing)) if v]
    if len(given) > 1:
        raise ConfigError(
            f"survey: '{given[0]}' and '{given[1]}' both given; choose one", fields=given
        )
    if pairing:
        if sigma_kappa:
            raise ConfigError(
                "survey: 'sigma_kappa' not with 'pairing' (a pairing's sigma_kappa comes from "
                "its sample and imaging)",
                fields=("sigma_kappa", "pairing"),
            )
        return ResolvedSurvey(pairing_survey(pairing, estimator or "optimal"), PLANCK18_PAPER)
    if config:
        survey, cosmo = load_config(config)
    else:
        survey, cosmo = load_preset(preset or PRESETS[0], PLANCK18_PAPER), PLANCK18_PAPER
    if estimator and not sigma_kappa:
        raise ConfigError(
            f"survey: 'estimator' = {estimator!r} needs a 'sigma_kappa' file or a 'pairing'",
            fields=("estimator", "sigma_kappa", "pairing"),
        )
    if not sigma_kappa:
        return ResolvedSurvey(survey, cosmo)
    from jaxdipole.sizes.estimators.sigma_kappa_file import (
        read_redshift_response,
        read_sigma_kappa,
        validated_floor,
    )

    sig, what, dead, frac = read_sigma_kappa(sigma_kappa, survey.z_edges, estimator)
    notes = tuple(
        f"z bin {i}: the estimator's response is below 3 times its error, so it carries no "
        f"kappa information (sigma_kappa set to {NO_INFORMATION_SIGMA:g})"
        for i in dead
    )
    sig = [NO_INFORMATION_SIGMA if i in dead else float(s) for i, s in enumerate(sig)]
    own = {name: None for name in ESTIMATOR_FIELDS}
    name = kappa_estimator_of(what)
    own.update(
        kappa_estimator=name,
        response_error_frac=None if frac is None else tuple(frac),
        response_floor_frac=None if frac is None else validated_floor(name, survey.z_edges),
        redshift_response=read_redshift_response(sigma_kappa),
    )
    survey = survey.replace(
        sigma_kappa=tuple(sig),
        **own,
        description=f"{survey.description} sigma_kappa from {sigma_kappa}: {what}",
    )
    return ResolvedSurvey(survey, cosmo, notes)


def pairing_survey(name: str, estimator: str) -> Survey:
    """The survey of a one-region pairing, with the shipped measured-noise table.

    Parameters
    ----------
    name : str
        A built-in pairing or a pairing TOML file, of one region.
    estimator : str
        The likelihood estimator of the sample's intrinsic noise (compare/samples.py).

    Returns
    -------
    Survey
    """
    from jaxdipole.compare.pairings import load_pairing, region_survey, shipped_noise_table

    pairing = load_pairing(name)
    if len(pairing.regions) != 1:
        raise ConfigError(
            f"survey: 'pairing' = {name!r} has {len(pairing.regions)} regions "
            f"({', '.join(r.imaging for r in pairing.regions)}); forecast, fisher and optimise "
            "take one survey, compare combines regions",
            fields=("pairing",),
        )
    survey, _ = region_survey(
        pairing, pairing.regions[0], estimator, PLANCK18_PAPER, shipped_noise_table()
    )
    return survey
