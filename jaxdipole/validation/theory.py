"""Theory for each validation case, the comparison with the simulations, and the verdict.

Theory comes two ways (docs/validation.md):
- continuum: the forecast itself (signal.py, covariance.py), with the box volume as V and
  Xi_4 included (the simulated Delta carries shot noise and kappa carries signal);
- lattice: lattice.py, the same Gaussian expressions on the box's own modes and lags.
Continuum vs lattice is the grid (cell-window) effect; simulation vs lattice tests the
estimator and the noise models free of it.

Kappa noise per cell for each treatment (lam = nbar l_p^3, the mean count per cell):
    'cell'         sigma^2                      (the paper's N_kappa = sigma^2 l_p^3)
    'galaxy'       sigma^2 / lam                (N_kappa = sigma^2 / nbar)
    'galaxy_mean'  sigma^2 E[1/N; N >= 1] / (1 - e^-lam)^2   (cell means, empty cells 0,
                   divided by the occupied fraction; N ~ Poisson(lam))
"""

from __future__ import annotations

import dataclasses
import math

import jax
import numpy as np

from jaxdipole.dipole.covariance import covariance_terms
from jaxdipole.dipole.prepare import Prepared
from jaxdipole.dipole.signal import xi_dipole
from jaxdipole.errors import ConfigError
from jaxdipole.validation.lattice import (
    lattice_covariance,
    lattice_mean,
    lattice_spectra,
    mode_multiplicity,
)

NOISE_PREDICTIONS = ("cell", "galaxy", "galaxy_mean")
# Which measurement each prediction is meant for (the cell model is also tested on galaxies).
TREATMENTS = {"cell": "cell", "galaxy_sum": "galaxy", "galaxy_mean": "galaxy_mean"}


def mean_count_noise(lam: float) -> float:
    """E[1/N; N >= 1] / P(N >= 1)^2 for N ~ Poisson(lam): per-cell variance / sigma^2 of
    the occupied-fraction-corrected cell mean."""
    n = np.arange(1, int(lam + 20 * math.sqrt(lam) + 60))  # the pmf beyond is < 1e-80
    log_pmf = n * math.log(lam) - lam - np.array([math.lgamma(k + 1.0) for k in n])
    return float(np.sum(np.exp(log_pmf) / n)) / (1.0 - math.exp(-lam)) ** 2


def kappa_noise_per_cell(model: str, sigma: float, lam: float) -> float:
    if model == "cell":
        return sigma**2
    if model == "galaxy":
        return sigma**2 / lam
    if model == "galaxy_mean":
        return sigma**2 * mean_count_noise(lam)
    raise ConfigError(f"noise prediction {model!r}: must be one of {', '.join(NOISE_PREDICTIONS)}")


def case_theory(prep: Prepared, bin_index, box, lp, params, bins) -> dict:
    """Continuum and lattice mean and covariances of one case, as NumPy arrays (``prep``:
    the survey prepared at the separations of ``bins``)."""
    d = np.asarray(bins.d_mpc_h)
    if not np.allclose(np.asarray(prep.d_mpc_h), d, rtol=1e-12):
        raise ConfigError(
            f"validation: survey separations {np.asarray(prep.d_mpc_h).tolist()} differ from the "
            f"estimator's bins {d.tolist()}"
        )
    numbers, integ = prep.numbers, prep.integ
    area = box.volume_mpc3_h3 / float(integ.vol_per_deg2_mpc3_h3[bin_index])
    lam = float(params.nbar_h3_mpc3) * box.l_p_mpc_h**3
    sigma = float(params.sigma_kappa)
    out = {"xi_cont": np.asarray(xi_dipole(numbers, integ))[bin_index]}
    for model in ("cell", "galaxy"):
        nums = dataclasses.replace(numbers, area_deg2=jax.numpy.asarray(area))
        t = covariance_terms(nums, integ, model)
        out[f"cov_cont_{model}"] = np.asarray(t.total(kappa_shot=True))[bin_index]
        out[f"noise_cont_{model}"] = np.asarray(t.xi2 + t.xi3)[bin_index]
    shot = 1.0 / lam
    s_dd, s_kk0, g = lattice_spectra(box, lp, params, 0.0, shot)
    out["xi_lat"] = lattice_mean(box, bins, g)
    nonzero = np.asarray(lp.p_mpc3_h3) > 0
    for model in NOISE_PREDICTIONS:
        noise = kappa_noise_per_cell(model, sigma, lam)
        out[f"cov_lat_{model}"] = lattice_covariance(box, bins, s_dd, s_kk0 + noise * nonzero, g)
        out[f"noise_lat_{model}"] = lattice_covariance(box, bins, s_dd, noise * nonzero, 0.0 * g)
    out["cov_lat_signal"] = lattice_covariance(box, bins, s_dd - shot * nonzero, s_kk0, g)
    out["sigma_delta_cell"] = float(
        np.sqrt(np.sum((s_dd - shot * nonzero) * mode_multiplicity(box)) / box.n_cells)
    )
    out["norm_paper_over_counted"] = np.asarray(bins.norm_paper) / np.asarray(bins.norm_counted)
    return out


