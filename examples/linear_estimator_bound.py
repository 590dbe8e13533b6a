"""A linear kappa estimator that seemed to beat the Cramer-Rao bound, and why it does not
(docs/sizes.md, "A linear estimator against the bound").

    python examples/linear_estimator_bound.py [--seed 1] [--n-boot 20]

The estimator: u = (ln R - <ln R>, m_r - <m_r>) in cells of z (0.01) x observed g - r
(0.1) of the unlensed selected sample, combined per bin as w.u with w = C^-1 eta (C their
covariance, eta their responses), which minimises sigma_eff = 1 / sqrt(eta C^-1 eta) over
the combinations. eta is measured two ways on the package mock drawn past the flux limit
(300 deg^2, r < 19.8): by injection (kappa = +-0.02, reselect, difference) and by the score
identity eta = E[u s] with the mock's own score s (exact for a population drawn from the
model, no injection noise). The bound is 1 / sqrt(Var s). Printed per bin: both etas with
the injection's bootstrap errors, sigma_eff from each, the injection's sigma_eff less its
noise bias (E[eta^ C^-1 eta^] = eta C^-1 eta + tr(C^-1 Sigma_eta): choosing w from the
same noisy eta it is evaluated with inflates eta C^-1 eta), and the bound. ~3 min.
"""

import argparse

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

import jaxdipole as jd
from jaxdipole.galaxies import bgs_mock_past_limit, load_mock_params
from jaxdipole.galaxies import selection as sel
from jaxdipole.sizes import (
    galaxy_scores,
    magnify,
    selected_mask,
)

Z = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
KAPPA = 0.02


def _cells(c):
    return np.floor(c.z / 0.01).astype(int) * 1000 + np.floor((c.mag_g - c.mag_r) / 0.1).astype(int)


def main(seed=1, n_boot=20):
    cosmo = jd.PLANCK18_PAPER
    p = sel.model_arrays(load_mock_params())
    cat = bgs_mock_past_limit(seed=seed)
    base_mask = selected_mask(cat, Z)
    base = cat.take(base_mask)
    keys, inv = np.unique(_cells(base), return_inverse=True)
    counts = np.bincount(inv)
    mean_m = np.bincount(inv, base.mag_r) / counts
    mean_lr = np.bincount(inv, np.log(base.r_half_arcsec)) / counts

    def components(c):
        k = _cells(c)
        j = np.clip(np.searchsorted(keys, k), 0, len(keys) - 1)
        ok = keys[j] == k
        u = np.full((len(c), 2), np.nan)
        u[ok, 0] = np.log(c.r_half_arcsec[ok]) - mean_lr[j[ok]]
        u[ok, 1] = c.mag_r[ok] - mean_m[j[ok]]
        return u

    u, keep = {}, {}
    for k in (0.0, KAPPA, -KAPPA):
        lensed = magnify(cat, k)
        keep[k], u[k] = selected_mask(lensed, Z), components(lensed)
    s = np.full(len(cat), np.nan)
    s[base_mask] = galaxy_scores(p, cosmo, base)
    ib = np.digitize(cat.z, Z) - 1

    def stats(idx):
        out = []
        for i in range(len(Z) - 1):
            m = {k: keep[k][idx] & (ib[idx] == i) for k in u}
            up, um, u0 = (u[k][idx][m[k]] for k in (KAPPA, -KAPPA, 0.0))
            up, um = (x[np.all(np.isfinite(x), axis=1)] for x in (up, um))
            ok0 = np.all(np.isfinite(u0), axis=1)
            eta = (up.mean(axis=0) - um.mean(axis=0)) / (2 * KAPPA)
            ss = s[idx][m[0.0]][ok0]
            out.append((eta, np.cov(u0[ok0].T), (u0[ok0] * ss[:, None]).mean(axis=0), ss.var()))
        return out

    full = stats(np.arange(len(cat)))
    rng = np.random.default_rng(seed)
    boots = [stats(rng.integers(0, len(cat), len(cat))) for _ in range(n_boot)]
    print(f"package mock past the limit, seed {seed}, {len(cat)} rows; {n_boot} bootstraps")
    print(
        "bin      eta_inj (ln R, m)            eta_score         sig_inj        sig_inj debiased  sig_score  bound"
    )
    for i, (eta, c, eta_s, var_s) in enumerate(full):
        ci = np.linalg.inv(c)
        sig_boot = [1 / np.sqrt(b[i][0] @ np.linalg.solve(b[i][1], b[i][0])) for b in boots]
        cov_eta = np.cov(np.array([b[i][0] for b in boots]).T)
        q = eta @ ci @ eta
        debiased = q - np.trace(ci @ cov_eta)
        err = np.sqrt(np.diag(cov_eta))
        print(
            f"{Z[i]:.1f}-{Z[i + 1]:.1f}  {eta[0]:+.3f}+-{err[0]:.3f} {eta[1]:+.3f}+-{err[1]:.3f}  "
            f"{eta_s[0]:+.3f} {eta_s[1]:+.3f}   {1 / np.sqrt(q):.3f} +- {np.std(sig_boot):.3f}  "
            f"{1 / np.sqrt(debiased) if debiased > 0 else float('inf'):.3f}"
            f"             {1 / np.sqrt(eta_s @ ci @ eta_s):.3f}      {1 / np.sqrt(var_s):.3f}"
        )


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--n-boot", type=int, default=20)
    a = ap.parse_args()
    main(a.seed, a.n_boot)
