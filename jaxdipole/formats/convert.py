"""A survey's own files converted to the package's catalogues, each with a record of how.

Three conversions (docs/formats.md):

- ``desi-lss``: DESI LSS clustering catalogues (data or randoms, the caps as several files)
  to a number-count or random catalogue of ``jaxdipole measure`` (ra_deg, dec_deg, z,
  weight, targetid; formats/desi.py).
- ``desi-legacy``: DESI's clustering catalogue (TARGETID, RA, DEC, Z) joined by TARGETID
  with Legacy Surveys Tractor or sweep photometry (formats/legacy.py) to the galaxy
  catalogue of ``jaxdipole kappa`` (z, mag_g, mag_r, mag_z, r_half_arcsec, and ra_deg,
  dec_deg, targetid, which ``kappa --carry targetid`` keeps beside kappa_hat).
- ``desi-lsst``: the same galaxy catalogue from LSST Object tables (formats/lsst.py), each
  DESI target matched to its nearest object on the sky.

The table is written as FITS (.fits) or CSV (.csv), by a temporary name renamed at the
end, and beside it ``<name>.json``: the conversion, its options, every input file's path,
rows and SHA-256, and every row dropped, by reason. A table is never half written, and the
conversion is cheap beside what reads it, so a killed conversion is simply run again.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from jaxdipole._io import _replacing, file_sha256, write_text_atomic
from jaxdipole._version import __version__
from jaxdipole.errors import ConfigError
from jaxdipole.formats.desi import read_lss
from jaxdipole.formats.legacy import LegacyCuts, read_photometry
from jaxdipole.formats.lsst import LSSTCAM_PIXEL_ARCSEC, match_on_sky, read_objects

CONVERSIONS = ("desi-lss", "desi-legacy", "desi-lsst")
SUFFIXES = (".fits", ".csv")


def write_table(path, columns: dict[str, np.ndarray]) -> None:
    """``columns`` (equal lengths) as a FITS or CSV table by ``path``'s suffix, atomically;
    integer columns stay integers (a 64-bit TARGETID is exact in either format)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise ConfigError(
            f"'out' = {str(path)!r}: a .fits or .csv file (the table's format)", fields=("out",)
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    with _replacing(path) as tmp:
        if suffix == ".fits":
            from astropy.table import Table

            # astropy picks the format by the name; the temporary's suffix is the path's
            Table({n: np.asarray(columns[n]) for n in names}).write(tmp, format="fits")
        else:
            fmt = ["%d" if np.asarray(columns[n]).dtype.kind in "iu" else "%.17g" for n in names]
            data = np.column_stack([np.asarray(columns[n], dtype=object) for n in names])
            np.savetxt(tmp, data, fmt=fmt, delimiter=",", header=",".join(names), comments="")


def join_on_targetid(left, right, what: tuple[str, str]) -> tuple[np.ndarray, np.ndarray]:
    """(indices into ``left``, indices into ``right``) of the TARGETIDs both hold, in
    ``left``'s order; a TARGETID twice in either is refused (the join would be ambiguous)."""
    for ids, name in ((left, what[0]), (right, what[1])):
        u, counts = np.unique(ids, return_counts=True)
        if np.any(counts > 1):
            raise ConfigError(
                f"{name}: TARGETID {int(u[counts > 1][0])} is in {int(counts.max())} rows "
                f"({int(np.count_nonzero(counts > 1))} repeated TARGETIDs); each object once",
                fields=(name.split()[0],),
            )
    order = np.argsort(right, kind="stable")
    pos = np.searchsorted(right, left, sorter=order)
    pos = np.minimum(pos, len(right) - 1)
    hit = order[pos]
    found = right[hit] == left
    return np.flatnonzero(found), hit[found]


def _joined(spec: dict, i, imaging: dict, j) -> dict:
    """The galaxy table of a join: the clustering catalogue's identity, position and
    redshift (rows ``i``), then the imaging's other columns (rows ``j``)."""
    own = ("targetid", "ra_deg", "dec_deg", "z")
    return {
        **{k: spec[k][i] for k in own},
        **{k: v[j] for k, v in imaging.items() if k not in own},
    }


def _inputs(record: list[dict]) -> list[dict]:
    return [{**r, "sha256": file_sha256(r["path"])} for r in record]


def _write(out, columns: dict, info: dict) -> dict:
    out = Path(out)
    write_table(out, columns)
    info = {"jaxdipole_version": __version__, "table": str(out), "rows": int(len(columns["z"])),
            "columns": list(columns), **info}  # fmt: skip
    write_text_atomic(out.with_name(out.name + ".json"), json.dumps(info, indent=1))
    return info


def convert_desi_lss(files, out, weighting: str = "fkp", fkp_p0: float | None = None) -> dict:
    """DESI LSS clustering catalogues ``files`` to a measurement catalogue at ``out``
    (module docstring; ``fkp_p0``: WEIGHT_FKP from NX, formats/desi.py); returns the record
    written beside it."""
    columns, record = read_lss(files, weighting, fkp_p0)
    fkp = "WEIGHT_FKP" if fkp_p0 is None else f"1 / (1 + NX {fkp_p0:g})"
    return _write(
        out,
        columns,
        {
            "conversion": "desi-lss",
            "options": {"weighting": weighting, "fkp_p0": fkp_p0},
            "weight": {"fkp": f"WEIGHT * {fkp}", "completeness": "WEIGHT", "none": "1"}[weighting],
            "inputs": _inputs(record),
            "dropped": {},
        },
    )


def convert_desi_legacy(
    clustering, photometry, out, cuts: LegacyCuts = LegacyCuts(), radius: str = "circularised"
) -> dict:
    """DESI clustering catalogues ``clustering`` joined with the Legacy Surveys photometry
    ``photometry`` to a galaxy catalogue of the size stage at ``out`` (module docstring)."""
    spec, spec_record = read_lss(clustering, "none")
    phot, dropped, phot_record = read_photometry(photometry, cuts, radius)
    i, j = join_on_targetid(
        spec["targetid"], phot["targetid"], ("clustering catalogues", "photometry files")
    )
    if len(i) == 0:
        raise ConfigError(
            f"no TARGETID of the {len(spec['z'])} clustering rows is among the "
            f"{len(phot['targetid'])} photometric galaxies kept: the wrong files, or a "
            "clustering catalogue not made from this photometry's release",
            fields=("clustering", "photometry"),
        )
    columns = _joined(spec, i, phot, j)
    return _write(
        out,
        columns,
        {
            "conversion": "desi-legacy",
            "options": {"radius": radius, "cuts": cuts.as_dict()},
            "magnitudes": "22.5 - 2.5 log10(FLUX / MW_TRANSMISSION), AB, extinction-corrected",
            "r_half_arcsec": {
                "circularised": "SHAPE_R sqrt((1 - e) / (1 + e)), e = hypot(SHAPE_E1, SHAPE_E2)",
                "major": "SHAPE_R",
            }[radius],
            "inputs": {"clustering": _inputs(spec_record), "photometry": _inputs(phot_record)},
            "dropped": {
                **{f"photometry: {k}": v for k, v in dropped.items()},
                "clustering: TARGETID not among the kept photometric galaxies": int(
                    len(spec["z"]) - len(i)
                ),
            },
        },
    )


def convert_desi_lsst(
    clustering,
    objects,
    out,
    extinction: dict | None,
    match_arcsec: float = 1.0,
    size_band: str = "r",
    pixel_arcsec: float = LSSTCAM_PIXEL_ARCSEC,
) -> dict:
    """DESI clustering catalogues ``clustering`` matched on the sky with the LSST Object
    tables ``objects`` to a galaxy catalogue of the size stage at ``out`` (module docstring,
    formats/lsst.py)."""
    spec, spec_record = read_lss(clustering, "none")
    objs, dropped, obj_record = read_objects(objects, extinction, size_band, pixel_arcsec)
    i, j, ambiguous = match_on_sky(
        spec["ra_deg"], spec["dec_deg"], objs["ra_deg"], objs["dec_deg"], match_arcsec
    )
    if len(i) == 0:
        raise ConfigError(
            f"no clustering target of {len(spec['z'])} has an LSST object kept within "
            f"{match_arcsec:g} arcsec: the wrong files or another part of the sky",
            fields=("clustering", "objects"),
        )
    columns = _joined(spec, i, objs, j)
    return _write(
        out,
        columns,
        {
            "conversion": "desi-lsst",
            "options": {
                "extinction": extinction,
                "match_arcsec": match_arcsec,
                "size_band": size_band,
                "pixel_arcsec": pixel_arcsec,
            },
            "magnitudes": "31.4 - 2.5 log10(cModelFlux / nJy)"
            + (" - R_b ebv" if extinction else " (not corrected for extinction)"),
            "r_half_arcsec": "pixel_arcsec sqrt(2 ln 2) det(I - I_PSF)^(1/4), the "
            f"{size_band}-band adaptive moments",
            "inputs": {"clustering": _inputs(spec_record), "objects": _inputs(obj_record)},
            "dropped": {
                **{f"objects: {k}": v for k, v in dropped.items()},
                f"clustering: no kept LSST object within {match_arcsec:g} arcsec": int(
                    len(spec["z"]) - len(i) - ambiguous
                ),
                "clustering: nearest object shared with another target": ambiguous,
            },
        },
    )
