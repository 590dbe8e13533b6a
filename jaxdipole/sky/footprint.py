"""The randoms' footprint as occupied equal-area sky pixels, to refuse galaxies outside it.

Pixels: n_dec bands uniform in sin(Dec) times 2 n_dec columns uniform in RA, each of area
4 pi / (2 n_dec^2) sr (equal-area; no HEALPix dependency for a check). The resolution is
the finest (n_dec a power of two, from 2048 down) at which the randoms number at least
:data:`MIN_PER_PIXEL` per occupied pixel on average, so that a pixel inside the footprint
is empty of randoms by chance with probability about exp(-20) = 2e-9: a galaxy in an
empty pixel is outside the footprint, not a Poisson hole. Pixels the footprint's edge
cuts may hold no random by chance, so a galaxy is refused only where its pixel and its
eight neighbours hold none: no galaxy inside the footprint is refused, and a galaxy up to
one pixel outside the edge is not caught.
"""

from __future__ import annotations

import functools
from importlib import resources

import numpy as np

from jaxdipole.constants import FULL_SKY_DEG2
from jaxdipole.errors import ConfigError
from jaxdipole.sky.catalogues import SkyCatalogue

MIN_PER_PIXEL = 20
N_DEC_MAX = 2048
# the resolution of the named footprints' pixels (footprint_pixels): 0.079 deg^2
FOOTPRINT_N_DEC = 512
# footprint polygons shipped in data/footprints/ (their sources in each file's first line),
# intersected, and an optional upper Dec limit
FOOTPRINTS = {
    "des": (("des-round19-poly.txt",), None),
    "decals": (("decals-poly.txt",), None),
    # DES n DECaLS: the DESI x DES overlap of data/make_overlaps.py (1,171 deg^2)
    "des-decals": (("des-round19-poly.txt", "decals-poly.txt"), None),
    # DECaLS below Dec = +10 deg (5,824 +- 23 deg^2): a stand-in for DESI x LSST,
    # whose footprint polygon is not in the repository (LSST's wide survey reaches Dec ~ +10
    # to +12; Olsen et al. 2018 give the overlap as 5,900 deg^2)
    "desi-lsst-proxy": (("decals-poly.txt",), 10.0),
}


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


def pixel_centres(n_dec: int) -> tuple[np.ndarray, np.ndarray]:
    """(RA, Dec) in degrees of every equal-area pixel's centre, in pixel order."""
    band, col = np.divmod(np.arange(2 * n_dec * n_dec), 2 * n_dec)
    dec = np.degrees(np.arcsin((band + 0.5) / n_dec * 2.0 - 1.0))
    return (col + 0.5) / (2 * n_dec) * 360.0, dec


def pixel_area_deg2(n_dec: int) -> float:
    return FULL_SKY_DEG2 / (2 * n_dec**2)


def dilated(pixels: np.ndarray, n_dec: int) -> np.ndarray:
    """``pixels`` and their eight neighbours (RA wraps; bands stop at the poles)."""
    band, col = np.divmod(pixels, 2 * n_dec)
    out = []
    for db in (-1, 0, 1):
        for dc in (-1, 0, 1):
            b = band + db
            ok = (b >= 0) & (b < n_dec)
            out.append(b[ok] * (2 * n_dec) + (col[ok] + dc) % (2 * n_dec))
    return np.unique(np.concatenate(out))


def check_inside(cat: SkyCatalogue, randoms: SkyCatalogue, occupied=None) -> None:
    """Refuse ``cat`` if any of its rows lies in a pixel that neither holds a random nor
    touches one that does: a pixel the footprint's edge cuts may hold no random by chance
    while a galaxy falls in its covered part, so the occupied set is grown by one pixel."""
    pix, n_dec = occupied_pixels(randoms) if occupied is None else occupied
    out = ~np.isin(pixel_index(cat.ra_deg, cat.dec_deg, n_dec), dilated(pix, n_dec))
    n = int(np.count_nonzero(out))
    if n:
        raise ConfigError(
            f"{cat.name}: {n} of {len(cat)} rows lie outside the randoms' footprint "
            f"(sky pixels of {pixel_area_deg2(n_dec):.3g} deg^2 that hold no random and touch "
            f"none; first: row {int(np.flatnonzero(out)[0])})"
        )


