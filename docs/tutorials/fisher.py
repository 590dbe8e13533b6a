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
# # Fisher errors on f and gamma
#
# Autodiff Fisher matrices for the growth rate f per bin and for the growth index gamma,
# from the dipole alone, from the same galaxies' clustering multipoles, and from both with
# their cross-covariance; b is marginalised with a 10% prior. The matrices come with
# GetDist-style names, so a triangle plot is two lines of GetDist.

# %%
import tempfile

import numpy as np
from getdist import gaussian_mixtures, plots

import jaxdipole as jd
from jaxdipole.fisher.report import write_fisher_outputs

# %%
prep = jd.prepare(jd.load_preset("desi-bgs-lsst-y1"))
res = jd.run_fisher(prep, b_prior_frac=0.1)
print(sorted(res["sets"]))

# %% [markdown]
# `res["sets"]["gamma_" + probe]` holds, per probe, the parameter names (gamma, the
# biases b_i and the kappa-response amplitudes A_i, calibrated within their measured
# errors), the fiducial values, the Fisher matrix with the priors added, and the
# marginalised and conditional errors.

# %%
for probe in ("dipole", "clustering", "both"):
    g = res["sets"]["gamma_" + probe]
    print(f"{probe:10s} sigma(gamma) = {g['marginal'][g['names'].index('gamma')]:.3f}")
f = res["sets"]["f_dipole"]
for i in range(prep.survey.n_bins):
    j = f["names"].index(f"f_{i}")
    print(f"dipole bin {i}: sigma(f)/f = {f['marginal'][j] / f['fiducial'][j]:.3f}")

# %% [markdown]
# ## A GetDist triangle plot
#
# The command `jaxdipole fisher` writes the same matrices as files
# (`write_fisher_outputs`: `fisher_*.paramnames` and text matrices); here the inverse
# Fisher matrix of gamma and the first two biases goes straight into a GetDist Gaussian.

# %%
with tempfile.TemporaryDirectory() as tmp:
    written = write_fisher_outputs(tmp, res)
print([p.name for p in written][:6])
samples = []
for probe in ("dipole", "both"):
    g = res["sets"]["gamma_" + probe]
    names = g["names"]
    keep = [names.index(n) for n in ("gamma", "b_0", "b_1")]
    cov = np.linalg.inv(np.asarray(g["fisher"]))[np.ix_(keep, keep)]
    mean = np.asarray(g["fiducial"])[keep]
    samples.append(
        gaussian_mixtures.GaussianND(
            mean, cov, names=["gamma", "b0", "b1"], labels=[r"\gamma", "b_0", "b_1"], label=probe
        )
    )
plotter = plots.get_subplot_plotter()
plotter.triangle_plot(samples, filled=True)
