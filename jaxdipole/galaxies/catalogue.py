"""Galaxy catalogues for the size-noise stage: reading, cleaning, and the BGS Bright cut.

A catalogue needs five columns, named here

    z, mag_g, mag_r, mag_z (apparent AB magnitudes), r_half_arcsec (half-light radius),

and a column mapping tells which of the file's columns they are; an optional sixth,
``sigma_v_km_s`` (the stellar velocity dispersion a spectrum measures for early-type
galaxies, NaN where not measured), feeds the fundamental-plane and likelihood kappa
estimators (sizes/estimators/calibrated.py, sizes/estimators/optimal.py). ``COSMODC2`` is the
mapping for cosmoDC2 through GCRCatalogs' schema (``redshift``, the unlensed
``mag_true_<band>_lsst``, and ``size_true``, the unlensed half-light radius of the major
axis in arcsec), so a user with cosmoDC2 runs the stage on it unchanged.

Formats by suffix: .csv (NumPy), .fits/.fit (astropy), .h5/.hdf5 (h5py, datasets at the
top level), .parquet (pyarrow). The three binary readers are optional imports with a
clear error. Rows with a missing or unphysical value are dropped and counted by reason
(:func:`clean`); nothing is used silently.
"""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import numpy as np

from jaxdipole._tables import read_columns
from jaxdipole.errors import ConfigError

COLUMNS = ("z", "mag_g", "mag_r", "mag_z", "r_half_arcsec")
OPTIONAL = ("sigma_v_km_s",)  # read when the file has it; NaN where absent
IDENTITY = {c: c for c in COLUMNS + OPTIONAL}
COSMODC2 = {
    "z": "redshift",
    "mag_g": "mag_true_g_lsst",
    "mag_r": "mag_true_r_lsst",
    "mag_z": "mag_true_z_lsst",
    "r_half_arcsec": "size_true",
}
MAPPINGS = {"identity": IDENTITY, "cosmodc2": COSMODC2}
# Larger than any galaxy's half-light radius a BGS-like catalogue holds (the mock's largest
# is 83 arcsec, at z = 0.01; at z >= 0.1 below 20); a stamp sized for a much larger R would
# not fit in memory (GalSim sizes stamps by R: 1e5 arcsec asked for 512 TiB).
R_HALF_MAX_ARCSEC = 120.0
# BGS Bright (the paper, Section 3.1): r < 19.5, -1 < g - r < 4, -1 < r - z < 4
BGS_BRIGHT = {"r_max": 19.5, "gr_range": (-1.0, 4.0), "rz_range": (-1.0, 4.0)}


@dataclasses.dataclass(frozen=True)
class Catalogue:
    """Galaxies as NumPy arrays of equal length (columns of ``COLUMNS``, and
    ``sigma_v_km_s``, all NaN when not given)."""

    z: np.ndarray
    mag_g: np.ndarray
    mag_r: np.ndarray
    mag_z: np.ndarray
    r_half_arcsec: np.ndarray
    source: str = ""
    sigma_v_km_s: np.ndarray | None = None

    def __post_init__(self):
        if self.sigma_v_km_s is None:
            object.__setattr__(self, "sigma_v_km_s", np.full(np.shape(self.z), np.nan))
        n = {c: np.shape(getattr(self, c)) for c in COLUMNS + OPTIONAL}
        if len(set(n.values())) != 1 or len(next(iter(n.values()))) != 1:
            raise ConfigError(
                f"catalogue {self.source!r}: columns must be 1-d and of equal length, got {n}"
            )

    def __len__(self) -> int:
        return int(self.z.shape[0])

    def has(self, column: str) -> bool:
        """False for a band the catalogue does not carry (every value NaN, as the mock's z)."""
        return not np.all(np.isnan(getattr(self, column)))

    def digest(self) -> str:
        """SHA-256 of the columns' values (float64, in order): what a run given the
        catalogue in memory is keyed on, as a file's run is on its bytes."""
        h = hashlib.sha256()
        for c in COLUMNS + OPTIONAL:
            h.update(c.encode())
            h.update(np.ascontiguousarray(getattr(self, c), dtype=np.float64).tobytes())
        return h.hexdigest()

    def take(self, mask) -> Catalogue:
        return Catalogue(
            **{c: getattr(self, c)[mask] for c in COLUMNS + OPTIONAL}, source=self.source
        )


