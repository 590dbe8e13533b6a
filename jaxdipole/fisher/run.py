"""`jaxdipole fisher`: errors on f per bin and on gamma for the dipole, the clustering
multipoles and both, from one :class:`~jaxdipole.dipole.prepare.Prepared` survey."""

from __future__ import annotations

import numpy as np

from jaxdipole.constants import PRIOR_FRAC_MAX, PRIOR_FRAC_MIN
from jaxdipole.dipole.prepare import Prepared
from jaxdipole.errors import ConfigError, check_type
from jaxdipole.fisher.matrix import (
    PROBES,
    FisherSetup,
    add_priors,
    clustering_integrals,
    fiducial_values,
    fisher_per_bin,
    invert_fisher,
    parameter_names,
)


def check_b_prior(b_prior_frac: float, where: str = "") -> None:
    """The fractional prior on b must be a finite number in [PRIOR_FRAC_MIN, PRIOR_FRAC_MAX]
    (``where``: whose option it is, e.g. "optimise")."""
    if not (np.isfinite(b_prior_frac) and PRIOR_FRAC_MIN <= b_prior_frac <= PRIOR_FRAC_MAX):
        raise ConfigError(
            f"{where + ' ' if where else ''}'b_prior_frac' = {b_prior_frac!r}: must be a finite "
            f"fraction in [{PRIOR_FRAC_MIN!r}, {PRIOR_FRAC_MAX!r}] (of b)",
            fields=("b_prior_frac",),
        )