def footprint_area_deg2(randoms: SkyCatalogue, occupied=None) -> float:
    """The occupied pixels' area: the footprint's area to within its edge pixels
    (``occupied``: :func:`occupied_pixels` of the randoms, if already at hand)."""
    pix, n_dec = occupied_pixels(randoms) if occupied is None else occupied
    return len(pix) * pixel_area_deg2(n_dec)


def read_polygons(name: str) -> list[np.ndarray]:
    """The polygons of data/footprints/NAME (:func:`parse_polygons`)."""
    text = resources.files("jaxdipole").joinpath(f"data/footprints/{name}").read_text()
    return parse_polygons(text, f"data/footprints/{name}")


def parse_polygons(text: str, source: str) -> list[np.ndarray]:
    """Polygons from text: (RA, Dec) rows in degrees, a third column numbering the polygon
    where a file holds several, '#' comments; ``source`` names the file in errors."""
    polys: dict[int, list] = {}
    for number, line in enumerate(text.splitlines(), 1):
        cols = line.split()
        if not cols or cols[0].startswith("#"):
            continue
        try:
            ra, dec = float(cols[0]), float(cols[1])
            key = int(cols[2]) if len(cols) > 2 else 0
        except (ValueError, IndexError):
            raise ConfigError(
                f"footprint file {source}, line {number}: {line.strip()!r} is not 'RA Dec "
                "[polygon]' (degrees, an integer polygon number)"
            ) from None
        if not (np.isfinite(ra) and -90.0 <= dec <= 90.0):
            raise ConfigError(
                f"footprint file {source}, line {number}: RA {ra}, Dec {dec} (Dec must be in "
                "[-90, 90] degrees)"
            )
        polys.setdefault(key, []).append((ra, dec))
    small = [k for k, p in polys.items() if len(p) < 3]
    if not polys or small:
        raise ConfigError(
            f"footprint file {source}: "
            + ("no polygon" if not polys else f"polygon {small[0]} has fewer than 3 vertices")
        )
    return [np.asarray(p) for p in polys.values()]


def inside(polygons, ra_deg, dec_deg) -> np.ndarray:
    """Whether each (RA, Dec) lies in one of ``polygons`` (edges straight in RA and Dec, as
    the files are drawn; RA tried at +-360 deg for polygons written across RA = 0)."""
    from matplotlib.path import Path

    pts = np.column_stack([ra_deg, dec_deg])
    hit = np.zeros(len(pts), bool)
    for poly in polygons:
        path = Path(poly)
        for shift in (0.0, 360.0, -360.0):
            hit |= path.contains_points(pts + [shift, 0.0])
    return hit


def in_named_footprint(name: str, ra_deg, dec_deg) -> np.ndarray:
    """Whether each (RA, Dec) lies in the footprint ``name`` of FOOTPRINTS (the
    intersection of its files' footprints, below its Dec limit if it has one)."""
    if name not in FOOTPRINTS:
        raise ConfigError(f"footprint {name!r}: must be one of {', '.join(FOOTPRINTS)}")
    files, dec_max = FOOTPRINTS[name]
    hit = np.ones(np.shape(ra_deg), bool) if dec_max is None else np.asarray(dec_deg) < dec_max
    for file in files:
        hit &= inside(read_polygons(file), ra_deg, dec_deg)
    return hit


@functools.lru_cache(maxsize=8)
def footprint_pixels(name: str, n_dec: int = FOOTPRINT_N_DEC) -> np.ndarray:
    """Whether each equal-area pixel's centre lies in the footprint ``name``: the polygon
    footprint on pixels (n_dec = 512: 0.079 deg^2), for drawing mocks fast (a polygon test
    per object costs seconds per million objects)."""
    hit = in_named_footprint(name, *pixel_centres(n_dec))
    hit.flags.writeable = False
    return hit


def in_pixel_footprint(name: str, ra_deg, dec_deg, n_dec: int = FOOTPRINT_N_DEC) -> np.ndarray:
    """Whether each (RA, Dec) falls in a pixel of :func:`footprint_pixels`."""
    return footprint_pixels(name, n_dec)[pixel_index(ra_deg, dec_deg, n_dec)]