def correlation(c):
    """The correlation matrix of a covariance matrix."""
    s = np.sqrt(np.diag(c))
    return c / np.outer(s, s)


def chi2_mean(samples, theory):
    """chi^2 of the sample mean against ``theory`` with the Hartlap-corrected sample
    covariance of the mean; returns (chi2, dof, p-value).

    The p-value is Hotelling's: with the covariance estimated from the same n samples,
    T^2 = chi2 / hartlap has (n - k) T^2 / (k (n - 1)) ~ F(k, n - k), wider than chi^2_k.
    """
    n, k = samples.shape
    cov = np.cov(samples, rowvar=False) / n
    hartlap = (n - k - 2) / (n - 1)
    r = samples.mean(axis=0) - theory
    chi2 = float(hartlap * r @ np.linalg.solve(cov, r))
    f_stat = chi2 / hartlap * (n - k) / (k * (n - 1))
    d1, d2 = k, n - k
    p = float(jax.scipy.special.betainc(d2 / 2.0, d1 / 2.0, d2 / (d2 + d1 * f_stat)))
    return chi2, k, p


def amplitude_fit(samples, template):
    """Best-fit A in mean = A template (sample covariance of the mean), and its error."""
    n = samples.shape[0]
    cinv_t = np.linalg.solve(np.cov(samples, rowvar=False) / n, template)
    fisher = float(template @ cinv_t)
    return float(samples.mean(axis=0) @ cinv_t) / fisher, 1.0 / np.sqrt(fisher)


def clipping_factor(sigma_delta: float) -> float:
    """Mean-dipole scaling of 'clustered' counts, N ~ Poisson(Nbar max(1 + Delta, 0)).

    For Gaussian (Delta, kappa), E[g(Delta) kappa] = E[g'(Delta)] E[Delta kappa] (Price's
    theorem), so clipping scales the cross-correlation by P(Delta > -1) = Phi(1/sigma), and
    normalising by the realised mean count divides by E[(1 + Delta)_+]
    = Phi(1/sigma) + sigma phi(1/sigma). Exact for the Delta_obs kappa pair when the two
    cells' densities are uncorrelated; cells 10 Mpc/h apart are weakly correlated.
    """
    x = 1.0 / sigma_delta
    cdf = 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))
    pdf = math.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)
    return cdf / (cdf + sigma_delta * pdf)


def variance_ratio(samples, model_cov, n_boot=400, seed=0):
    """Per-d ratio var_sim / diag(model), and its mean over d with a bootstrap error."""
    diag = np.diag(model_cov)
    per_d = samples.var(axis=0, ddof=1) / diag
    rng = np.random.default_rng(seed)
    n = samples.shape[0]
    boots = [
        np.mean(samples[rng.integers(0, n, n)].var(axis=0, ddof=1) / diag) for _ in range(n_boot)
    ]
    return per_d, float(per_d.mean()), float(np.std(boots))


