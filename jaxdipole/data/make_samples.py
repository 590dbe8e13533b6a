"""The computed numbers of the spectroscopic samples beyond DESI BGS Bright (data/samples/):
dN/dz and b0 of BGS Bright + Faint and of 4MOST CRS BG from the built-in galaxy model
(data/bgs_mock.toml) relative to BGS Bright, whose DESI FDR dN/dz they rescale.

    python -m jaxdipole.data.make_samples

prints the lines the sample files hold; tests/test_pairings.py (slow) checks they still do.
- BGS Bright + Faint: r < 20.175 (Hahn et al. 2023; the Faint sample's fibre-magnitude and
  colour selection is not modelled): per slice of 0.1 in z, FDR Bright counts x the model's
  N(r < 20.175) / N(r < 19.5); b0 = 1.34 x the count-weighted Norberg bias factor ratio.
- 4MOST CRS BG: r < 19.25 over 0.1 < z < 0.5 (Verdier et al. 2025): the same rescaling to
  r < 19.25, then normalised to the published 250 per deg^2 (the CRS targets fewer
  galaxies than a flux limit selects).
"""

from __future__ import annotations

import numpy as np

from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.mock import load_mock_params
from jaxdipole.survey import preset_dndz

BRIGHT_R_MAX = 19.5
FAINT_R_MAX = 20.175
CRS_BG_R_MAX = 19.25
CRS_BG_PER_DEG2 = 250.0
BGS_B0 = 1.34


def _stats(m_lim):
    p = sel.model_arrays(load_mock_params())
    ze, _ = preset_dndz()
    st = sel.bin_statistics(p, PLANCK18_PAPER, np.asarray(ze), m_lim)
    return np.asarray(st.counts_per_deg2), np.asarray(st.bias_factor)


def rescaled(m_lim):
    """(per-unit-z dN/dz per slice, b0) for r < m_lim from the FDR Bright table."""
    ze, fdr = preset_dndz()
    n0, b0 = _stats(BRIGHT_R_MAX)
    n1, b1 = _stats(m_lim)
    dndz = np.asarray(fdr) * n1 / n0
    # count-weighted over the slices the samples use (z > 0.1)
    w0, w1 = n0[1:], n1[1:]
    ratio = (np.sum(w1 * b1[1:]) / w1.sum()) / (np.sum(w0 * b0[1:]) / w0.sum())
    return dndz, BGS_B0 * ratio


def crs_bg():
    dndz, b0 = rescaled(CRS_BG_R_MAX)
    dndz = dndz.copy()
    dndz[0] = 0.0  # the CRS BG sample starts at z = 0.1
    dndz *= CRS_BG_PER_DEG2 / (0.1 * dndz.sum())
    return dndz, b0


if __name__ == "__main__":
    d, b = rescaled(FAINT_R_MAX)
    print(
        "desi-bgs-bright-faint: per_deg2 =",
        [round(float(x), 1) for x in d],
        "bias_b0 =",
        round(float(b), 4),
    )
    d, b = crs_bg()
    print(
        "4most-crs-bg: per_deg2 =", [round(float(x), 1) for x in d], "bias_b0 =", round(float(b), 4)
    )