def run_fisher(
    prep: Prepared,
    b_prior_frac: float = 0.1,
    cross: bool = True,
    cov_term: bool = False,
    growths: tuple[str, ...] = ("f", "gamma"),
    probes: tuple[str, ...] = PROBES,
    d_min_dipole_mpc_h: float | None = None,
    d_min_clustering_mpc_h: float | None = None,
    response_calibration: bool = True,
) -> dict:
    """Fisher matrices and errors for the 'f' (f_i, b_i) and 'gamma' (gamma, b_i) sets
    (``growths``) of each of ``probes`` (default: dipole, clustering, both).

    The noise model, Xi_4, spectra and separation shells are ``prep.options``; each probe
    uses the separations at or above its own cut (``d_min_*``, None: all). The b prior
    (width b_prior_frac * b_i) is applied to the dipole alone, which cannot separate f and
    b without it; clustering and the combination are quoted without it.

    With ``response_calibration`` and a survey that carries its kappa response's error
    (``Survey.response_error_frac``), every set with the dipole frees an amplitude A_i per
    bin whose error is non-zero, with a Gaussian prior of the width
    ``Survey.response_prior`` gives at the survey's area (fisher/matrix.py):
    sigma(f) then includes the calibration.

    Parameters
    ----------
    prep : Prepared
        From :func:`prepare` (its options' z_nodes 1, no lensing).
    b_prior_frac : float
        The dipole's Gaussian prior on b_i, as a fraction of b_i.
    cross : bool
        Keep the clustering-dipole cross-covariance in "both".
    cov_term : bool
        Add the covariance's derivative term (fisher/matrix.py; off by default).
    growths : tuple of str
        Among "f" (f_i per bin) and "gamma".
    probes : tuple of str
        Among "dipole", "clustering" and "both".
    d_min_dipole_mpc_h, d_min_clustering_mpc_h : float or None
        Each probe's scale cut in Mpc/h (None: all separations).
    response_calibration : bool
        Free A_i with the survey's response prior (above).

    Returns
    -------
    dict
        The inputs and choices, and per set (``sets["f_dipole"]``, ``sets["gamma_both"]``,
        ...): the parameter ``names``, ``fiducial`` values, ``priors`` (widths), the
        summed Fisher matrix with the priors (``fisher``) and ``fisher_per_bin`` without,
        ``marginal`` and ``conditional`` errors and the ``correlation`` (what ``jaxdipole
        fisher`` writes as fisher.json).
    """
    check_type("prep", prep, Prepared, "jd.prepare(survey, cosmo, options)")
    check_b_prior(b_prior_frac)
    prep.options.refuse_forecast_only("the Fisher matrices")
    survey, cosmo, numbers, integ, tables = (
        prep.survey,
        prep.cosmo,
        prep.numbers,
        prep.integ,
        prep.tables,
    )
    noise, kappa_shot = prep.options.noise, prep.options.kappa_shot
    ci, jl = None, None
    if any(p != "dipole" for p in probes):
        ci, jl = clustering_integrals(cosmo, survey.z_edges, survey.separations_mpc_h, tables)
    z_edges, z_mid = np.asarray(survey.z_edges, dtype=float), np.asarray(survey.z_mid)
    n = survey.n_bins
    # the prior at this survey's area: a footprint's area or a config's
    frac = survey.response_prior if response_calibration else None
    resp_bins = survey.response_prior_bins if response_calibration else ()
    out = {
        "survey": survey.name,
        "kappa_estimator": survey.kappa_estimator,
        "sigma_kappa": list(survey.sigma_kappa),
        # epsilon_z, used with the option doppler_response 'velocity'
        "redshift_response": None
        if survey.redshift_response is None
        else list(survey.redshift_response),
        "noise": noise,
        "forecast_options": prep.options.as_dict(),
        "b_prior_frac": b_prior_frac,
        "cross": cross,
        "cov_term": cov_term,
        "d_min_dipole_mpc_h": d_min_dipole_mpc_h,
        "d_min_clustering_mpc_h": d_min_clustering_mpc_h,
        "response_calibration": {
            "included": bool(resp_bins),
            # the prior's width per bin at this survey's area, and what it is made of
            "response_error_frac": None
            if survey.response_prior is None
            else [float(x) for x in survey.response_prior],
            "response_prior": survey.response_prior_record(),
            "why_not": None
            if resp_bins
            else (
                "switched off ('response_calibration' false)"
                if not response_calibration and survey.response_error_frac is not None
                else "the survey gives no response error (taken as exact)"
            ),
        },
        "sets": {},
    }
    bad = [p for p in probes if p not in PROBES] + [g for g in growths if g not in ("f", "gamma")]
    if bad or not probes or not growths:
        raise ConfigError(
            f"run_fisher: probes {list(probes)}, growths {list(growths)}: probes among "
            f"{', '.join(PROBES)}, growths among f, gamma, at least one of each"
        )
    for growth in growths:
        for probe in probes:
            names = parameter_names(n, growth, response=resp_bins if probe != "clustering" else ())
            theta = fiducial_values(names, cosmo, numbers, z_mid)
            setup = FisherSetup(
                names=names,
                probe=probe,
                noise=noise,
                kappa_shot=kappa_shot,
                cross=cross,
                cov_term=cov_term,
                d_min_dipole_mpc_h=d_min_dipole_mpc_h,
                d_min_clustering_mpc_h=d_min_clustering_mpc_h,
            )
            per_bin = np.asarray(
                fisher_per_bin(
                    np.asarray(theta, dtype=float),
                    setup,
                    cosmo,
                    numbers,
                    z_edges,
                    integ,
                    ci,
                    tables,
                    jl,
                )
            )
            priors = (
                {f"b_{i}": b_prior_frac * float(b) for i, b in enumerate(np.asarray(numbers.b))}
                if probe == "dipole"
                else {}
            )
            if probe != "clustering":
                priors.update({f"A_{i}": float(frac[i]) for i in resp_bins})
            total = add_priors(per_bin.sum(0), names, priors)
            errs = invert_fisher(total, names)
            out["sets"][f"{growth}_{probe}"] = {
                "names": list(names),
                "fiducial": theta.tolist(),
                "priors": priors or {},
                "fisher": total.tolist(),
                "fisher_per_bin": per_bin.tolist(),
                "marginal": errs.marginal.tolist(),
                "conditional": errs.conditional.tolist(),
                "correlation": errs.correlation.tolist(),
            }
    return out
