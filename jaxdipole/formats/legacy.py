"""Legacy Surveys DR9 Tractor and sweep photometry as the size stage's galaxy columns.

Columns read (legacysurvey.org/dr9/catalogs; a sweep writes the same names in upper case):
RELEASE, BRICKID, OBJID (the object's identity, formats/desi.py's TARGETID), TYPE (the
model: PSF, REX, EXP, DEV, SER, or DUP for a Gaia source fit by another model), FLUX_G/R/Z
(nanomaggies, AB), MW_TRANSMISSION_G/R/Z (the Galactic transmission, linear, from E(B-V)
of SFD98), SHAPE_R (arcsec), SHAPE_E1, SHAPE_E2, MASKBITS, FRACMASKED_G/R/Z, FRACFLUX_G/R/Z.

The conversions:

- AB magnitude corrected for Galactic extinction, m = 22.5 - 2.5 log10(FLUX / MW_TRANSMISSION)
  (a nanomaggy is AB 22.5); a flux <= 0 has no magnitude (NaN; the size stage's cleaning
  drops the row and counts it).
- Half-light radius. Tractor's ellipse (tractor/ellipses.py, ``EllipseE``) has the
  effective radius SHAPE_R along the major axis and SHAPE_R (1 - e) / (1 + e) along the
  minor, e = hypot(SHAPE_E1, SHAPE_E2). The size stage's R is the circularised half-light
  radius (GalSim's convention, the one its mocks and measurers use), the geometric mean of
  the two: R = SHAPE_R sqrt((1 - e) / (1 + e)). A convergence scales both axes alike, and a
  shear leaves the circularised radius unchanged to first order, so this R responds to
  kappa as the estimator assumes; ``radius = "major"`` keeps SHAPE_R as it is.
- A PSF-type object has no size (SHAPE_R = 0): it is dropped, as are DUP objects. This
  selects on apparent size, which the calibration does not re-apply (docs/formats.md).

The quality cuts (``LegacyCuts``) default to DESI's BGS targeting (desitarget's
``notinBGS_mask`` and ``imaging_mask``): FRACMASKED < 0.4 and FRACFLUX < 5 in every band,
MASKBITS bits 1 (BRIGHT), 12 (GALAXY) and 13 (CLUSTER) unset. Every dropped row is counted
under the first cut it fails.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxdipole.errors import ConfigError
from jaxdipole.formats._fits import file_list, fits_columns, stripped
from jaxdipole.formats.desi import encode_targetid

BANDS = ("g", "r", "z")
RADII = ("circularised", "major")
# Tractor's galaxy models; PSF objects have no size and DUP ones are Gaia stars
GALAXY_TYPES = ("REX", "EXP", "DEV", "SER")
# columns carried into the galaxy table where the file has them (per band for *_G/R/Z)
CARRIED = ("EBV", "SERSIC", "PSFSIZE_R", "GALDEPTH_R", "FRACMASKED_R", "FRACFLUX_R")


@dataclasses.dataclass(frozen=True)
class LegacyCuts:
    """Which photometric objects become galaxies of the size sample (module docstring).

    Parameters
    ----------
    maskbits : tuple of int
        MASKBITS bits that reject an object.
    fracmasked_max : float
        Largest FRACMASKED in any band (the fraction of the object's profile in masked
        pixels).
    fracflux_max : float
        Largest FRACFLUX in any band (the neighbours' flux inside the object's profile, as a
        fraction of its own): the blending cut.
    """

    maskbits: tuple[int, ...] = (1, 12, 13)
    fracmasked_max: float = 0.4
    fracflux_max: float = 5.0

    def __post_init__(self):
        bits = tuple(self.maskbits)
        if not all(isinstance(b, (int, np.integer)) and 0 <= b < 32 for b in bits):
            raise ConfigError(
                f"'maskbits' = {list(bits)}: bit numbers in [0, 31]", fields=("maskbits",)
            )
        object.__setattr__(self, "maskbits", tuple(int(b) for b in bits))
        for name in ("fracmasked_max", "fracflux_max"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ConfigError(f"'{name}' = {v!r}: a positive number", fields=(name,))

    def as_dict(self) -> dict:
        return {**dataclasses.asdict(self), "maskbits": list(self.maskbits)}


def ab_magnitude(flux_nanomaggies, transmission) -> np.ndarray:
    """Extinction-corrected AB magnitude of a flux in nanomaggies (module docstring); NaN
    where the flux or the transmission is not positive."""
    f = np.asarray(flux_nanomaggies, dtype=float)
    t = np.asarray(transmission, dtype=float)
    ok = (f > 0) & (t > 0)
    out = np.full(f.shape, np.nan)
    out[ok] = 22.5 - 2.5 * np.log10(f[ok] / t[ok])
    return out


def half_light_radius(shape_r, e1, e2, radius: str = "circularised") -> np.ndarray:
    """R [arcsec] from Tractor's SHAPE_R, SHAPE_E1, SHAPE_E2 (module docstring)."""
    if radius not in RADII:
        raise ConfigError(f"'radius' = {radius!r}: one of {', '.join(RADII)}", fields=("radius",))
    r = np.asarray(shape_r, dtype=float)
    if radius == "major":
        return r
    e = np.minimum(np.hypot(np.asarray(e1, dtype=float), np.asarray(e2, dtype=float)), 1.0)
    return r * np.sqrt((1.0 - e) / (1.0 + e))


