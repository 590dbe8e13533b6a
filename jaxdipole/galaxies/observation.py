"""How an intrinsic galaxy is seen: its observables from its rest-frame properties, at its
own redshift or moving with a peculiar velocity (docs/sizes.md, "The response to a
peculiar velocity").

Both mock families (``galaxies/mock.py``, ``galaxies/independent.py``) draw galaxies as
:class:`Intrinsic` properties at their background redshift z (0.1r absolute magnitude M,
rest colour 0.1(g - r), half-light radius R in physical kpc) and observe them here, with
one law:

    z_obs = z + (1 + z) v,                        v = v_par / c (outward positive),
    theta = R / D_A(z),
    r     = M + 5 log10[(1 + z_obs)^2 D_A(z)] + 25 + K_r(z_obs, c),
    g - r = c + K_g(z_obs, c) - K_r(z_obs, c),

the source's angular-diameter distance that of its position (to first order a radial
velocity does not change it), its luminosity distance (1 + z_obs)^2 D_A by Etherington's
reciprocity with the redshift the photons carry, and the K-corrections at that redshift.
Nothing here writes the Doppler convergence down: a survey infers D_A(z_obs), and
ln[D_A(z_obs) / D_A(z)] = (d ln D_A / dz) (1 + z) v = (1/(r calH) - 1) v, the paper's
Eq. (kappa_v) to first order (docs/sizes.md derives it), so a mock observed this way
carries the Doppler magnification without being told it: what a test of the estimator's
response to a velocity needs.

With v = 0 the observables are those of a galaxy at rest, bit for bit what the mocks drew
before this module existed (tests/galaxies/test_observe.py).

:func:`placed_at` is the same law run on a survey's catalogue: each galaxy's rest-frame
properties recovered with the K-correction model and seen from another redshift at rest,
what the population at z looks like at z + dz (the redshift response of
``sizes/estimators/velocity.py``).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import numpy as np

from jaxdipole.cosmology import Cosmology, comoving_distance_mpc_h
from jaxdipole.errors import ConfigError
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.catalogue import Catalogue

_ARCSEC_PER_RAD = 180.0 / math.pi * 3600.0


@dataclasses.dataclass(frozen=True)
class Intrinsic:
    """Galaxies' rest-frame properties at their background redshift, arrays [n]: ``z``,
    0.1r absolute magnitude ``m_abs`` (M - 5 log10 h), rest colour ``colour`` 0.1(g - r),
    half-light radius ``r_kpc`` (physical kpc), the standard normal ``rz_noise`` of the
    observed r - z relation's scatter, and ``sigma_v_km_s`` (NaN where none)."""

    z: np.ndarray
    m_abs: np.ndarray
    colour: np.ndarray
    r_kpc: np.ndarray
    rz_noise: np.ndarray
    sigma_v_km_s: np.ndarray
    source: str = ""

    def __len__(self) -> int:
        return int(self.z.shape[0])


def r_minus_z(r_z: dict, z, g_r, noise):
    """Observed r - z from observed g - r at z through the mock's [r_z] table (intercept,
    slope and scatter linear in z between nodes), ``noise`` its standard normal draw."""
    return (
        np.interp(z, r_z["z"], r_z["intercept"])
        + np.interp(z, r_z["z"], r_z["slope"]) * g_r
        + np.interp(z, r_z["z"], r_z["scatter"]) * noise
    )


def angular_diameter_distance_kpc(cosmo: Cosmology, z):
    """D_A(z) in physical kpc (true h)."""
    return np.asarray(comoving_distance_mpc_h(cosmo, z)) / (1 + z) / cosmo.h * 1e3


def _bands(model, cosmo, z, z_obs, intrinsic):
    """(r, g - r, half-light radius in arcsec) of galaxies at background redshift ``z``
    whose photons arrive at ``z_obs``, less the Doppler term of the luminosity distance."""
    k_r = np.asarray(sel.k_correction(model.k_correction["r"], z_obs, intrinsic.colour))
    k_g = np.asarray(sel.k_correction(model.k_correction["g"], z_obs, intrinsic.colour))
    mag_r = intrinsic.m_abs + np.asarray(sel.distance_modulus(cosmo, z)) + k_r
    g_r = intrinsic.colour + k_g - k_r
    r_arcsec = intrinsic.r_kpc / angular_diameter_distance_kpc(cosmo, z) * _ARCSEC_PER_RAD
    return mag_r, g_r, r_arcsec


