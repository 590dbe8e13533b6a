"""Small synthetic files in the surveys' own schemas, written by the project for the tests
(nothing here is survey data): DESI LSS clustering catalogues and randoms (desidatamodel's
LSScats data_clustering / random_clustering columns, HDU LSS) and Legacy Surveys DR9 Tractor
(lower-case names) and sweep (upper-case) photometry. Each writer returns the truth it
planted, so a test compares a conversion with what went in."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from astropy.io import fits
from astropy.table import Table

# a DR9 south RELEASE (DECam) and a north one (BASS/MzLS)
RELEASES = (9010, 9011)


def targetids(release, brickid, objid) -> np.ndarray:
    """TARGETID by Python's arbitrary-precision integers, bit field by bit field (the
    package's int64 encoder is what the tests check against this)."""
    return np.array(
        [int(o) + (int(b) << 22) + (int(r) << 42) for r, b, o in zip(release, brickid, objid)],
        dtype=np.int64,
    )


def _write(path: Path, columns: dict, extname: str) -> Path:
    hdu = fits.BinTableHDU(Table(columns), name=extname)
    fits.HDUList([fits.PrimaryHDU(), hdu]).writeto(path, overwrite=True)
    return path


def objects(n: int, seed: int) -> dict:
    """The photometric objects' truth: identity, position, type, fluxes, shapes, quality."""
    rng = np.random.default_rng(seed)
    release = rng.choice(RELEASES, n)
    brickid = rng.integers(1, 662174, n)
    objid = rng.integers(0, 5000, n)
    mag = {b: rng.uniform(15.0, 19.5, n) + d for b, d in (("g", 0.8), ("r", 0.0), ("z", -0.4))}
    trans = {b: rng.uniform(0.8, 0.99, n).astype(np.float32) for b in "grz"}
    # observed flux in nanomaggies: the extinction-corrected magnitude dimmed by transmission
    flux = {b: (10 ** ((22.5 - mag[b]) / 2.5) * trans[b]).astype(np.float32) for b in "grz"}
    types = rng.choice(np.array(["REX", "EXP", "DEV", "SER", "PSF", "DUP"]), n, p=[.3, .3, .15, .15, .05, .05])  # fmt: skip
    shape_r = np.where(np.isin(types, ["PSF", "DUP"]), 0.0, rng.uniform(0.5, 5.0, n))
    e1 = np.where(types == "REX", 0.0, rng.uniform(-0.5, 0.5, n))
    e2 = np.where(types == "REX", 0.0, rng.uniform(-0.5, 0.5, n))
    maskbits = np.where(rng.random(n) < 0.05, 1 << rng.choice([1, 12, 13, 5]), 0).astype(np.int16)
    fracmasked = rng.uniform(0.0, 0.5, (3, n)).astype(np.float32)
    fracflux = rng.exponential(1.0, (3, n)).astype(np.float32)
    return {
        "release": release.astype(np.int16), "brickid": brickid.astype(np.int32),
        "objid": objid.astype(np.int32), "type": types, "mag": mag, "trans": trans,
        "flux": flux, "shape_r": shape_r.astype(np.float32), "e1": e1.astype(np.float32),
        "e2": e2.astype(np.float32), "maskbits": maskbits, "fracmasked": fracmasked,
        "fracflux": fracflux, "ra": rng.uniform(150.0, 160.0, n), "dec": rng.uniform(0.0, 5.0, n),
        "ebv": rng.uniform(0.01, 0.1, n).astype(np.float32),
    }  # fmt: skip


