"""r < 19.5 galaxy counts per redshift bin from published evolving r-band luminosity
functions, against the DESI FDR BGS dN/dz: the check a built-in BGS-like mock must pass,
done here in the simplest way (one K-correction, for the median colour), independently of
jaxdipole's galaxy model. None of these LFs passes it above z = 0.3; the built-in mock adds
colour-dependent K-corrections and fits phi* and Q to the FDR counts (docs/sizes.md).

    python examples/bgs_counts_from_lf.py

Schechter parameters in the 0.1r band (h = 1 magnitudes), with the evolution convention
M*(z) = M*_ref - Q (z - z_ref), phi*(z) = phi*_ref 10^(0.4 P (z - z_ref)), as tabulated in
desihub/LSS (py/LSS/DESI_ke/data/schechters.py):
    Blanton et al. 2003 (SDSS; phi*, M*, alpha also in the paper's abstract),
    Loveday et al. 2012 (GAMA), and the Loveday-based target LF of the DESI BGS MXXL mock.
K-correction: the Smith et al. 2017 (arXiv:1701.06581, Fig. 13) polynomial for the median
0.1(g - r) = 0.603 (desihub/LSS data/ajs_kcorr_rband_z01.dat, the 0.52-0.69 colour bin).
Distances with the preset cosmology (jaxdipole.PLANCK18_PAPER).
"""

import numpy as np

import jaxdipole as jd
from jaxdipole.cosmology import comoving_distance_mpc_h, efunc

LFS = {  # log10 phi* [h^3 Mpc^-3], M* - 5 log h, alpha, P, Q; z_ref = 0.1
    "Blanton+03": (-1.827, -20.44, -1.05, 0.18, 1.62),
    "Loveday+12": (-2.020, -20.71, -1.26, 1.00, 1.03),
    "MXXL mock target": (-2.000, -20.70, -1.23, 1.80, 0.70),
}
K_COEF = (-3.42775232, 9.47765132, -2.70330179, 0.76463324, -0.10348171)  # A (z-0.1)^4 + ... + E
FDR = np.array(
    [1165.0, 3074.0, 1909.0, 732.0, 120.0]
)  # per deg^2 per unit z, z = 0-0.5 in 0.1 bins
EDGES = np.linspace(0.0, 0.5, 6)


def k_correction(z):
    x = z - 0.1
    a, b, c, d, e = K_COEF
    return a * x**4 + b * x**3 + c * x**2 + d * x + e


def counts_per_deg2_per_dz(lf, r_max=19.5, n_z=2000):
    log_phi, m_star, alpha, p, q = lf
    cosmo = jd.PLANCK18_PAPER
    z = np.linspace(1e-3, 0.5, n_z)
    chi = np.asarray(comoving_distance_mpc_h(cosmo, z))
    dist_mod = 5 * np.log10(chi * (1 + z)) + 25  # luminosity distance in Mpc/h
    dv_dz_deg2 = chi**2 * 2997.92458 / np.asarray(efunc(cosmo, z)) * (np.pi / 180) ** 2
    m_lim = r_max - dist_mod - k_correction(z)
    mags = np.linspace(-26.0, -10.0, 4000)
    ms = m_star - q * (z - 0.1)
    phi = 10**log_phi * 10 ** (0.4 * p * (z - 0.1))
    x = 10 ** (0.4 * (ms[:, None] - mags[None, :]))
    lf_m = 0.4 * np.log(10) * phi[:, None] * x ** (alpha + 1) * np.exp(-x)
    n_bright = np.trapezoid(np.where(mags[None, :] < m_lim[:, None], lf_m, 0.0), mags, axis=1)
    dndz = n_bright * dv_dz_deg2
    return np.array(
        [
            np.trapezoid(dndz[(z >= lo) & (z < hi)], z[(z >= lo) & (z < hi)]) / (hi - lo)
            for lo, hi in zip(EDGES[:-1], EDGES[1:])
        ]
    )


def main():
    print("r < 19.5 counts per deg^2 per unit z, z bins of 0.1 from 0 to 0.5")
    print(f"{'DESI FDR':>18}: " + " ".join(f"{v:7.0f}" for v in FDR))
    for name, lf in LFS.items():
        c = counts_per_deg2_per_dz(lf)
        print(
            f"{name:>18}: "
            + " ".join(f"{v:7.0f}" for v in c)
            + "   / FDR: "
            + " ".join(f"{v:5.2f}" for v in c / FDR)
        )


if __name__ == "__main__":
    main()
