"""The randoms' footprint check and the shipped footprints on pixels."""

import numpy as np
import pytest

from jaxdipole.errors import ConfigError
from jaxdipole.sky.catalogues import SkyCatalogue
from jaxdipole.sky.footprint import (
    check_inside,
    dilated,
    footprint_area_deg2,
    footprint_pixels,
    pixel_area_deg2,
    pixel_index,
)


def _cat(ra, dec, name="numbers catalogue x"):
    ra, dec = np.asarray(ra, float), np.asarray(dec, float)
    return SkyCatalogue(ra, dec, np.full(len(ra), 0.15), np.ones(len(ra)), name=name)


def _uniform(rng, n, ra=(10.0, 30.0), dec=(-10.0, 10.0)):
    s = rng.uniform(*np.sin(np.radians(dec)), n)
    return _cat(rng.uniform(*ra, n), np.degrees(np.arcsin(s)), "randoms catalogue")


def test_area_and_refusal():
    rng = np.random.default_rng(0)
    randoms = _uniform(rng, 200_000)
    # the rectangle's area: 20 deg x (sin 10 - sin -10) rad x 180/pi
    exact = 20.0 * 2 * np.sin(np.radians(10.0)) * 180 / np.pi
    area = footprint_area_deg2(randoms)
    assert exact < area < exact * 1.05  # the edge pixels are counted whole
    inside = _uniform(rng, 5000)
    check_inside(_cat(inside.ra_deg, inside.dec_deg), randoms)
    with pytest.raises(ConfigError, match=r"numbers catalogue x: 2 of 5002 rows lie outside"):
        check_inside(_cat([*inside.ra_deg, 50.0, 20.0], [*inside.dec_deg, 0.0, 40.0]), randoms)


def test_dilation_wraps_in_ra():
    n_dec = 8
    pix = pixel_index(np.array([0.5]), np.array([0.0]), n_dec)
    grown = dilated(pix, n_dec)
    assert len(grown) == 9
    assert pixel_index(np.array([359.9]), np.array([0.0]), n_dec)[0] in grown


@pytest.mark.parametrize(
    "name, area", [("des", 5049.0), ("des-decals", 1171.0), ("desi-lsst-proxy", 5824.0)]
)
def test_shipped_footprints_on_pixels(name, area):
    """Against the polygons' Monte Carlo areas (4e5 points uniform on the sphere through
    in_named_footprint, seed 0: 5049, 1171 and 5824 +- 23 deg^2): the pixel map's edge
    pixels move it by < 1%."""
    pixels = footprint_pixels(name)
    assert abs(pixels.sum() * pixel_area_deg2(512) / area - 1) < 0.01