def _need() -> list[str]:
    per_band = ("FLUX", "MW_TRANSMISSION", "FRACMASKED", "FRACFLUX")
    return ["RELEASE", "BRICKID", "OBJID", "TYPE", "RA", "DEC", "SHAPE_R", "SHAPE_E1",
            "SHAPE_E2", "MASKBITS"] + [f"{c}_{b.upper()}" for c in per_band for b in BANDS]  # fmt: skip


def read_photometry(paths, cuts: LegacyCuts = LegacyCuts(), radius: str = "circularised"):
    """The galaxies of Tractor or sweep files ``paths`` that pass ``cuts``: (columns
    ``targetid, ra_deg, dec_deg, mag_g, mag_r, mag_z, r_half_arcsec`` and the carried ones
    in lower case, the dropped rows counted per cut, the rows read per file)."""
    paths = file_list(paths, "photometry", "photometry")
    half_light_radius(1.0, 0.0, 0.0, radius)  # the option is checked before any file is read
    parts, record = [], []
    dropped = {
        "type PSF or DUP": 0,
        "MASKBITS " + ",".join(map(str, cuts.maskbits)): 0,
        f"FRACMASKED >= {cuts.fracmasked_max:g}": 0,
        f"FRACFLUX >= {cuts.fracflux_max:g}": 0,
    }
    for path in paths:
        c = fits_columns(path, _need(), optional=CARRIED, what="photometry")
        n = len(c["OBJID"])
        record.append({"path": str(path), "rows": int(n)})
        types = stripped(c["TYPE"])
        bitmask = sum(1 << b for b in cuts.maskbits)
        fracmasked = np.max([c[f"FRACMASKED_{b.upper()}"] for b in BANDS], axis=0)
        fracflux = np.max([c[f"FRACFLUX_{b.upper()}"] for b in BANDS], axis=0)
        fails = [
            ~np.isin(types, GALAXY_TYPES),
            (np.asarray(c["MASKBITS"]).astype(np.int64) & bitmask) != 0,
            ~(fracmasked < cuts.fracmasked_max),
            ~(fracflux < cuts.fracflux_max),
        ]
        bad = np.zeros(n, dtype=bool)
        for why, fail in zip(dropped, fails):
            dropped[why] += int(np.count_nonzero(fail & ~bad))
            bad |= fail
        keep = ~bad
        part = {
            "targetid": encode_targetid(c["RELEASE"][keep], c["BRICKID"][keep], c["OBJID"][keep]),
            "ra_deg": np.asarray(c["RA"][keep], dtype=float),
            "dec_deg": np.asarray(c["DEC"][keep], dtype=float),
        }
        for b in BANDS:
            u = b.upper()
            part[f"mag_{b}"] = ab_magnitude(c[f"FLUX_{u}"][keep], c[f"MW_TRANSMISSION_{u}"][keep])
        part["r_half_arcsec"] = half_light_radius(
            c["SHAPE_R"][keep], c["SHAPE_E1"][keep], c["SHAPE_E2"][keep], radius
        )
        for name in CARRIED:
            part[name.lower()] = (
                np.asarray(c[name][keep], dtype=float) if name in c else np.full(keep.sum(), np.nan)
            )
        parts.append(part)
    out = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    return out, dropped, record
