"""The randoms' footprint as occupied equal-area sky pixels, to refuse galaxies outside it.

Pixels: n_dec bands uniform in sin(Dec) times 2 n_dec columns uniform in RA, each of area
4 pi / (2 n_dec^2) sr (equal-area; no HEALPix dependency for a check). The resolution is
the finest (n_dec a power of two, from 2048 down) at which the randoms number at least
:data:`MIN_PER_PIXEL` per occupied pixel on average, so that a pixel inside the footprint
is empty of randoms by chance with probability about exp(-20) = 2e-9: a galaxy in an
empty pixel is outside the footprint, not a Poisson hole. Pixels the footprint's edge
cuts are occupied, so no galaxy inside the footprint is refused; a galaxy up to one pixel
outside the edge is not caught.
"""

from __future__ import annotations

import numpy as np

from jaxdipole.errors import ConfigError
from jaxdipole.measure.catalogues import SkyCatalogue

MIN_PER_PIXEL = 20
N_DEC_MAX = 2048
FULL_SKY_DEG2 = 4 * np.pi * (180 / np.pi) ** 2


def pixel_index(ra_deg, dec_deg, n_dec: int) -> np.ndarray:
    """The equal-area pixel holding each (RA, Dec), in [0, 2 n_dec^2)."""
    band = np.clip(
        np.floor((np.sin(np.radians(dec_deg)) + 1.0) * 0.5 * n_dec), 0, n_dec - 1
    ).astype(np.int64)
    col = np.clip(np.floor(np.asarray(ra_deg) / 360.0 * 2 * n_dec), 0, 2 * n_dec - 1).astype(
        np.int64
    )
    return band * (2 * n_dec) + col


def occupied_pixels(randoms: SkyCatalogue) -> tuple[np.ndarray, int]:
    """(sorted occupied pixel indices, n_dec) at the resolution of the module docstring."""
    n_dec = N_DEC_MAX
    while True:
        pix = np.unique(pixel_index(randoms.ra_deg, randoms.dec_deg, n_dec))
        if len(randoms) / len(pix) >= MIN_PER_PIXEL or n_dec == 1:
            return pix, n_dec
        n_dec //= 2


def pixel_area_deg2(n_dec: int) -> float:
    return FULL_SKY_DEG2 / (2 * n_dec**2)


def check_inside(cat: SkyCatalogue, randoms: SkyCatalogue, occupied=None) -> None:
    """Refuse ``cat`` if any of its rows lies in a pixel that holds no random."""
    pix, n_dec = occupied_pixels(randoms) if occupied is None else occupied
    out = ~np.isin(pixel_index(cat.ra_deg, cat.dec_deg, n_dec), pix)
    n = int(np.count_nonzero(out))
    if n:
        raise ConfigError(
            f"{cat.name}: {n} of {len(cat)} rows lie outside the randoms' footprint "
            f"(sky pixels of {pixel_area_deg2(n_dec):.3g} deg^2 that hold no random; first: "
            f"row {int(np.flatnonzero(out)[0])})"
        )


def footprint_area_deg2(randoms: SkyCatalogue) -> float:
    """The occupied pixels' area: the footprint's area to within its edge pixels."""
    pix, n_dec = occupied_pixels(randoms)
    return len(pix) * pixel_area_deg2(n_dec)
