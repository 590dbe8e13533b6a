# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Which kappa estimator
#
# The dipole's kappa is reconstructed from galaxy sizes (and magnitudes, colours, velocity
# dispersions). What the forecast needs from an estimator is its effective noise per
# galaxy, sigma_kappa,eff = sigma_kappa,total / |response|: an estimator that responds to
# kappa by less than 1 is noisier than its scatter says. This compares, on the default
# survey, the estimators the package holds numbers for:
#
# - `paper`: the paper's sigma_kappa (its Table 2) with a response of 1 (preset `ye2025`);
# - `learned`: the likelihood estimator whose galaxy population is learned from the
#   observed catalogue, its response measured from the same catalogue (the default
#   preset; made by `python -m jaxdipole.data.make_kappa_noise`);
# - `optimal`: the likelihood estimator that knows the mock's own galaxy model, the bound
#   (`desi-bgs-lsst-y1-bound`), computed here from the JAX galaxy model;
# - `optimal-sigma-v`: the same with velocity dispersions (a fundamental-plane-like
#   extra observable), also computed here.

# %%
import matplotlib.pyplot as plt
import numpy as np

import jaxdipole as jd
from jaxdipole.data.make_kappa_noise import preset_sigma_kappa

survey = jd.load_preset("desi-bgs-lsst-y1")
sigma = {
    "paper": np.asarray(jd.load_preset("ye2025").sigma_kappa),
    "learned": np.asarray(survey.sigma_kappa),
    "optimal": preset_sigma_kappa("optimal"),
    "optimal-sigma-v": preset_sigma_kappa("optimal-sigma-v"),
}
for name, s in sigma.items():
    print(f"{name:16s} sigma_kappa,eff per bin: " + ", ".join(f"{x:.3f}" for x in s))

# %% [markdown]
# The S/N each gives on the same survey (same counts, area and cosmology; only
# sigma_kappa changes, so the compiled forecast is reused):

# %%
snr = {}
for name, s in sigma.items():
    res = jd.forecast(survey.replace(sigma_kappa=tuple(float(x) for x in s))).result
    snr[name] = np.asarray(res.snr_bins)
    print(
        f"{name:16s} total S/N {float(res.snr_all):6.2f}   per bin "
        + ", ".join(f"{x:.2f}" for x in snr[name])
    )

# %%
z_mid = np.asarray(survey.z_mid)
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
for name in sigma:
    ax1.plot(z_mid, sigma[name], "o-", label=name)
    ax2.plot(z_mid, snr[name], "o-", label=name)
ax1.set(xlabel="z", ylabel=r"$\sigma_{\kappa,\rm eff}$")
ax2.set(xlabel="z", ylabel="S/N per bin")
ax1.legend()
fig.tight_layout()
