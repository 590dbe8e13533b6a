"""Comoving positions of sky catalogues for the survey cosmology.

A galaxy at (RA, Dec, z) sits at x = r(z) n, with n = (cos Dec cos RA, cos Dec sin RA,
sin Dec) the unit vector from the observer (docs/physics.md section 1: n points away from
us) and r(z) the comoving distance of :func:`jaxdipole.cosmology.comoving_distance_mpc_h`.
r(z) is evaluated once on a table of :data:`TABLE_NODES` redshifts and interpolated
linearly: with r'' ~ 1.5e3 Mpc/h at z < 1 and steps dz <= 2.5e-4 the interpolation error,
|r''| dz^2 / 8, is below 2e-5 Mpc/h (tests/sky/test_pair_sums.py::test_distance_table holds it to 1e-4 Mpc/h
against the direct integral), and one compiled call serves a catalogue of any length.
"""

from __future__ import annotations

import numpy as np

from jaxdipole.cosmology import (
    Cosmology,
    comoving_distance_mpc_h,
    conformal_hubble_h_mpc,
    growth,
)
from jaxdipole.sky.catalogues import SkyCatalogue

TABLE_NODES = 4097


def distance_table(cosmo: Cosmology, z_max: float) -> tuple[np.ndarray, np.ndarray]:
    """(z, r(z) in Mpc/h) on TABLE_NODES redshifts from 0 to at least ``z_max``."""
    top = max(1.0, float(z_max) * 1.001)
    z = np.linspace(0.0, top, TABLE_NODES)
    return z, np.asarray(comoving_distance_mpc_h(cosmo, z))


def unit_vectors(ra_deg, dec_deg) -> np.ndarray:
    """n [n_gal, 3] from RA and Dec in degrees."""
    ra, dec = np.radians(ra_deg), np.radians(dec_deg)
    cd = np.cos(dec)
    return np.column_stack([cd * np.cos(ra), cd * np.sin(ra), np.sin(dec)])


def sky_coordinates(p_mpc_h):
    """(r, RA, Dec) of points [..., 3] (Mpc/h, degrees): the inverse of
    :func:`unit_vectors` times r, RA in [0, 360)."""
    p = np.asarray(p_mpc_h, dtype=float)
    r = np.linalg.norm(p, axis=-1)
    ra = np.degrees(np.arctan2(p[..., 1], p[..., 0])) % 360.0
    ra = np.where(ra >= 360.0, 0.0, ra)  # -1e-15 % 360 rounds to 360
    dec = np.degrees(np.arcsin(np.clip(p[..., 2] / r, -1.0, 1.0)))
    return r, ra, dec


def positions_mpc_h(cat: SkyCatalogue, table) -> tuple[np.ndarray, np.ndarray]:
    """(x [n_gal, 3] in Mpc/h, n [n_gal, 3]) for ``cat`` with a :func:`distance_table`."""
    z_nodes, r_nodes = table
    if cat.z.max() > z_nodes[-1]:
        raise ValueError(f"distance table ends at z = {z_nodes[-1]}, below {cat.z.max()}")
    n = unit_vectors(cat.ra_deg, cat.dec_deg)
    r = np.interp(cat.z, z_nodes, r_nodes)
    return r[:, None] * n, n


def background_table(cosmo: Cosmology, z_max: float) -> dict[str, np.ndarray]:
    """z, r (Mpc/h), D, f and calH (h/Mpc) on the TABLE_NODES redshifts of
    :func:`distance_table`: one compiled call of each function whatever the number of
    objects (a stored executable per catalogue length would fill the cache)."""
    z, r = distance_table(cosmo, z_max)
    d, f = (np.asarray(v) for v in growth(cosmo, z))
    return {"z": z, "r": r, "D": d, "f": f, "calH": np.asarray(conformal_hubble_h_mpc(cosmo, z))}


def at_redshift(table: dict, name: str, z) -> np.ndarray:
    """``table[name]`` interpolated linearly to ``z`` (any shape)."""
    z = np.asarray(z, dtype=float)
    return np.interp(z.ravel(), table["z"], table[name]).reshape(z.shape)