def observe(
    model: sel.GalaxyModel,
    r_z: dict,
    intrinsic: Intrinsic,
    cosmo: Cosmology,
    v_over_c=None,
    source: str | None = None,
) -> Catalogue:
    """The catalogue of ``intrinsic`` seen with line-of-sight velocities ``v_over_c``
    (v_par / c per galaxy or one number; None: at rest), by the module docstring's law;
    ``model`` gives the K-corrections, ``r_z`` the r - z table. No selection is applied."""
    z = intrinsic.z
    if v_over_c is None:
        z_obs, dm_doppler = z, 0.0
    else:
        v = np.broadcast_to(np.asarray(v_over_c, dtype=float), z.shape)
        if not np.all(np.abs(v) < 0.01):
            raise ConfigError(
                f"observe: |v_over_c| up to {float(np.max(np.abs(v))):g}; the first-order "
                "law needs |v_par / c| < 0.01 (3000 km/s)"
            )
        z_obs = z + (1 + z) * v
        # (1 + z_obs)^2 in place of (1 + z)^2 in the luminosity distance
        dm_doppler = 10.0 * np.log10((1 + z_obs) / (1 + z))
    mag_r, g_r, r_arcsec = _bands(model, cosmo, z, z_obs, intrinsic)
    mag_r = mag_r + dm_doppler
    return Catalogue(
        z=z_obs,
        mag_g=mag_r + g_r,
        mag_r=mag_r,
        mag_z=mag_r - r_minus_z(r_z, z_obs, g_r, intrinsic.rz_noise),
        r_half_arcsec=r_arcsec,
        sigma_v_km_s=intrinsic.sigma_v_km_s,
        source=intrinsic.source if source is None else source,
    )


def rest_frame(model: sel.GalaxyModel, cat: Catalogue, cosmo: Cosmology) -> Intrinsic:
    """The rest-frame properties of a catalogue's galaxies, taken at rest at their observed
    redshift: rest colour by inverting g - r = c + K_g(z, c) - K_r(z, c)
    (:func:`sel.rest_colour`), M = r - DM(z) - K_r(z, c), R = theta D_A(z). ``rz_noise`` is
    NaN: :func:`placed_at` holds the observed r - z instead."""
    z = np.asarray(cat.z, dtype=float)
    colour = np.asarray(sel.rest_colour(model, z, cat.mag_g - cat.mag_r))
    k_r = np.asarray(sel.k_correction(model.k_correction["r"], z, colour))
    return Intrinsic(
        z=z,
        m_abs=cat.mag_r - np.asarray(sel.distance_modulus(cosmo, z)) - k_r,
        colour=colour,
        r_kpc=cat.r_half_arcsec * angular_diameter_distance_kpc(cosmo, z) / _ARCSEC_PER_RAD,
        rz_noise=np.full(len(z), np.nan),
        sigma_v_km_s=cat.sigma_v_km_s,
        source=cat.source,
    )


@jax.jit
def _moved(model, cosmo, z, mag_r, g_r, theta, dz):
    """(r, g - r, theta) at z + dz of galaxies seen at z, rest-frame properties held: the
    arithmetic of :func:`rest_frame` and :func:`_bands` in one compiled program (op by op
    it is ~50 small compilations per catalogue length, 1 s of a kappa run)."""
    colour = sel.rest_colour(model, z, g_r)
    k_r0 = sel.k_correction(model.k_correction["r"], z, colour)
    m_abs = mag_r - sel.distance_modulus(cosmo, z) - k_r0
    z_new = z + dz

    def d_a(zz):
        return comoving_distance_mpc_h(cosmo, zz) / (1 + zz)

    k_r = sel.k_correction(model.k_correction["r"], z_new, colour)
    k_g = sel.k_correction(model.k_correction["g"], z_new, colour)
    return (
        m_abs + sel.distance_modulus(cosmo, z_new) + k_r,
        colour + k_g - k_r,
        theta * d_a(z) / d_a(z_new),
    )


def placed_at(model: sel.GalaxyModel, cat: Catalogue, dz: float, cosmo: Cosmology) -> Catalogue:
    """The catalogue's galaxies moved from z to z + ``dz`` at rest, their rest-frame
    properties held (:func:`rest_frame`'s; the K-corrections of ``model``): size x
    D_A(z) / D_A(z + dz), r and g by the module docstring's law, r - z and sigma_v as
    observed (no K-correction model of the z band: it enters only BGS's loose
    -1 < r - z < 4 cut)."""
    if not abs(dz) < 0.05:
        raise ConfigError(f"placed_at: dz = {dz!r}: must be a small shift, |dz| < 0.05")
    z = np.asarray(cat.z, dtype=float)
    mag_r, g_r, r_arcsec = (
        np.asarray(a)
        for a in _moved(model, cosmo, z, cat.mag_r, cat.mag_g - cat.mag_r, cat.r_half_arcsec, dz)
    )
    z_new = z + dz
    return Catalogue(
        z=z_new,
        mag_g=mag_r + g_r,
        mag_r=mag_r,
        mag_z=cat.mag_z + (mag_r - cat.mag_r),
        r_half_arcsec=r_arcsec,
        sigma_v_km_s=cat.sigma_v_km_s,
        source=f"{cat.source} placed at z + {dz:g}",
    )
