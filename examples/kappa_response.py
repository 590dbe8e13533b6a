"""The paper estimator's response to magnification on the built-in mock, and what it does
to the forecast.

    python examples/kappa_response.py [--n-boot 40]

1. eta per redshift bin from the galaxy model (autodiff of the estimator's mean in kappa)
   and by injection into the mock drawn past the flux limit (r < 19.8, kappa = +-0.02).
2. The preset forecast (galaxy noise model) with the paper's eta = 1 and with the
   effective sigma_kappa / |eta| of the model's response: for a linear response the
   measured signal is eta xi_dip, so S/N is exactly that of sigma_kappa / |eta|.
"""

import argparse
import copy

import jaxdipole as jd
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.mock import bgs_mock, load_mock_params
from jaxdipole.sizes.response import injection_response, model_response


def main(n_boot=40, seed=1):
    survey = jd.load_preset("desi-bgs-lsst-y1")
    params = load_mock_params()
    model = model_response(sel.model_arrays(params), jd.PLANCK18_PAPER, survey.z_edges)
    deep = copy.deepcopy(params)
    deep["sample"]["r_max"] = 19.8
    inj = injection_response(
        bgs_mock(seed=seed, params=deep), survey.z_edges, kappa=0.02, n_boot=n_boot, seed=seed + 1
    )
    base = jd.forecast(survey)
    eff = survey.replace(
        sigma_kappa=tuple(s / abs(e) for s, e in zip(survey.sigma_kappa, model.eta))
    )
    with_eta = jd.forecast(eff)
    print("z bin      eta(model)  eta(injection)     N_inj   S/N eta=1  S/N with eta")
    for i in range(survey.n_bins):
        print(
            f"{survey.z_edges[i]:.1f}-{survey.z_edges[i + 1]:.1f}   {model.eta[i]:10.3f}  "
            f"{inj.eta[i]:7.3f} +- {inj.eta_error[i]:.3f}  {inj.n_galaxies[i]:8d}  "
            f"{base.snr_bins[i]:9.2f}  {with_eta.snr_bins[i]:12.2f}"
        )
    print(
        f"combined S/N: {base.snr_all:.2f} with eta = 1, {with_eta.snr_all:.2f} with the model's eta"
    )
    return model, inj, base, with_eta


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--n-boot", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    main(a.n_boot, a.seed)
