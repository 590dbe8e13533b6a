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
# # The simulation check, in miniature
#
# Does the analytic signal and covariance describe the estimator? `jaxdipole validate`
# draws Gaussian density and velocity fields in periodic boxes with a redshift bin's
# numbers (b, f, nbar, sigma_kappa), Poisson-samples galaxies with kappa noise, applies
# the paper's dipole estimator, and compares the mean and covariance over realisations
# with the forecast's. Here: the lowest bin, 48 realisations of a 256 Mpc/h box of
# 4 Mpc/h cells (the real check uses 512 Mpc/h and hundreds of realisations; the
# validation page has its numbers). Every realisation is seeded.

# %%
import tempfile

import matplotlib.pyplot as plt
import numpy as np

from jaxdipole.validation.run import ValidationConfig, run_validation

config = ValidationConfig(
    bins=(0,),
    n_side=64,
    l_p_mpc_h=4.0,
    d_min_mpc_h=10.0,
    d_max_mpc_h=100.0,
    d_step_mpc_h=10.0,
    n_realisations=48,
    chunk=16,
    seed=0,
)
with tempfile.TemporaryDirectory() as tmp:
    out = run_validation(config, tmp)
print("\n".join(out["verdict"]))

# %% [markdown]
# The mean estimator over the realisations with its error (the scatter over sqrt(N)),
# beside the theory for the box (`xi_lat`, `cov_lat_galaxy`: the forecast's expressions
# summed over the box's own lattice of modes, so that a finite box is no excuse), and the
# measured standard deviation beside the galaxy noise model's (a standard deviation from
# 48 realisations scatters by about 10%; the real check's 200 to 1000 hold it to 2-5%).

# %%
case = out["cases"][0]
d = np.asarray(out["d_mpc_h"])
key = "galaxy_sum"  # kappa summed per cell: the galaxy noise model's estimator
mean = np.asarray(case["sim_mean"][key])
cov = np.asarray(case["sim_cov"][key])
err = np.sqrt(np.diag(cov) / config.n_realisations)
theory = case["theory"]
print("measured:", sorted(case["sim_mean"]), " theory:", sorted(theory))

# %%
xi_key, cov_key = "xi_lat", "cov_lat_galaxy"
chi2 = float(
    (mean - np.asarray(theory[xi_key]))
    @ np.linalg.solve(
        np.asarray(theory[cov_key]) / config.n_realisations, mean - np.asarray(theory[xi_key])
    )
)
print(f"chi^2 of the mean against the theory: {chi2:.1f} for {d.size} separations")
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
ax1.errorbar(d, d**2 * mean, d**2 * err, fmt="o", label=f"simulations ({config.n_realisations})")
ax1.plot(d, d**2 * np.asarray(theory[xi_key]), label="forecast")
ax1.set(xlabel="d [Mpc/h]", ylabel=r"$d^2 \xi_{\rm dip}$")
ax1.legend()
ax2.plot(d, np.sqrt(np.diag(cov)), "o", label="simulations")
ax2.plot(d, np.sqrt(np.diag(np.asarray(theory[cov_key]))), label="forecast")
ax2.set(xlabel="d [Mpc/h]", ylabel=r"$\sigma(\xi_{\rm dip})$", yscale="log")
ax2.legend()
fig.tight_layout()
