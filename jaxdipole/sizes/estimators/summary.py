"""What the size stage hands the forecast: per kappa estimator and redshift bin, the
response to magnification, its error, sigma_kappa_total and sigma_kappa_effective
(= total / abs(response)), and the default estimator (docs/physics.md section 5).
``jaxdipole sizes`` writes it into sigma_kappa.json; ``--sigma-kappa FILE`` reads it back
(sizes/estimators/sigma_kappa_file.py)."""

from __future__ import annotations

import math

import numpy as np

from jaxdipole.errors import ConfigError
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.catalogue import BGS_BRIGHT
from jaxdipole.sizes.estimators.calibrated import ESTIMATORS
from jaxdipole.sizes.estimators.calibration import DEFAULT_STEPS as DATA_STEPS
from jaxdipole.sizes.estimators.response import injection_response, model_response
from jaxdipole.sizes.estimators.sigma_kappa_file import is_informative

RESPONSE_METHODS = ("auto", "data", "model", "injection", "none")
QUADRATURE_ERROR = (
    3e-3  # the model responses' quadrature convergence (tests/sizes/test_response.py)
)


def estimator_summary(
    z_edges,
    sigma_paper_total,
    sigma_measured,
    method: str,
    is_mock: bool,
    deep_catalogue=None,
    m_lim: float = BGS_BRIGHT["r_max"],
    kappa: float = 0.02,
    n_boot: int = 40,
    seed: int = 0,
    cosmo=None,
) -> dict:
    """Per estimator and bin: response, its error, sigma_kappa_total and sigma_kappa_effective
    (= total / abs(response)), with how the response was obtained; and the default estimator.

    ``method``: 'data' (every estimator's response from the observed catalogue
    ``deep_catalogue`` alone, sizes/estimators/calibration.py: :func:`data_summary`), 'model' (the
    galaxy model; the built-in mock only), 'injection' (needs ``deep_catalogue`` reaching
    past the flux limit), 'none', or 'auto' (model for the mock, data for a catalogue). With a
    deep enough ``deep_catalogue`` the ``invariant`` and (where it carries sigma_v)
    ``fundamental-plane`` estimators are measured by injection, their scatter on its
    unlensed selection; for the mock, ``optimal`` and ``optimal-photometric`` come from the
    galaxy model's information. Each estimator's total adds ``sigma_measured`` (the image
    pipeline's) in quadrature. A bin whose abs(response) is below 3 times its error
    carries no kappa information: its effective sigma is None. The default estimator is
    :func:`best_estimator`'s.
    """
    from jaxdipole.cosmology import PLANCK18_PAPER
    from jaxdipole.galaxies.mock import load_mock_params
    from jaxdipole.sizes.estimators.optimal import information_per_bin

    if method not in RESPONSE_METHODS:
        raise ConfigError(
            f"sizes response = {method!r}: must be one of {', '.join(RESPONSE_METHODS)}"
        )
    cosmo = PLANCK18_PAPER if cosmo is None else cosmo
    z_edges = np.asarray(z_edges, dtype=float)
    shift = 2.5 * math.log10(1 + 2 * kappa)
    deep_enough = deep_catalogue is not None and float(np.max(deep_catalogue.mag_r)) > m_lim + shift
    if method == "auto":
        method = "model" if is_mock else "data"
    if method == "data":
        if deep_catalogue is None:
            raise ConfigError("sizes response 'data': needs the catalogue")
        return data_summary(
            z_edges, sigma_paper_total, sigma_measured, deep_catalogue, m_lim, n_boot, seed
        )
    if method == "model" and not is_mock:
        raise ConfigError(
            "sizes response 'model': the galaxy model describes the built-in mock only; use "
            "'injection' (a catalogue reaching past the flux limit) or 'none'"
        )
    if method == "injection" and not deep_enough:
        raise ConfigError(
            f"sizes response 'injection': the catalogue must reach past r = {m_lim + shift:.3f} "
            "(the flux limit plus the magnification's shift)"
        )
    n_bins = len(z_edges) - 1
    out = {
        "method": method,
        "kappa_injected": kappa if (deep_enough and method != "none") else None,
        "estimators": {},
    }
    if method == "none":
        out["estimators"]["paper"] = _rows(
            sigma_paper_total,
            np.full(n_bins, np.nan),
            np.full(n_bins, np.nan),
            "not measured (eta = 1 assumed)",
        )
        out["default_estimator"] = "paper"
        return out
    p = sel.model_arrays(load_mock_params()) if is_mock else None  # the mock's own galaxy model
    if method == "model":
        r = model_response(p, cosmo, z_edges, m_lim)
        eta, err, how = r.eta, np.full(n_bins, QUADRATURE_ERROR), "galaxy model, autodiff"
    else:
        r = injection_response(
            deep_catalogue, z_edges, kappa=kappa, r_max=m_lim, n_boot=n_boot, seed=seed
        )
        eta, err, how = r.eta, r.eta_error, f"injection of kappa = +-{kappa:g}, {n_boot} bootstraps"
    out["estimators"]["paper"] = _rows(sigma_paper_total, eta, err, how)
    measured = np.nan_to_num(np.asarray(sigma_measured, dtype=float))
    if deep_enough:
        out["not_measured"] = {}
        for name in ("invariant", "fundamental-plane"):
            if name == "fundamental-plane" and not deep_catalogue.has("sigma_v_km_s"):
                out["not_measured"][name] = "the catalogue has no sigma_v_km_s column"
                continue
            try:
                r = injection_response(
                    deep_catalogue,
                    z_edges,
                    kappa=kappa,
                    r_max=m_lim,
                    estimator=ESTIMATORS[name],
                    n_boot=n_boot,
                    seed=seed,
                )
            except ConfigError as exc:
                out["not_measured"][name] = str(exc)
                continue
            out["estimators"][name] = _rows(
                np.sqrt(r.scatter**2 + measured**2),
                r.eta,
                r.eta_error,
                f"injection of kappa = +-{kappa:g}, {n_boot} bootstraps; scatter of the "
                "unlensed selection of the same catalogue",
            )
    if is_mock:
        for name, with_sv in (("optimal", False), ("optimal-sigma-v", True)):
            f, _, _ = (
                np.asarray(a)
                for a in information_per_bin(p, cosmo, z_edges, m_lim, with_sigma_v=with_sv)
            )
            out["estimators"][name] = _rows(
                np.sqrt(1.0 / f + measured**2),
                np.ones(n_bins),
                np.full(n_bins, QUADRATURE_ERROR),
                "unit by construction (score / <F>); sigma from the model's <F>"
                + (", with every early type's sigma_v" if with_sv else ""),
            )
    out["default_estimator"] = best_estimator(out["estimators"])
    return out


