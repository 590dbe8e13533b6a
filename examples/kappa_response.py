"""Two kappa estimators on the built-in mock: their response to magnification, their
scatter, and what each does to the forecast.

    python examples/kappa_response.py [--n-boot 40]

- ``paper``: size over the mean size of its (m_r, z) cell. eta from the galaxy model
  (autodiff of the estimator's mean in kappa) and by injection into the mock drawn past the
  flux limit (r < 19.8, kappa = +-0.02); its scatter is the size stage's sigma_kappa.
- ``optimal``: the score of the galaxy model's likelihood of (ln R, m_r, colour | z),
  divided by the mean information <F>; sigma_kappa,eff = 1/sqrt(<F>). Injection checks its
  response (1 by construction) and its scatter (Var(s) against <F>).
The forecast (galaxy noise model, the preset) with sigma_kappa / |eta| for each: for a
linear response the measured signal is eta xi_dip, so that S/N is exact.
"""

import argparse

import numpy as np

import jaxdipole as jd
from jaxdipole.galaxies import bgs_mock_past_limit, load_mock_params
from jaxdipole.galaxies import selection as sel
from jaxdipole.sizes import (
    information_per_bin,
    injection_check,
    injection_response,
    intrinsic_scatter,
    model_response,
    selected_mask,
)


def main(n_boot=40, seed=1):
    survey = jd.load_preset("desi-bgs-lsst-y1")
    cosmo, z = jd.PLANCK18_PAPER, np.asarray(survey.z_edges)
    p = sel.model_arrays(load_mock_params())
    cat = bgs_mock_past_limit(seed=seed)
    base = cat.take(selected_mask(cat, z, 19.5))

    model = model_response(p, cosmo, z)
    inj = injection_response(cat, z, kappa=0.02, n_boot=n_boot, seed=seed + 1)
    sigma_paper = intrinsic_scatter(base, z).sigma_ratio
    f, _, _ = (np.asarray(a) for a in information_per_bin(p, cosmo, z, 19.5))
    resp, resp_err, var, var_err = injection_check(p, cosmo, cat, z, 0.02, n_boot, seed + 2)

    def snr(sigma):
        return jd.forecast(survey.replace(sigma_kappa=tuple(float(x) for x in sigma)))

    runs = {
        "paper's sigma_kappa, eta = 1 (its assumption)": snr(jd.load_preset("ye2025").sigma_kappa),
        "paper estimator, its scatter / |eta(model)|": snr(sigma_paper / np.abs(model.eta)),
        "optimal estimator, 1/sqrt(<F>)": snr(1 / np.sqrt(f)),
    }
    print("paper estimator")
    print("z bin      eta(model)  eta(injection)     N_inj  sigma_kappa  sigma/|eta|")
    for i in range(survey.n_bins):
        print(
            f"{z[i]:.1f}-{z[i + 1]:.1f}   {model.eta[i]:10.3f}  {inj.eta[i]:7.3f} +- {inj.eta_error[i]:.3f}"
            f"  {inj.n_galaxies[i]:8d}  {sigma_paper[i]:11.3f}  {sigma_paper[i] / abs(model.eta[i]):11.3f}"
        )
    print("optimal estimator")
    print("z bin      <F>(model)  Var(s) (mock)      response (injection)  sigma_eff")
    for i in range(survey.n_bins):
        print(
            f"{z[i]:.1f}-{z[i + 1]:.1f}   {f[i]:10.3f}  {var[i]:6.3f} +- {var_err[i]:.3f}   "
            f"{resp[i] / f[i]:7.3f} +- {resp_err[i] / f[i]:.3f}       {1 / np.sqrt(f[i]):8.3f}"
        )
    print("forecast S/N per bin and combined")
    for name, fc in runs.items():
        print(
            f"  {name:55s} " + " ".join(f"{x:6.2f}" for x in fc.snr_bins) + f"   {fc.snr_all:6.2f}"
        )
    return model, inj, f, resp / f, runs


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--n-boot", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    main(a.n_boot, a.seed)
