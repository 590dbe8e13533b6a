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
# # Forecast your own survey
#
# The forecast of the Doppler magnification dipole for a survey given in Python or in a
# TOML file: the signal xi_dip(d) per redshift bin with its 1-sigma band, and the S/N per
# separation. Every number here is computed when this page is built.

# %%
import os
import tempfile

import matplotlib.pyplot as plt
import numpy as np

import jaxdipole as jd

# %% [markdown]
# ## The built-in preset
#
# `desi-bgs-lsst-y1`: DESI BGS number counts x LSST Y1 galaxy sizes over 5,900 deg^2, four
# bins in 0.1 < z < 0.5, the kappa noise of the likelihood estimator learned from the
# catalogue. `jd.forecast` returns the prepared inputs and the result.

# %%
survey = jd.load_preset("desi-bgs-lsst-y1")
fc = jd.forecast(survey)
res = fc.result
print(f"total S/N = {float(res.snr_all):.2f}")
for z_lo, z_hi, snr in zip(survey.z_edges[:-1], survey.z_edges[1:], np.asarray(res.snr_bins)):
    print(f"  {z_lo:.1f} < z < {z_hi:.1f}: S/N = {snr:.2f}")

# %% [markdown]
# ## The signal and its errors
#
# `res.xi` [n_bins, n_d] is the dipole, `res.cov` [n_bins, n_d, n_d] its covariance
# (Xi_1 + Xi_2 + Xi_3; the terms are in `res.terms`).

# %%
d = np.asarray(survey.separations_mpc_h)
xi, sigma = np.asarray(res.xi), np.sqrt(np.diagonal(np.asarray(res.cov), axis1=1, axis2=2))
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
for i in range(survey.n_bins):
    label = f"{survey.z_edges[i]:.1f} < z < {survey.z_edges[i + 1]:.1f}"
    (line,) = ax1.plot(d, d**2 * xi[i], label=label)
    ax1.fill_between(
        d, d**2 * (xi[i] - sigma[i]), d**2 * (xi[i] + sigma[i]), alpha=0.2, color=line.get_color()
    )
    ax2.plot(d, np.asarray(res.snr_d)[i], color=line.get_color())
ax1.set(xlabel="d [Mpc/h]", ylabel=r"$d^2\,\xi_{\rm dip}$ [(Mpc/h)$^2$]")
ax2.set(xlabel="d [Mpc/h]", ylabel="S/N per separation")
ax1.legend()
fig.tight_layout()

# %% [markdown]
# ## Change the survey
#
# `Survey.replace` changes a number and checks it. A survey with the same shapes reuses
# the compiled functions and the k-integrals, so this is milliseconds.

# %%
for area in (2000.0, 5900.0, 14000.0):
    snr = float(jd.forecast(survey.replace(area_deg2=area)).result.snr_all)
    print(f"area {area:7.0f} deg^2: S/N = {snr:.2f}")

# %% [markdown]
# ## The same from a TOML file
#
# A file names a preset and overrides what differs (the keys are in the usage page);
# the command line takes it as `jaxdipole forecast --config FILE`.

# %%
text = """
preset = "desi-bgs-lsst-y1"
area_deg2 = 3000.0
sigma_kappa = [0.3, 0.3, 0.3, 0.3]
[cosmology]
sigma8 = 0.8
"""
with tempfile.TemporaryDirectory() as tmp:
    path = os.path.join(tmp, "my_survey.toml")
    with open(path, "w") as fh:
        fh.write(text)
    mine, cosmo = jd.load_config(path)
fc_mine = jd.forecast(mine, cosmo)
print(mine.area_deg2, cosmo.sigma8, f"S/N = {float(fc_mine.result.snr_all):.2f}")