def data_summary(
    z_edges, sigma_paper_total, sigma_measured, catalogue, m_lim, n_boot=40, seed=0
) -> dict:
    """:func:`estimator_summary`'s table with every response measured from ``catalogue``
    itself (one-sided de-magnification of its selection, the calibration held fixed:
    sizes/estimators/calibration.py), for paper, invariant, fundamental-plane (where the catalogue
    has sigma_v) and learned (its population fitted to the same selection). The paper
    estimator's scatter is the stage's (``sigma_paper_total``); the others' is that of
    their kappa_hat on the selection, with ``sigma_measured`` in quadrature. An estimator
    that cannot be calibrated on the catalogue is listed in ``not_measured`` with why."""
    from jaxdipole.sizes.estimators.calibration import data_response
    from jaxdipole.sizes.estimators.learned import learned_estimator
    from jaxdipole.sizes.estimators.response import selected_mask

    z_edges = np.asarray(z_edges, dtype=float)
    measured = np.nan_to_num(np.asarray(sigma_measured, dtype=float))
    base = catalogue.take(selected_mask(catalogue, z_edges, m_lim))
    out = {"method": "data", "kappa_injected": None, "estimators": {}, "not_measured": {}}
    candidates = {
        "paper": ESTIMATORS["paper"],
        "invariant": ESTIMATORS["invariant"],
        "fundamental-plane": ESTIMATORS["fundamental-plane"],
        "learned": learned_estimator(m_lim=m_lim, seed=seed),
    }
    for name, est in candidates.items():
        if name == "fundamental-plane" and not base.has("sigma_v_km_s"):
            out["not_measured"][name] = "the catalogue has no sigma_v_km_s column"
            continue
        try:
            calib = est.calibrate(base, z_edges)
            r = data_response(
                base, z_edges, est, r_max=m_lim, n_boot=n_boot, seed=seed, calib=calib
            )
        except ConfigError as exc:
            out["not_measured"][name] = str(exc)
            continue
        total = (
            np.asarray(sigma_paper_total, dtype=float)
            if name == "paper"
            else np.sqrt(r.scatter**2 + measured**2)
        )
        out["estimators"][name] = _rows(
            total,
            r.eta,
            r.eta_error,
            "data: one-sided de-magnification of the catalogue's own selection by "
            f"{', '.join(f'{k:g}' for k in DATA_STEPS)}, calibration fixed, {n_boot} bootstraps",
        )
    if not out["estimators"]:
        raise ConfigError(
            f"sizes response 'data': no estimator could be calibrated ({out['not_measured']})"
        )
    out["default_estimator"] = best_estimator(out["estimators"])
    return out


# Estimators that need a velocity dispersion for every early type: DESI measures them only
# in its peculiar-velocity survey, at z ~ 0.05-0.15 and a much lower density than BGS (Ye et
# al. 2025, Section 3.1), so these are upper bounds and never the default.
NEEDS_SIGMA_V = ("fundamental-plane", "optimal-sigma-v")


def best_estimator(estimators: dict) -> str:
    """Of the estimators a DESI x LSST analysis can run on every galaxy (not NEEDS_SIGMA_V),
    the one with the most kappa information, sum over bins of 1 / sigma_kappa_effective^2
    (bins without information add nothing)."""

    def information(rows):
        return sum(
            1.0 / r["sigma_kappa_effective"] ** 2
            for r in rows
            if r["informative"] and r["sigma_kappa_effective"]
        )

    runnable = [name for name in estimators if name not in NEEDS_SIGMA_V]
    return max(runnable, key=lambda name: information(estimators[name]))


def _rows(total, eta, err, how) -> list[dict]:
    rows = []
    for t, e, de in zip(np.asarray(total, float), np.asarray(eta, float), np.asarray(err, float)):
        measured = np.isfinite(e)
        informative = (not measured) or bool(is_informative(e, de))
        eff = (t / abs(e)) if measured and informative else (t if not measured else None)
        rows.append(
            {
                "response": float(e) if measured else None,
                "response_error": float(de) if measured else None,
                "sigma_kappa_total": float(t),
                "sigma_kappa_effective": None if eff is None else float(eff),
                "informative": bool(informative),
                "response_from": how,
            }
        )
    return rows
