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
# # Which imaging survey to pair with DESI
#
# A pairing is a spectroscopic sample (number counts) and an imaging survey (sizes) over
# their overlap area, each number with its source (the pairings page). `jd.run_compare`
# runs the forecast and the dipole's Fisher errors for each into a folder (resumable: a
# pairing done is read back, not recomputed) and returns one table.

# %%
import tempfile

import matplotlib.pyplot as plt

import jaxdipole as jd

print(jd.PAIRINGS)

# %%
names = ("desi-bgs-x-lsst-y1", "desi-bgs-x-des", "desi-bgs-x-legacy", "desi-lrg-x-lsst-y1")
for name in names:
    p = jd.load_pairing(name)
    print(f"{name:20s} {p.description[:90]}")

# %%
# %% [markdown]
# The imaging surveys' size noise comes from the shipped table (measured by
# `jaxdipole sizes` on GalSim stamps of each imaging description; `jaxdipole compare
# --run-sizes` measures it again).

# %%
from jaxdipole.compare.pairings import shipped_noise_table  # noqa: E402
from jaxdipole.compare.report import format_compare_table  # noqa: E402

with tempfile.TemporaryDirectory() as tmp:
    out = jd.run_compare(jd.CompareConfig(pairings=names), tmp, shipped_noise_table())
print(format_compare_table(out))
rows = out["pairings"]

# %%
fig, ax = plt.subplots(figsize=(7, 3.5))
ax.barh([r["pairing"] for r in rows], [r["snr_total"] for r in rows])
ax.set(xlabel="combined S/N of the dipole")
fig.tight_layout()
