"""Columns of a survey's FITS tables, by name without regard to case.

The Legacy Surveys write the Tractor catalogues in lower case (``flux_g``) and the sweeps
in upper case (``FLUX_G``); DESI's LSS catalogues use upper case with a few lower-case
columns (``flux_g_dered``). Every reader here asks for a column by its documented name and
finds it whatever its case; integers (TARGETID, 64-bit) and strings (TYPE) keep their own
types.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxdipole.errors import ConfigError, MissingDependencyError


def fits_columns(path, names, optional=(), what: str = "table") -> dict[str, np.ndarray]:
    """The columns ``names`` (and those of ``optional`` the file has) of the first table HDU
    of the FITS file ``path``, keyed by the names asked for, in the file's own dtype (byte
    order made native); a missing required column is a one-line ConfigError naming the file,
    the column and the columns it has."""
    try:
        from astropy.io import fits
    except ImportError:
        raise MissingDependencyError(
            f"{what} {path}: reading FITS needs astropy (pip install astropy)"
        ) from None
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{what} {str(path)!r}: no such file")
    try:
        hdul = fits.open(path, memmap=True)
    except (OSError, ValueError) as exc:
        raise ConfigError(
            f"{what} {str(path)!r}: not a FITS file astropy can read ({exc})"
        ) from None
    with hdul:
        table = next((h.data for h in hdul if getattr(h, "columns", None) is not None), None)
        if table is None:
            raise ConfigError(f"{what} {str(path)!r}: no table HDU")
        by_lower = {n.lower(): n for n in table.columns.names}
        missing = [n for n in names if n.lower() not in by_lower]
        if missing:
            have = ", ".join(table.columns.names[:30])
            raise ConfigError(
                f"{what} {str(path)!r}: column(s) {missing} not found (in any case); it has {have}"
            )
        out = {}
        for n in dict.fromkeys((*names, *optional)):
            if n.lower() in by_lower:
                a = np.asarray(table[by_lower[n.lower()]])
                out[n] = a.astype(a.dtype.newbyteorder("=")) if a.dtype.kind in "iuf" else a
        return out


def file_list(paths, what: str, field: str) -> list:
    """``paths`` (one path or several) as a list; none given is refused naming ``field``."""
    single = isinstance(paths, (str, bytes, Path)) or not np.iterable(paths)
    out = [paths] if single else list(paths)
    if not out:
        raise ConfigError(f"{what}: no file given", fields=(field,))
    return out


def stripped(strings) -> np.ndarray:
    """A FITS string column as str, trailing blanks removed ("PSF " is "PSF")."""
    a = np.asarray(strings)
    if a.dtype.kind == "S":
        a = np.char.decode(a, "ascii")
    return np.char.strip(a.astype(str))
