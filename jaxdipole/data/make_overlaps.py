"""Footprint overlaps computed from published polygons (data/footprints/, copied from
kadrlica/skymap with their source in the first line): the DES round-19 footprint and the
DECaLS footprint estimated from its exposures (the DESI footprint's southern imaging).

    python -m jaxdipole.data.make_overlaps [--points 4000000] [--seed 0]

Monte Carlo: points uniform on the sphere (uniform RA, uniform sin Dec), a point is inside
a footprint when it is inside one of its polygons in the (RA, Dec) plane (edges straight
in RA and Dec, as the files are drawn; RA tried at +-360 deg for polygons written across
RA = 0); area = fraction x 41,252.96 deg^2, error sqrt(p (1 - p) / N) x 41,252.96. No dust
map or star mask. The DESI x DES pairing's area is DES n DECaLS (DESI's own footprint
polygon is not published in a repository at hand); tests/test_pairings.py (slow) reruns it.
"""

from __future__ import annotations

import argparse

import numpy as np

from jaxdipole.constants import FULL_SKY_DEG2
from jaxdipole.sky.footprint import inside, read_polygons


def overlaps(n_points: int = 4_000_000, seed: int = 0) -> dict:
    """Areas in deg^2 (with their Monte Carlo errors) of DES, DECaLS and DES n DECaLS."""
    rng = np.random.default_rng(seed)
    ra = rng.uniform(-180.0, 180.0, n_points)
    dec = np.degrees(np.arcsin(rng.uniform(-1.0, 1.0, n_points)))
    des = inside(read_polygons("des-round19-poly.txt"), ra, dec)
    decals = inside(read_polygons("decals-poly.txt"), ra, dec)
    out = {}
    for key, m in (("des", des), ("decals", decals), ("des_and_decals", des & decals)):
        p = m.mean()
        out[key] = (p * FULL_SKY_DEG2, np.sqrt(p * (1 - p) / n_points) * FULL_SKY_DEG2)
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--points", type=int, default=4_000_000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    for key, (area, err) in overlaps(args.points, args.seed).items():
        print(f"{key}: {area:.0f} +- {err:.0f} deg^2")
