"""How much of the likelihood estimator's information is in the sizes (docs/physics.md
section 5, "What the sizes add").

    python examples/magnitudes_alone.py

The known-model likelihood on the package mock (the bound, `optimal`) of (ln R, m_r, colour)
against the same likelihood of (m_r, colour) alone, the size marginalised out: per bin the
information ratio and sigma_kappa,effective, and the forecast each gives on the default
survey (`desi-bgs-lsst-y1-bound`, its sigma_kappa replaced; the magnitudes-alone estimator
carries no size measurement noise), with the default shells and depth. Two compiles of the
information quadrature and two forecasts: ~1.5 min on the 2 cores.
"""

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

import jaxdipole as jd
from jaxdipole.galaxies import load_mock_params
from jaxdipole.galaxies import selection as sel
from jaxdipole.sizes import information_per_bin


def main():
    cosmo = jd.PLANCK18_PAPER
    p = sel.model_arrays(load_mock_params())
    preset = jd.load_preset("desi-bgs-lsst-y1-bound", cosmo)
    z = np.asarray(preset.z_edges)
    f_all = np.asarray(information_per_bin(p, cosmo, z, 19.5)[0])
    f_mc = np.asarray(information_per_bin(p, cosmo, z, 19.5, with_sizes=False)[0])
    measured = np.asarray(preset.sigma_kappa_measured)
    sig_all = np.sqrt(1 / f_all + measured**2)
    sig_mc = np.sqrt(1 / f_mc)
    print("information of (m_r, colour) / (ln R, m_r, colour):", _fmt(f_mc / f_all, 3))
    print("sigma_kappa,eff (ln R, m_r, colour) + measurement noise:", _fmt(sig_all, 4))
    print("sigma_kappa,eff (m_r, colour) alone:", _fmt(sig_mc, 4))
    for label, sig in (("(ln R, m_r, colour)", sig_all), ("(m_r, colour) alone", sig_mc)):
        fc = jd.forecast(preset.replace(sigma_kappa=tuple(sig), sigma_kappa_measured=None), cosmo)
        print(
            f"forecast, {label}: S/N per bin {_fmt(fc.snr_bins, 2)}, combined {float(fc.snr_all):.2f}"
        )


def _fmt(x, n):
    return ", ".join(f"{v:.{n}f}" for v in np.asarray(x))


if __name__ == "__main__":
    main()