def compare_case(sims: dict, theory: dict) -> dict:
    """The numbers of the verdict for one case (dict of floats and per-d lists)."""
    n = sims["signal"].shape[0]
    res = {"n_realisations": n, "mean": {}, "noise_variance": {}, "total_variance": {}}
    for name in ("signal", "cell", "galaxy_sum", "galaxy_mean"):
        chi2, dof, p = chi2_mean(sims[name], theory["xi_lat"])
        chi2_c, _, p_c = chi2_mean(sims[name], theory["xi_cont"])
        amp, amp_err = amplitude_fit(sims[name], theory["xi_lat"])
        res["mean"][name] = {
            "chi2_lattice": chi2,
            "dof": dof,
            "p_lattice": p,
            "chi2_continuum": chi2_c,
            "p_continuum": p_c,
            "amplitude": amp,
            "amplitude_err": amp_err,
        }
    per_d, m, e = variance_ratio(sims["signal"], theory["cov_lat_signal"])
    res["total_variance"]["signal"] = {
        "lattice_signal": {"per_d": per_d.tolist(), "mean": m, "err": e}
    }
    for name in TREATMENTS:
        res["noise_variance"][name] = {}
        res["total_variance"][name] = {}
        for model in NOISE_PREDICTIONS:
            per_d, m, e = variance_ratio(sims[f"{name}_noise"], theory[f"noise_lat_{model}"])
            res["noise_variance"][name][model] = {"per_d": per_d.tolist(), "mean": m, "err": e}
            per_d, m, e = variance_ratio(sims[name], theory[f"cov_lat_{model}"])
            res["total_variance"][name][model] = {"per_d": per_d.tolist(), "mean": m, "err": e}
        for model in ("cell", "galaxy"):
            per_d, m, e = variance_ratio(sims[name], theory[f"cov_cont_{model}"])
            res["total_variance"][name][f"continuum_{model}"] = {
                "per_d": per_d.tolist(),
                "mean": m,
                "err": e,
            }
    n_d = sims["signal"].shape[1]
    off = ~np.eye(n_d, dtype=bool)
    for name, model in (("galaxy_sum", "galaxy"), ("cell", "cell")):
        diff = correlation(np.cov(sims[name], rowvar=False)) - correlation(
            theory[f"cov_lat_{model}"]
        )
        # a sample correlation's error is ~ (1 - rho^2) / sqrt(n): 1/sqrt(n) bounds it
        res[f"correlation_rms_offdiag_{name}"] = {
            "rms": float(np.sqrt(np.mean(diff[off] ** 2))),
            "expected_max": 1 / np.sqrt(n),
        }
    res["sigma_delta_cell"] = theory["sigma_delta_cell"]
    res["clipping_factor"] = clipping_factor(theory["sigma_delta_cell"])
    res["grid"] = {
        "xi_lattice_over_continuum": (theory["xi_lat"] / theory["xi_cont"]).tolist(),
        "norm_paper_over_counted": theory["norm_paper_over_counted"].tolist(),
        **{
            f"diag_lattice_over_continuum_{m}": (
                np.diag(theory[f"cov_lat_{m}"]) / np.diag(theory[f"cov_cont_{m}"])
            ).tolist()
            for m in ("cell", "galaxy")
        },
    }
    return res


def verdict_lines(
    case_rows: list[dict], counts: str = "unclustered", tol: float = 0.10
) -> list[str]:
    """Plain statements: which kappa noise model the galaxy simulations support, per case."""
    if counts != "unclustered":
        return [
            "no noise-model verdict from 'clustered' counts: clipping 1 + Delta at 0 changes the Delta spectrum and "
            "the mean dipole, so no Gaussian covariance applies; the verdict uses 'unclustered' counts"
        ]
    lines = []
    for row in case_rows:
        nv = row["result"]["noise_variance"]["galaxy_sum"]
        g, c = nv["galaxy"], nv["cell"]
        ok = [
            m
            for m, v in (("galaxy", g), ("cell", c))
            if abs(v["mean"] - 1) <= max(tol, 2 * v["err"])
        ]
        which = " and ".join(ok) if ok else "neither"
        lines.append(
            f"z = {row['z_mid']:.2f}, nbar l_p^3 = {row['nbar_lp3']:.3f}: Poisson galaxies (kappa summed per cell) have a "
            f"kappa-noise variance {g['mean']:.3f} +- {g['err']:.3f} x the galaxy model's and {c['mean']:.2f} +- {c['err']:.2f} "
            f"x the cell model's -> supported: {which} (tolerance {tol:.0%})."
        )
    return lines
