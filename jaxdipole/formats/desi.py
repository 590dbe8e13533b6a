"""DESI's LSS clustering catalogues as the measurement's number counts and randoms.

DESI DR1 writes, per tracer and cap, ``{TARGET}_{NGC|SGC}_clustering.dat.fits`` (the
galaxies) and ``{TARGET}_{NGC|SGC}_{N}_clustering.ran.fits`` (18 random files), each a
table (HDU ``LSS``) with TARGETID, RA, DEC (deg, ICRS), Z, WEIGHT (the product of the
completeness, imaging-systematics and redshift-failure weights) and, where the LSS pipeline
has set them, NX (the expected density, (Mpc/h)^-3) and WEIGHT_FKP = 1 / (1 + NX P0)
(desidatamodel, ``LSScats/VERSION/data_clustering.rst`` and ``random_clustering.rst``).
The caps are several files: :func:`read_lss` concatenates them. The weight an object
carries in the pair sums is one of three, recorded in every output (``WEIGHTINGS``):

    "fkp"          WEIGHT x WEIGHT_FKP   (DESI's weight for clustering statistics)
    "completeness" WEIGHT                (no FKP optimisation)
    "none"         1

With ``fkp_p0`` given, WEIGHT_FKP is computed as 1 / (1 + NX fkp_p0) from each file's NX
rather than read (the same P0 for the data and their randoms, whichever of them carries
the column).

TARGETID encodes the Legacy Surveys object a target came from (desitarget's
``targetid_mask``, py/desitarget/data/targetmask.yaml): OBJID in bits 0-21, BRICKID in
bits 22-41, RELEASE in bits 42-57 (:func:`encode_targetid`), which is how a clustering
catalogue joins the Tractor photometry (formats/legacy.py).
"""

from __future__ import annotations

import numpy as np

from jaxdipole.errors import ConfigError
from jaxdipole.formats._fits import file_list, fits_columns

WEIGHTINGS = ("fkp", "completeness", "none")
# (field, lowest bit, number of bits) of TARGETID (module docstring)
TARGETID_FIELDS = (("objid", 0, 22), ("brickid", 22, 20), ("release", 42, 16))


def encode_targetid(release, brickid, objid) -> np.ndarray:
    """DESI's TARGETID of Legacy Surveys objects (module docstring), int64; a value that
    does not fit its bits is refused naming the field."""
    out = np.zeros(np.shape(objid), dtype=np.int64)
    for name, value in (("objid", objid), ("brickid", brickid), ("release", release)):
        _, shift, bits = next(f for f in TARGETID_FIELDS if f[0] == name)
        v = np.asarray(value).astype(np.int64)
        bad = (v < 0) | (v >= 1 << bits)
        if np.any(bad):
            raise ConfigError(
                f"TARGETID: {name.upper()} = {int(v[bad][0])} does not fit its {bits} bits "
                f"({int(bad.sum())} rows)",
                fields=(name,),
            )
        out |= v << shift
    return out


def decode_targetid(targetid) -> dict[str, np.ndarray]:
    """RELEASE, BRICKID and OBJID of TARGETIDs (the inverse of :func:`encode_targetid`)."""
    t = np.asarray(targetid).astype(np.int64)
    return {name: (t >> shift) & ((1 << bits) - 1) for name, shift, bits in TARGETID_FIELDS}


def lss_weight(columns: dict, weighting: str, path, fkp_p0: float | None = None) -> np.ndarray:
    """The weight an LSS catalogue's rows carry under ``weighting`` (module docstring)."""
    n = len(columns["Z"])
    if weighting == "none":
        return np.ones(n)
    w = np.asarray(columns["WEIGHT"], dtype=float)
    if weighting == "completeness":
        return w
    if fkp_p0 is not None:
        if "NX" not in columns:
            raise ConfigError(
                f"LSS catalogue {str(path)!r}: no NX column to compute WEIGHT_FKP with "
                f"'fkp_p0' = {fkp_p0:g}",
                fields=("fkp_p0",),
            )
        return w / (1.0 + np.asarray(columns["NX"], dtype=float) * fkp_p0)
    if "WEIGHT_FKP" not in columns:
        raise ConfigError(
            f"LSS catalogue {str(path)!r}: no WEIGHT_FKP column for 'weighting' = 'fkp' (give "
            "'fkp_p0' to compute it from NX, or 'completeness' for WEIGHT alone)",
            fields=("weighting", "fkp_p0"),
        )
    return w * np.asarray(columns["WEIGHT_FKP"], dtype=float)


def read_lss(
    paths, weighting: str = "fkp", fkp_p0: float | None = None
) -> tuple[dict[str, np.ndarray], list[dict]]:
    """The rows of DESI LSS clustering catalogues ``paths`` (data or randoms, the caps as
    several files) as the measurement's columns ``ra_deg, dec_deg, z, weight`` and
    ``targetid``, concatenated in the order given; and per file its path and row count."""
    if weighting not in WEIGHTINGS:
        raise ConfigError(
            f"'weighting' = {weighting!r}: one of {', '.join(WEIGHTINGS)}", fields=("weighting",)
        )
    if fkp_p0 is not None and not (
        isinstance(fkp_p0, (int, float)) and np.isfinite(fkp_p0) and fkp_p0 > 0
    ):
        raise ConfigError(f"'fkp_p0' = {fkp_p0!r}: a positive P0 in (Mpc/h)^3", fields=("fkp_p0",))
    if fkp_p0 is not None and weighting != "fkp":
        raise ConfigError(
            f"'fkp_p0' = {fkp_p0:g} is used only with 'weighting' = 'fkp' (now {weighting!r})",
            fields=("fkp_p0", "weighting"),
        )
    paths = file_list(paths, "LSS catalogues", "files")
    parts, record = [], []
    for path in paths:
        need = ["TARGETID", "RA", "DEC", "Z"] + ([] if weighting == "none" else ["WEIGHT"])
        c = fits_columns(path, need, optional=("WEIGHT_FKP", "NX"), what="LSS catalogue")
        parts.append(
            {
                "ra_deg": np.asarray(c["RA"], dtype=float),
                "dec_deg": np.asarray(c["DEC"], dtype=float),
                "z": np.asarray(c["Z"], dtype=float),
                "weight": lss_weight(c, weighting, path, fkp_p0),
                "targetid": np.asarray(c["TARGETID"]).astype(np.int64),
            }
        )
        record.append({"path": str(path), "rows": int(len(c["Z"]))})
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}, record
