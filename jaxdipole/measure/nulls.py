"""Null tests of a finished ``jaxdipole measure`` run (``jaxdipole nulls``): measurements
that must be zero if the dipole is the Doppler signal, each with its p-value.

- **Shuffled redshifts.** The number-count galaxies' redshifts permuted among themselves
  (seeded: shuffle s draws from ``numpy.random.default_rng([seed, s])``), the randoms and
  the kappa catalogue as measured: n(z) and the footprint stay, the number counts'
  correlation with kappa along each line of sight goes, so xi is zero up to the kappa
  noise. Per shuffle, chi^2 = xi^T C^-1 xi over every bin and separation with C the exact
  kappa-noise covariance of that shuffle (sky/noise.py: block-diagonal over the bins), its
  p-value from the chi^2 distribution with n_bins n_d degrees of freedom, and over all
  shuffles the sum of their chi^2 with its p-value.
- **Substitute marks.** A column of the kappa catalogue (PSF size, depth, E(B-V), ...) in
  place of kappa_hat, its kappa-weighted mean in each redshift bin removed: xi_mark with its exact noise
  covariance (the column's variance in the bin), chi^2 against zero and its p-value; and
  beta = cov(kappa_hat, mark) / var(mark) per bin (over the bin's kappa objects, unweighted), the regression coefficient of kappa_hat
  on the mark, which with xi_mark bounds what the mark leaks into the dipole: beta xi_mark.

The noise covariance leaves out the cosmic variance (docs/analysis.md), which for a null
whose signal is zero is the variance of the number counts' chance correlation with the
kappa noise and the mark's large-scale structure: the p-values are those of a
noise-dominated measurement. Not yet: splits by a column, the octupole.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from jaxdipole._options import check_fields, integer, text
from jaxdipole.errors import ConfigError
from jaxdipole.measure.estimator import MeasureConfig, measure_dipole

WHAT = "nulls option"


@dataclasses.dataclass(frozen=True)
class NullConfig:
    """The null tests to run on a measurement.

    Parameters
    ----------
    shuffles : int
        Redshift shuffles of the number counts (0: none).
    seed : int
        The shuffles' seed.
    marks : tuple of str
        Columns of the kappa catalogue's file to measure in place of kappa_hat.
    """

    shuffles: int = integer(10, 0, 10_000, "redshift shuffles of the number counts (0: none)")
    seed: int = integer(0, 0, 2**32 - 1, "the shuffles' seed")
    marks: tuple = text(
        (), "columns of the kappa catalogue measured in place of kappa_hat", "COLUMN"
    )

    def __post_init__(self):
        object.__setattr__(self, "marks", tuple(self.marks))
        check_fields(self, WHAT)
        for m in self.marks:
            if not isinstance(m, str) or not m.strip():
                raise ConfigError(f"{WHAT} 'marks': {m!r} is not a column name", fields=("marks",))


def _chi2(bins: list[dict]) -> tuple[float, int, float]:
    """(chi^2 of xi against zero with the bins' noise covariances, dof, p-value)."""
    from scipy.stats import chi2 as chi2_dist

    total, dof = 0.0, 0
    for r in bins:
        xi, cov = np.asarray(r["xi"]), np.asarray(r["noise_cov"])
        total += float(xi @ np.linalg.solve(cov, xi))
        dof += len(xi)
    return total, dof, float(chi2_dist.sf(total, dof))


def shuffle_nulls(numbers, randoms, kappa, cosmo, mconfig: MeasureConfig, config: NullConfig):
    """Per shuffle {'shuffle', 'chi2', 'dof', 'p_value', 'xi'} (module docstring)."""
    out = []
    for s in range(config.shuffles):
        rng = np.random.default_rng([config.seed, s])
        moved = dataclasses.replace(numbers, z=numbers.z[rng.permutation(len(numbers.z))])
        bins = measure_dipole(moved, randoms, kappa, cosmo, mconfig)
        chi2, dof, p = _chi2(bins)
        out.append(
            {
                "shuffle": s,
                "chi2": chi2,
                "dof": dof,
                "p_value": p,
                "xi": [r["xi"].tolist() for r in bins],
            }
        )
    return out


def mark_null(numbers, randoms, kappa, mark, cosmo, mconfig: MeasureConfig) -> dict:
    """{'chi2', 'dof', 'p_value', 'xi', 'beta', 'leak'} of one substitute mark (module
    docstring): ``mark`` [n_kappa] aligned with ``kappa``'s rows."""
    mark = np.asarray(mark, dtype=float)
    centred = mark.copy()
    beta = []
    for lo, hi in zip(mconfig.z_edges[:-1], mconfig.z_edges[1:]):
        rows = (kappa.z >= lo) & (kappa.z < hi)
        centred[rows] = mark[rows] - np.average(mark[rows], weights=kappa.weight[rows])
        var = float(np.var(mark[rows]))
        cov = float(np.cov(kappa.kappa_hat[rows], mark[rows], bias=True)[0, 1])
        beta.append(cov / var if var > 0 else float("nan"))
    bins = measure_dipole(
        numbers, randoms, dataclasses.replace(kappa, kappa_hat=centred), cosmo, mconfig
    )
    chi2, dof, p = _chi2(bins)
    xi = [r["xi"].tolist() for r in bins]
    return {
        "chi2": chi2,
        "dof": dof,
        "p_value": p,
        "xi": xi,
        "beta": beta,
        "leak": [(b * np.asarray(x)).tolist() for b, x in zip(beta, xi)],
    }


def read_mark(path, column: str, kappa_mapping: dict | None, n_rows: int) -> np.ndarray:
    """The column ``column`` of the kappa catalogue's file, on the rows the measurement read
    (a kappa.csv's selected rows with a kappa_hat: sky/catalogues.kappa_run_rows, as
    read_sky_catalogue takes them)."""
    from jaxdipole._tables import read_columns
    from jaxdipole.sky.catalogues import SELECTED, kappa_run_rows

    kappa_name = (kappa_mapping or {}).get("kappa_hat", "kappa_hat")
    try:
        cols = read_columns(Path(path), [column, kappa_name], optional=(SELECTED,))
    except ConfigError as exc:
        raise ConfigError(f"{WHAT} 'marks': {exc}", fields=("marks",)) from None
    values = np.asarray(cols[column], dtype=float)
    keep, _ = kappa_run_rows(
        Path(path), "kappa", {"kappa_hat": cols[kappa_name]}, selected=cols.get(SELECTED)
    )
    if keep is not None:
        values = values[keep]
    if len(values) != n_rows or not np.all(np.isfinite(values)):
        raise ConfigError(
            f"{WHAT} 'marks': column {column!r} of {str(path)!r} has {len(values)} rows "
            f"({int(np.count_nonzero(~np.isfinite(values)))} not finite) where the measurement "
            f"read {n_rows}",
            fields=("marks",),
        )
    return values


def run_nulls(measurement, config: NullConfig, out=None, note=None) -> dict:
    """The null tests of ``config`` on the measurement in folder ``measurement``: its own
    catalogues (refused if changed since), its separations and bins, with the exact noise
    covariance; writes ``nulls.json`` into ``out`` (default: the measurement folder)."""
    import json

    from jaxdipole._io import write_text_atomic
    from jaxdipole._version import __version__
    from jaxdipole.cosmology import Cosmology
    from jaxdipole.measure.fit_run import (
        measured_catalogue,
        measured_catalogue_path,
        read_measurement_summary,
    )

    measurement = Path(measurement)
    out = measurement if out is None else Path(out)
    note = note or (lambda text: None)
    summary = read_measurement_summary(measurement)
    cosmo = Cosmology(**summary["cosmology"])
    mconfig = dataclasses.replace(
        MeasureConfig(**summary["config"]), noise_errors=True, jackknife=0
    )
    cats = {k: measured_catalogue(summary, k) for k in ("numbers", "randoms", "kappa")}
    # the kappa file's SHA-256 checked once more for the marks, not once per mark
    kappa_path = measured_catalogue_path(summary, "kappa") if config.marks else None
    mapping, n_kappa = summary["columns"].get("kappa"), len(cats["kappa"].z)
    marks = {m: read_mark(kappa_path, m, mapping, n_kappa) for m in config.marks}
    result = {
        "jaxdipole_version": __version__,
        "measurement": str(measurement),
        "null_options": {
            "shuffles": config.shuffles,
            "seed": config.seed,
            "marks": list(config.marks),
        },
        "measure_config": dataclasses.asdict(mconfig),
        "covariance": "exact kappa-noise covariance per bin (sky/noise.py); no cosmic variance",
    }
    if config.shuffles:
        note(f"{config.shuffles} redshift shuffles")
        runs = shuffle_nulls(
            cats["numbers"], cats["randoms"], cats["kappa"], cosmo, mconfig, config
        )
        from scipy.stats import chi2 as chi2_dist

        total = sum(r["chi2"] for r in runs)
        dof = sum(r["dof"] for r in runs)
        result["shuffles"] = {
            "runs": runs,
            "chi2_sum": total,
            "dof_sum": dof,
            "p_value": float(chi2_dist.sf(total, dof)),
        }
    result["marks"] = {}
    for m, values in marks.items():
        note(f"mark {m!r}")
        result["marks"][m] = mark_null(
            cats["numbers"], cats["randoms"], cats["kappa"], values, cosmo, mconfig
        )
    write_text_atomic(out / "nulls.json", json.dumps(result, indent=1))
    return result