def write_photometry(path: Path, truth: dict, rows, upper: bool) -> Path:
    """Tractor (``upper`` False: lower-case names) or sweep (True) file of ``rows``."""
    c = {
        "release": truth["release"][rows], "brickid": truth["brickid"][rows],
        "brickname": np.array(["1550p025"] * len(rows)), "objid": truth["objid"][rows],
        "brick_primary": np.ones(len(rows), dtype=bool), "maskbits": truth["maskbits"][rows],
        "type": truth["type"][rows], "ra": truth["ra"][rows], "dec": truth["dec"][rows],
        "ebv": truth["ebv"][rows],
    }  # fmt: skip
    for i, b in enumerate("grz"):
        c[f"flux_{b}"] = truth["flux"][b][rows]
        c[f"mw_transmission_{b}"] = truth["trans"][b][rows]
        c[f"fracmasked_{b}"] = truth["fracmasked"][i][rows]
        c[f"fracflux_{b}"] = truth["fracflux"][i][rows]
        c[f"psfsize_{b}"] = np.full(len(rows), 1.3, dtype=np.float32)
        c[f"galdepth_{b}"] = np.full(len(rows), 2000.0, dtype=np.float32)
    c["shape_r"], c["shape_e1"], c["shape_e2"] = (truth[k][rows] for k in ("shape_r", "e1", "e2"))
    c["sersic"] = np.where(truth["type"][rows] == "SER", 2.5, 0.0).astype(np.float32)
    if upper:
        c = {k.upper(): v for k, v in c.items()}
    return _write(path, c, "CATALOG" if not upper else "SWEEP")


def write_clustering(path: Path, targetid, z, ra, dec, seed: int, fkp: bool = True) -> Path:
    """A ``{TARGET}_{CAP}_clustering.dat.fits``-like file; without ``fkp``, no NX and
    WEIGHT_FKP (as a random file of the data model)."""
    rng = np.random.default_rng(seed)
    n = len(z)
    weight = rng.uniform(1.0, 1.3, n)
    c = {
        "TARGETID": np.asarray(targetid, dtype=np.int64), "Z": z, "NTILE": np.ones(n, np.int64),
        "RA": ra, "DEC": dec, "PHOTSYS": np.array(["S"] * n), "WEIGHT_ZFAIL": np.ones(n),
        "WEIGHT_SYS": np.ones(n), "WEIGHT": weight, "WEIGHT_COMP": weight,
    }  # fmt: skip
    if fkp:
        nx = rng.uniform(1e-3, 5e-3, n)
        c["NX"], c["WEIGHT_FKP"] = nx, 1.0 / (1.0 + nx * 7000.0)
    return _write(path, c, "LSS")


def write_lsst_objects(path: Path, ra, dec, mag, r_half_arcsec, psf_sigma_pix, ebv, seed,
                       extended=None) -> Path:  # fmt: skip
    """An LSST Object table (sdm_schemas dp1.yaml's Object columns) of round Gaussian
    galaxies of half-light radius ``r_half_arcsec`` seen through a round Gaussian PSF of
    ``psf_sigma_pix`` (0.2" pixels): the moments are exact, sigma^2 = (R / sqrt(2 ln 2))^2
    plus the PSF's; fluxes in nJy of the magnitudes ``mag`` (per band) dimmed by
    3 x ebv mag in every band."""
    rng = np.random.default_rng(seed)
    n = len(ra)
    sigma_pix = np.asarray(r_half_arcsec) / np.sqrt(2 * np.log(2)) / 0.2
    c = {"objectId": rng.integers(1, 2**62, n, dtype=np.int64), "coord_ra": ra, "coord_dec": dec,
         "refExtendedness": np.ones(n) if extended is None else extended, "ebv": ebv}  # fmt: skip
    for b in "grz":
        c[f"{b}_cModelFlux"] = 10 ** ((31.4 - (mag[b] + 3.0 * ebv)) / 2.5)
    for b in "gri":
        c[f"{b}_ixx"] = c[f"{b}_iyy"] = sigma_pix**2 + psf_sigma_pix**2
        c[f"{b}_ixy"] = np.zeros(n)
        c[f"{b}_ixxPSF"] = c[f"{b}_iyyPSF"] = np.full(n, psf_sigma_pix**2)
        c[f"{b}_ixyPSF"] = np.zeros(n)
    return _write(path, c, "OBJECT")
