"""Points uniform in comoving volume inside an RA-Dec rectangle and a redshift range: the
randoms of such a box, and unclustered test catalogues."""

from __future__ import annotations

import numpy as np

from jaxdipole.cosmology import PLANCK18_PAPER, Cosmology
from jaxdipole.sky.catalogues import SkyCatalogue
from jaxdipole.sky.geometry import distance_table


def uniform_box(
    rng: np.random.Generator,
    n: int,
    z_lo: float,
    z_hi: float,
    ra_deg=(150.0, 160.0),
    dec_deg=(0.0, 10.0),
    cosmo: Cosmology = PLANCK18_PAPER,
    kappa_hat=None,
    name: str = "uniform box",
) -> SkyCatalogue:
    """``n`` points uniform in volume: r^3 uniform between r(z_lo) and r(z_hi), sin(Dec)
    and RA uniform in the rectangle (degrees), z from r by the inverse of the distance
    table; unit weights, and ``kappa_hat`` [n] if given."""
    table = distance_table(cosmo, z_hi)
    r_lo, r_hi = np.interp([z_lo, z_hi], *table)
    r = np.cbrt(rng.uniform(r_lo**3, r_hi**3, n))
    z = np.interp(r, table[1], table[0])
    sd = rng.uniform(*np.sin(np.radians(dec_deg)), n)
    return SkyCatalogue(
        ra_deg=rng.uniform(*ra_deg, n),
        dec_deg=np.degrees(np.arcsin(sd)),
        z=z,
        weight=np.ones(n),
        kappa_hat=kappa_hat,
        name=name,
    )
