"""Reading a sky catalogue: ``read_sky_catalogue`` (one parse, np.loadtxt where the file
allows) against the reader it replaced (np.genfromtxt, the file parsed once for the
coordinates, once for the weight and once for a kappa.csv's ``selected`` column), same
files, same run; and the same catalogue as FITS.

    python benchmarks/bench_catalogue_read.py [--rows 1000000] [--repeats 3]

The files: ``--rows`` rows of ra_deg, dec_deg, z, kappa_hat, weight, selected (seeded
uniform values, %.17g), as a kappa.csv of ``jaxdipole kappa`` has them; and the same
columns as a FITS table (astropy). Medians of ``--repeats`` timed calls after one untimed
call. Writes results_catalogue_read_cpu.json.
"""

import argparse
import json
import platform
import sys
import tempfile
from pathlib import Path

import numpy as np
from timing import median_time

from jaxdipole.formats import write_table
from jaxdipole.sky.catalogues import read_sky_catalogue


def genfromtxt_reader(path: Path):
    """The reader before: np.genfromtxt of the whole table, once per column group."""
    cols = np.genfromtxt(path, delimiter=",", names=True, dtype=float, encoding="utf-8")
    weight = np.genfromtxt(path, delimiter=",", names=True, dtype=float, encoding="utf-8")
    selected = np.genfromtxt(path, delimiter=",", names=True, dtype=float, encoding="utf-8")
    return cols["ra_deg"], weight["weight"], selected["selected"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    n = args.rows
    columns = {
        "ra_deg": rng.uniform(0, 360, n),
        "dec_deg": rng.uniform(-30, 30, n),
        "z": rng.uniform(0.1, 0.5, n),
        "kappa_hat": rng.normal(0, 0.3, n),
        "weight": rng.uniform(0.5, 2, n),
        "selected": np.ones(n, dtype=np.int64),
    }
    with tempfile.TemporaryDirectory() as tmp:
        csv, fits = Path(tmp) / "kappa.csv", Path(tmp) / "kappa.fits"
        write_table(csv, columns)
        write_table(fits, columns)
        old = median_time(lambda: genfromtxt_reader(csv), args.repeats)
        new = median_time(lambda: read_sky_catalogue(csv, "kappa"), args.repeats)
        fit = median_time(lambda: read_sky_catalogue(fits, "kappa"), args.repeats)
        cat = read_sky_catalogue(csv, "kappa")
        assert np.array_equal(cat.ra_deg, genfromtxt_reader(csv)[0])
    result = {
        "rows": n,
        "repeats": args.repeats,
        "genfromtxt_three_parses_s": old,
        "read_sky_catalogue_csv_s": new,
        "read_sky_catalogue_fits_s": fit,
        "csv_speedup": old / new,
        "machine": f"{platform.machine()}, Python {sys.version.split()[0]}",
    }
    print(f"{n} rows of a kappa.csv (median of {args.repeats}):")
    print(f"  genfromtxt, three parses (before): {old:7.2f} s")
    print(f"  read_sky_catalogue, CSV:           {new:7.2f} s   ({old / new:.1f}x faster)")
    print(f"  read_sky_catalogue, FITS:          {fit:7.2f} s   ({old / fit:.0f}x faster)")
    out = Path(__file__).with_name("results_catalogue_read_cpu.json")
    out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
