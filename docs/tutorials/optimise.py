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
# # Survey design by gradients
#
# At a fixed number of spectra (area x counts per deg^2 held at the preset's), a deeper
# r-band limit m_lim buys more galaxies per volume over less area. nbar, b and sigma_kappa
# follow m_lim through the package's JAX galaxy model, so the combined S/N is a
# differentiable function of the design, and optax's Adam follows its gradient. The run
# checks the optimum against a grid scan of the same objective (vmapped), which is plotted
# beside the optimiser's path.

# %%
import tempfile

import matplotlib.pyplot as plt
import numpy as np

import jaxdipole as jd

# %%
prep = jd.prepare(jd.load_preset("desi-bgs-lsst-y1"))
path = []
with tempfile.TemporaryDirectory() as tmp:
    out = jd.run_optimise(
        prep,
        jd.OptimiseConfig(objective="snr", steps=40),
        tmp,
        n_grid=9,
        figures=False,
        on_step=path.append,
    )
fid, opt = out["fiducial"], out["optimum"]
print(
    f"fiducial m_lim {fid['m_lim']:.2f}, area {fid['area_deg2']:.0f} deg^2, S/N {fid['objective']:.2f}"
)
print(
    f"optimum  m_lim {opt['m_lim']:.2f}, area {opt['area_deg2']:.0f} deg^2, S/N {opt['objective']:.2f}"
)
print("at a bound:", out["at_bound"], "-", out["bounds"]["m_lo_reason"])

# %% [markdown]
# The optimiser minimises minus the S/N; its path in m_lim, on the grid scan's curve. The
# optimum sits at the bright end: the bound where the area reaches `area_max_deg2` (the
# extragalactic sky the overlap can reach), so for the dipole a wider, shallower survey
# wins at fixed cost.

# %%
grid = out["grid"]
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
ax1.plot([s.step for s in path], [-s.objective for s in path])
ax1.set(xlabel="Adam step", ylabel="combined S/N")
ax2.plot(grid["m_lim"], grid["objective"], "o-", label="grid scan (vmap)")
ax2.plot([s.m_lim for s in path], [-s.objective for s in path], ".", label="optimiser path")
ax2.axvline(opt["m_lim"], color="k", lw=0.8)
ax2.set(xlabel="r-band limit m_lim", ylabel="combined S/N")
ax2.legend()
fig.tight_layout()
print("grid best:", float(np.max(grid["objective"])))
