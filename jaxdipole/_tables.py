"""Tables on disk: the float columns of a catalogue in CSV, FITS, HDF5 or Parquet.

Formats by suffix: .csv (NumPy, a header line of names), .fits/.fit (astropy, the first
table HDU), .h5/.hdf5 (h5py, datasets at the top level), .parquet (pyarrow). The three
binary readers are optional imports with a clear error. Shared by the size stage
(galaxies/catalogue.py) and the measurement (sky/catalogues.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxdipole.errors import ConfigError


def is_blank(path: Path, chunk: int = 65536) -> bool:
    """Whether the file holds only whitespace; reads no further than its first non-blank
    byte (a large catalogue is not read twice)."""
    with open(path, "rb") as f:
        while block := f.read(chunk):
            if block.strip():
                return False
    return True


def _csv_header(path: Path) -> list[str] | None:
    """The column names of a CSV whose first line is its header, as np.genfromtxt would
    name them (its validator: "ra deg" is ra_deg); None for any other layout (a leading
    blank or comment line), which the general reader takes."""
    import io
    import warnings

    with open(path, encoding="utf-8") as f:
        first = f.readline()
    if not first.strip() or first.lstrip().startswith("#"):
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "input contained no data": the header alone
        names = np.genfromtxt(io.StringIO(first), delimiter=",", names=True, dtype=float)
    return list(names.dtype.names or ())


def _csv_fast(path: Path, names: list[str]) -> dict[str, np.ndarray] | None:
    """Float columns ``names`` (those in the header) by NumPy's compiled loadtxt, several
    times np.genfromtxt's speed (benchmarks/bench_catalogue_read.py). None where the file
    needs genfromtxt (an empty or unparsable field, which it reads as NaN; a malformed row,
    which it reports), so that every file reads as before."""
    import warnings

    header = _csv_header(path)
    if header is None:
        return None
    wanted = [n for n in dict.fromkeys(names) if n in header]
    if not wanted:
        return {"__header__": header}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a header with no rows
            # every column, not usecols: loadtxt then refuses a row whose length changes
            data = np.loadtxt(
                path, delimiter=",", skiprows=1, dtype=float, ndmin=2, encoding="utf-8"
            )
    except ValueError:
        return None
    if not len(data):  # the header alone
        return {"__header__": header, **{n: np.zeros(0) for n in wanted}}
    if data.shape[1] != len(header):  # rows of another length than the header's
        return None
    return {"__header__": header, **{n: data[:, header.index(n)] for n in wanted}}


def read_columns(
    path: Path, names: list[str], dtype=float, optional: tuple[str, ...] = ()
) -> dict[str, np.ndarray]:
    """The columns ``names`` of the table at ``path`` (format by suffix, module docstring)
    as ``dtype`` (None: the file's own, so that a 64-bit integer id survives), and those of
    ``optional`` the table has, from one read of the file; a missing column, an unknown
    format or an unreadable file is a one-line :class:`~jaxdipole.errors.ConfigError`
    naming the file."""
    suffix = path.suffix.lower()
    wanted = [*names, *optional]
    if suffix == ".csv":
        if is_blank(path):
            raise ConfigError(f"catalogue {path}: empty file (no header line, no rows)")
        try:
            fast = _csv_fast(path, wanted) if dtype is float else None
        except UnicodeDecodeError as exc:
            raise ConfigError(
                f"catalogue {path}: not UTF-8 text (byte {exc.start}: {exc.reason})"
            ) from None
        if fast is not None:
            available = fast.pop("__header__")
            get = fast.__getitem__
            return _present(path, names, optional, available, get)
        try:
            data = np.genfromtxt(path, delimiter=",", names=True, dtype=dtype, encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise ConfigError(
                f"catalogue {path}: not UTF-8 text (byte {exc.start}: {exc.reason})"
            ) from None
        except (IndexError, ValueError) as exc:  # numpy's own words for a malformed table
            raise ConfigError(f"catalogue {path}: not a CSV table numpy can read ({exc})") from None
        available = list(data.dtype.names or ())
        get = lambda n: np.atleast_1d(data[n])  # noqa: E731
    elif suffix in (".fits", ".fit"):
        try:
            from astropy.io import fits
        except ImportError:
            raise ConfigError(
                f"catalogue {path}: reading FITS needs astropy (pip install astropy)"
            ) from None
        with fits.open(path) as hdul:
            table = next((h.data for h in hdul if getattr(h, "columns", None) is not None), None)
            if table is None:
                raise ConfigError(f"catalogue {path}: no table HDU")
            available = list(table.columns.names)
            cols = {n: np.asarray(table[n], dtype=dtype) for n in wanted if n in available}
        get = cols.__getitem__
    elif suffix in (".h5", ".hdf5"):
        try:
            import h5py
        except ImportError:
            raise ConfigError(
                f"catalogue {path}: reading HDF5 needs h5py (pip install h5py)"
            ) from None
        with h5py.File(path, "r") as f:
            available = list(f.keys())
            cols = {n: np.asarray(f[n], dtype=dtype) for n in wanted if n in available}
        get = cols.__getitem__
    elif suffix == ".parquet":
        try:
            import pyarrow.parquet as pq
        except ImportError:
            raise ConfigError(
                f"catalogue {path}: reading Parquet needs pyarrow (pip install pyarrow)"
            ) from None
        table = pq.read_table(path)
        available = list(table.column_names)
        get = lambda n: np.asarray(table.column(n).to_numpy(zero_copy_only=False), dtype=dtype)  # noqa: E731
    else:
        raise ConfigError(
            f"catalogue {path}: unknown format {suffix!r} (use .csv, .fits, .h5/.hdf5 or .parquet)"
        )
    return _present(path, names, optional, available, get)


def _present(path, names, optional, available, get) -> dict[str, np.ndarray]:
    """``names`` (each required) and the ``optional`` ones ``available`` holds, by ``get``."""
    missing = [n for n in names if n not in available]
    if missing:
        raise ConfigError(
            f"catalogue {path}: column(s) {missing} not found; it has {available[:20]}"
        )
    return {n: np.atleast_1d(get(n)) for n in [*names, *(o for o in optional if o in available)]}
