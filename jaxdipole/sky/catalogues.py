"""Sky catalogues for the measurement: number counts, their randoms, and kappa_hat.

Three catalogues, each a table with these columns (a column mapping renames them):

    numbers  : ra_deg, dec_deg, z, weight            (the spectroscopic sample)
    randoms  : ra_deg, dec_deg, z, weight            (its footprint and n(z), no clustering)
    kappa    : ra_deg, dec_deg, z, kappa_hat, weight (the size sample: kappa per galaxy)

``weight`` may be absent (every weight 1). A table with a ``selected`` column is the
kappa.csv of ``jaxdipole kappa`` (sizes/kappa_run.py): only its selected rows are read, and
for a kappa catalogue only those with a kappa_hat (a bin whose response is not informative
has none); the rows left out are counted by reason (``SkyCatalogue.skipped``). Read from
CSV, FITS, HDF5 or Parquet
(:func:`jaxdipole._tables.read_columns`). Every check raises a one-line
:class:`~jaxdipole.errors.ConfigError` naming the catalogue, the column and how many rows
fail, before any pair is counted: a NaN or infinite value, a weight <= 0, RA outside
[0, 360) or Dec outside [-90, 90], z outside the bins, and (:mod:`.footprint`) galaxies
outside the randoms' footprint.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from jaxdipole._tables import read_columns
from jaxdipole.errors import ConfigError

KINDS = ("numbers", "randoms", "kappa")
COLUMNS = {
    "numbers": ("ra_deg", "dec_deg", "z"),
    "randoms": ("ra_deg", "dec_deg", "z"),
    "kappa": ("ra_deg", "dec_deg", "z", "kappa_hat"),
}
WEIGHT = "weight"


@dataclasses.dataclass(frozen=True)
class SkyCatalogue:
    """One catalogue as NumPy arrays of equal length.

    Parameters
    ----------
    ra_deg, dec_deg : numpy.ndarray
        Sky position in degrees (ICRS).
    z : numpy.ndarray
        Observed redshift.
    weight : numpy.ndarray
        Per-object weight (1 where the file has none).
    kappa_hat : numpy.ndarray or None
        The per-object convergence estimate, for a kappa catalogue only (None otherwise).
    name : str
        What the catalogue is (e.g. "numbers catalogue FILE"): its error messages start
        with it.
    skipped : tuple of (str, int)
        Rows of the file left out, by reason (a kappa.csv's unselected rows).
    """

    ra_deg: np.ndarray
    dec_deg: np.ndarray
    z: np.ndarray
    weight: np.ndarray
    kappa_hat: np.ndarray | None = None
    name: str = "catalogue"
    skipped: tuple = ()

    def __post_init__(self):
        cols = {c: getattr(self, c) for c in ("ra_deg", "dec_deg", "z", "weight", "kappa_hat")}
        cols = {c: np.asarray(v, dtype=float) for c, v in cols.items() if v is not None}
        for c, v in cols.items():
            object.__setattr__(self, c, v)
        shapes = {c: v.shape for c, v in cols.items()}
        if len(set(shapes.values())) != 1 or len(next(iter(shapes.values()))) != 1:
            raise ConfigError(f"{self.name}: columns must be 1-d and of equal length, got {shapes}")
        if len(self) == 0:
            raise ConfigError(f"{self.name}: no rows")
        for c, v in cols.items():
            bad = int(np.count_nonzero(~np.isfinite(v)))
            if bad:
                raise ConfigError(f"{self.name}: column {c!r} has {bad} NaN/inf rows")
        _count_bad(self.name, "weight", self.weight <= 0, "a weight <= 0")
        _count_bad(
            self.name, "ra_deg", (self.ra_deg < 0) | (self.ra_deg >= 360), "RA outside [0, 360)"
        )
        _count_bad(self.name, "dec_deg", np.abs(self.dec_deg) > 90, "Dec outside [-90, 90]")
        _count_bad(self.name, "z", self.z <= 0, "z <= 0")

    def __len__(self) -> int:
        return int(self.z.shape[0])

    def take(self, mask) -> SkyCatalogue:
        """The rows ``mask`` selects.

        Parameters
        ----------
        mask : numpy.ndarray
            A boolean array over the rows, or row indices.

        Returns
        -------
        SkyCatalogue
        """
        return SkyCatalogue(
            ra_deg=self.ra_deg[mask],
            dec_deg=self.dec_deg[mask],
            z=self.z[mask],
            weight=self.weight[mask],
            kappa_hat=None if self.kappa_hat is None else self.kappa_hat[mask],
            name=self.name,
            skipped=self.skipped,
        )

    @property
    def total_weight(self) -> float:
        """The sum of the weights."""
        return float(self.weight.sum())


def _count_bad(name: str, column: str, bad: np.ndarray, what: str) -> None:
    n = int(np.count_nonzero(bad))
    if n:
        first = int(np.flatnonzero(bad)[0])
        raise ConfigError(f"{name}: column {column!r}: {n} rows with {what} (first: row {first})")


def check_redshifts(cat: SkyCatalogue, z_edges) -> None:
    """Refuse rows outside [z_edges[0], z_edges[-1]): a catalogue cut to the bins is the
    user's choice to make, not one made silently here."""
    lo, hi = float(z_edges[0]), float(z_edges[-1])
    _count_bad(cat.name, "z", (cat.z < lo) | (cat.z >= hi), f"z outside the bins [{lo:g}, {hi:g})")


def read_sky_catalogue(path, kind: str, mapping: dict[str, str] | None = None) -> SkyCatalogue:
    """Read the ``kind`` catalogue (numbers, randoms, kappa) at ``path``; ``mapping`` renames
    our column names to the file's (``{"ra_deg": "RA", ...}``). A file without a weight
    column gives every row weight 1.

    Parameters
    ----------
    path : str or pathlib.Path
        A CSV, FITS, HDF5 or Parquet file.
    kind : {"numbers", "randoms", "kappa"}
        Which catalogue (a kappa catalogue needs a kappa_hat column).
    mapping : dict of str to str or None
        Our column name -> the file's.

    Returns
    -------
    SkyCatalogue
    """
    if kind not in KINDS:
        raise ConfigError(f"catalogue kind {kind!r}: must be one of {', '.join(KINDS)}")
    mapping = dict(mapping or {})
    known = set(COLUMNS[kind]) | {WEIGHT}
    unknown = sorted(set(mapping) - known)
    if unknown:
        raise ConfigError(
            f"{kind} catalogue column mapping: unknown column(s) {unknown} "
            f"(known: {', '.join(sorted(known))})"
        )
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{kind} catalogue {path}: no such file")
    names = [mapping.get(c, c) for c in COLUMNS[kind]]
    weight_name = mapping.get(WEIGHT, WEIGHT)
    # one read of the file: a weight asked for by name is required, else optional
    required = names + ([weight_name] if WEIGHT in mapping else [])
    optional = tuple(n for n in (weight_name, SELECTED) if n not in required)
    cols = _read(path, required, kind, optional)
    weight = cols[weight_name] if weight_name in cols else np.ones_like(cols[names[0]])
    values = {c: cols[mapping.get(c, c)] for c in COLUMNS[kind]}
    keep, skipped = kappa_run_rows(path, kind, values, selected=cols.get(SELECTED))
    if keep is not None:
        values = {c: v[keep] for c, v in values.items()}
        weight = weight[keep]
    return SkyCatalogue(**values, weight=weight, name=f"{kind} catalogue {path}", skipped=skipped)


SELECTED = "selected"  # the column of jaxdipole kappa's kappa.csv that marks its sample


_UNREAD = object()


def kappa_run_rows(path: Path, kind: str, values: dict, selected=_UNREAD):
    """(the rows to read, the rows left out by reason) of a kappa.csv from jaxdipole kappa
    (a ``selected`` column); (None, ()) for any other table. ``values`` holds the
    catalogue's columns by our names (a kappa catalogue's ``kappa_hat`` is used);
    ``selected``, the file's column where the caller has read it (None: the file has none;
    not given: it is read here)."""
    if selected is _UNREAD:
        selected = read_columns(path, [], optional=(SELECTED,)).get(SELECTED)
    if selected is None:
        return None, ()
    keep = selected == 1
    skipped = [("not selected by jaxdipole kappa", int(np.count_nonzero(~keep)))]
    if kind == "kappa":
        none = keep & ~np.isfinite(values["kappa_hat"])
        skipped.append(("no kappa_hat (a bin whose response is not informative)", int(none.sum())))
        keep &= ~none
    if not keep.any():
        raise ConfigError(f"{kind} catalogue {path}: no row of this kappa.csv is selected")
    return keep, tuple((why, n) for why, n in skipped if n)


def _read(path: Path, names, kind: str, optional=()) -> dict[str, np.ndarray]:
    try:
        return read_columns(path, names, optional=optional)
    except ConfigError as exc:
        raise ConfigError(f"{kind} {exc}") from None


def parse_mapping(text: str | None) -> dict[str, str]:
    """``"ra_deg=RA,dec_deg=DEC"`` -> {"ra_deg": "RA", "dec_deg": "DEC"} (the CLI's form)."""
    if not text:
        return {}
    out = {}
    for part in text.split(","):
        ours, sep, theirs = part.partition("=")
        if not sep or not ours.strip() or not theirs.strip():
            raise ConfigError(
                f"column mapping {text!r}: each entry must be ours=theirs, e.g. ra_deg=RA"
            )
        out[ours.strip()] = theirs.strip()
    return out
