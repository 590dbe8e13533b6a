"""Regenerate the mock's observed r - z colour relation, ``[r_z]`` in bgs_mock.toml.

    pip install kcorrect==5.1.5 astropy      # not dependencies of jaxdipole
    python jaxdipole/data/make_rz_colour.py  # prints the [r_z] block; paste it into bgs_mock.toml

The mock's g - r comes from the Smith+17 GAMA K-corrections, which have no z band. This
script supplies one: the 10,000 SDSS main-sample galaxies that ship with kcorrect
(``data/test/gst_tests_small.fits``: ugriz model fluxes, redshifts 0.03-0.21) are fit
with kcorrect's v4 templates (Blanton & Roweis 2007), and each galaxy's SED is moved
to every redshift of a grid, without evolution, and observed through the DECam g, r, z
responses (the Legacy Surveys bands of the BGS selection). At each redshift the observed
r - z is fit as a + b (g - r) by least squares; the residual rms is the scatter the mock
draws. The relation only has to be good enough for the BGS cut -1 < r - z < 4, which
no library galaxy comes near at any z here (the printed r - z range shows it).
"""

from __future__ import annotations

import os

import numpy as np


def main():
    import kcorrect
    import kcorrect.kcorrect as kk
    from astropy.io import fits

    t = fits.open(
        os.path.join(os.path.dirname(kcorrect.__file__), "data", "test", "gst_tests_small.fits")
    )[1].data
    z = t["Z"].astype(float)
    ext = t["EXTINCTION"].astype(float)
    flux = (
        t["MODELFLUX"].astype(float) * 1e-9 * 10 ** (0.4 * ext)
    )  # nanomaggies -> dereddened maggies
    ivar = t["MODELFLUX_IVAR"].astype(float) * 1e18 * 10 ** (-0.8 * ext)
    ok = (z > 0.01) & (z < 0.3) & np.all(flux > 0, axis=1) & np.all(ivar > 0, axis=1)
    kc = kk.KcorrectSDSS(
        responses_out=["decam_g", "decam_r", "decam_z"],
        responses_map=["sdss_g0", "sdss_r0", "sdss_z0"],
        redshift_range=[0.0, 1.0],
        nredshift=1000,
    )
    coeffs = kc.fit_coeffs(redshift=z[ok], maggies=flux[ok], ivar=ivar[ok])
    grid = np.round(np.arange(0.0, 0.61, 0.05), 3)
    a, b, s, lo, hi, rz_min, rz_max = ([] for _ in range(7))
    for zz in grid:
        mag = -2.5 * np.log10(
            kc.reconstruct_out(redshift=np.full(ok.sum(), max(zz, 1e-3)), coeffs=coeffs).T
        )
        gr, rz = mag[0] - mag[1], mag[1] - mag[2]
        slope, icpt = np.polyfit(gr, rz, 1)
        a.append(icpt)
        b.append(slope)
        s.append(np.std(rz - icpt - slope * gr))
        lo.append(np.percentile(gr, 1))
        hi.append(np.percentile(gr, 99))
        rz_min.append(rz.min())
        rz_max.append(rz.max())
    f = lambda v, d=4: "[" + ", ".join(f"{x:.{d}f}" for x in v) + "]"  # noqa: E731
    print(
        f"# {ok.sum()} kcorrect test galaxies; library r - z over the grid: {min(rz_min):.2f} to {max(rz_max):.2f}"
    )
    print("[r_z]")
    print(f"z = {f(grid, 2)}")
    print(f"intercept = {f(a)}")
    print(f"slope = {f(b)}")
    print(f"scatter = {f(s)}")
    print(f"# library g - r, 1st-99th percentile: {f(lo, 2)} to {f(hi, 2)}")


if __name__ == "__main__":
    main()