def read_catalogue(path, mapping: dict[str, str] | str = "identity") -> Catalogue:
    """Read ``path`` with a column ``mapping`` (ours -> the file's, or a name in MAPPINGS)."""
    path = Path(path)
    if isinstance(mapping, str):
        if mapping not in MAPPINGS:
            raise ConfigError(
                f"catalogue column mapping {mapping!r}: must be one of {', '.join(MAPPINGS)} or a dict"
            )
        mapping = MAPPINGS[mapping]
    bad = sorted(set(COLUMNS) - set(mapping))
    if bad:
        raise ConfigError(f"catalogue column mapping: no entry for {bad}")
    if not path.exists():
        raise ConfigError(f"catalogue {path}: no such file")
    cols = read_columns(path, [mapping[c] for c in COLUMNS])
    extra = {}
    for c in OPTIONAL:
        try:
            extra[c] = read_columns(path, [mapping.get(c, c)])[mapping.get(c, c)]
        except ConfigError:
            pass  # the optional column is absent
    cat = Catalogue(**{c: cols[mapping[c]] for c in COLUMNS}, **extra, source=str(path))
    if len(cat) == 0:
        raise ConfigError(f"catalogue {path}: no rows (a header line only)")
    return cat


def bad_rows(cat: Catalogue) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(mask of the rows :func:`clean` drops, the dropped rows' indices per reason): a row
    is listed under the first reason it meets, in :func:`clean`'s order."""
    present = [c for c in COLUMNS if c in ("z", "mag_r", "r_half_arcsec") or cat.has(c)]
    mags = [c for c in ("mag_g", "mag_r", "mag_z") if c in present]
    with np.errstate(invalid="ignore"):
        reasons = {
            "non-finite value": ~np.all([np.isfinite(getattr(cat, c)) for c in present], axis=0),
            "z <= 0": ~(cat.z > 0),
            "r_half_arcsec <= 0": ~(cat.r_half_arcsec > 0),
            f"r_half_arcsec > {R_HALF_MAX_ARCSEC:g}": cat.r_half_arcsec > R_HALF_MAX_ARCSEC,
            "sigma_v_km_s <= 0": cat.sigma_v_km_s <= 0,  # NaN (not measured) is kept
            "magnitude outside (0, 40)": ~np.all(
                [(getattr(cat, c) > 0) & (getattr(cat, c) < 40) for c in mags], axis=0
            ),
        }
    rows, bad = {}, np.zeros(len(cat), dtype=bool)
    for why, mask in reasons.items():
        rows[why] = np.flatnonzero(mask & ~bad)
        bad |= mask
    return bad, rows


def clean(cat: Catalogue) -> tuple[Catalogue, dict[str, int]]:
    """Drop rows with non-finite values, z <= 0, R <= 0 or > R_HALF_MAX_ARCSEC, a measured
    sigma_v <= 0, or magnitudes outside (0, 40).

    A g or z band that is NaN in every row is taken as not provided (the built-in mock has
    no z band) and is not checked; z, mag_r and r_half_arcsec are always required.

    Returns the kept rows and the number dropped for each reason (a row is counted under
    the first reason it meets, in the order listed).
    """
    bad, rows = bad_rows(cat)
    return cat.take(~bad), {why: len(r) for why, r in rows.items()}


def dropped_summary(n_rows: int, dropped: dict[str, int]) -> str:
    """'of N rows, M dropped (k: reason; ...)': what :func:`clean` removed, for messages."""
    parts = [f"{n} with {why}" for why, n in dropped.items() if n]
    total = sum(dropped.values())
    return f"of {n_rows} rows, {total} dropped" + (f" ({'; '.join(parts)})" if parts else "")


def bgs_bright(
    cat: Catalogue,
    r_max=BGS_BRIGHT["r_max"],
    gr_range=BGS_BRIGHT["gr_range"],
    rz_range=BGS_BRIGHT["rz_range"],
):
    """Boolean mask of the paper's BGS Bright selection; a colour cut whose band the
    catalogue does not carry (:meth:`Catalogue.has`) is not applied (see :func:`cuts_applied`)."""
    mask = cat.mag_r < r_max
    if cat.has("mag_g"):
        gr = cat.mag_g - cat.mag_r
        mask &= (gr > gr_range[0]) & (gr < gr_range[1])
    if cat.has("mag_z"):
        rz = cat.mag_r - cat.mag_z
        mask &= (rz > rz_range[0]) & (rz < rz_range[1])
    return mask


def cuts_applied(cat: Catalogue, r_max: float = BGS_BRIGHT["r_max"]) -> list[str]:
    """Which BGS Bright cuts :func:`bgs_bright` applies to ``cat`` with the flux limit
    ``r_max``."""
    return [f"r < {r_max:g}"] + [
        c for c, band in (("-1 < g-r < 4", "mag_g"), ("-1 < r-z < 4", "mag_z")) if cat.has(band)
    ]
