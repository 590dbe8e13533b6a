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

- **Splits.** The kappa objects of each redshift bin divided in two by a column of the
  kappa catalogue (depth, PSF size, a cap or region flag): at the column's weighted median
  in the bin, or by value where the column takes exactly two values there. Each half is
  measured against all the number counts and fitted for A_D on its own template (the
  measurement's fit.json gives the fit's options; measure/fit_run.fit_template with that
  half's positions), all bins together, with its exact noise covariance. If the signal does
  not depend on the column the two amplitudes agree: z = (A_low - A_high) /
  sqrt(sigma_low^2 + sigma_high^2) and its two-sided p-value. The halves are different
  kappa objects, so their noise is independent; the cosmic variance, common to both where
  the halves interleave on the sky, largely cancels in the difference, but not for a split
  into two sky regions (caps), whose p-value is then too small.

The noise covariance leaves out the cosmic variance (docs/analysis.md), which for a null
whose signal is zero is the variance of the number counts' chance correlation with the
kappa noise and the mark's large-scale structure: the p-values are those of a
noise-dominated measurement. Not yet: the octupole.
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
    splits: tuple = text(
        (),
        "columns of the kappa catalogue that split its objects in two, each half fitted "
        "(needs the measurement's fit.json)",
        "COLUMN",
    )

    def __post_init__(self):
        object.__setattr__(self, "marks", tuple(self.marks))
        object.__setattr__(self, "splits", tuple(self.splits))
        check_fields(self, WHAT)
        for field in ("marks", "splits"):
            for m in getattr(self, field):
                if not isinstance(m, str) or not m.strip():
                    raise ConfigError(
                        f"{WHAT} '{field}': {m!r} is not a column name", fields=(field,)
                    )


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


def split_halves(values, kappa, z_edges) -> tuple[np.ndarray, list[str]]:
    """(True for the "high" half [n_kappa], the rule per bin) of a split by ``values``
    (module docstring): by value where the bin's column takes exactly two values, else at
    its weighted median, the objects at or above it high."""
    values = np.asarray(values, dtype=float)
    high, rules = np.zeros(len(values), dtype=bool), []
    for i, (lo, hi) in enumerate(zip(z_edges[:-1], z_edges[1:])):
        rows = np.flatnonzero((kappa.z >= lo) & (kappa.z < hi))
        v, w = values[rows], kappa.weight[rows]
        distinct = np.unique(v)
        if len(distinct) == 2:
            cut, rules_i = distinct[1], f"== {distinct[1]:g} (two values)"
        else:
            order = np.argsort(v, kind="stable")
            cum = np.cumsum(w[order])
            cut = v[order][np.searchsorted(cum, 0.5 * cum[-1])]
            rules_i = f">= {cut:.6g} (weighted median)"
        high[rows] = v >= cut
        n_high = int(high[rows].sum())
        if n_high in (0, len(rows)):
            raise ConfigError(
                f"{WHAT} 'splits': the column is {distinct[0]:g} for every kappa object of bin "
                f"{i} [{lo:g}, {hi:g}): nothing to split",
                fields=("splits",),
            )
        rules.append(rules_i)
    return high, rules


def _subset(cat, rows):
    return dataclasses.replace(
        cat,
        ra_deg=cat.ra_deg[rows],
        dec_deg=cat.dec_deg[rows],
        z=cat.z[rows],
        weight=cat.weight[rows],
        kappa_hat=cat.kappa_hat[rows],
    )


def split_null(numbers, randoms, kappa, values, cosmo, mconfig, template, keep) -> dict:
    """A split's test (module docstring): ``values`` [n_kappa] the column, ``template``
    a callable giving the template [n_bins, n_d] of a kappa half, ``keep`` [n_d] the
    separations fitted."""
    from scipy.linalg import block_diag
    from scipy.stats import norm

    from jaxdipole.measure.fit import gls_amplitude

    high, rules = split_halves(values, kappa, mconfig.z_edges)
    halves = {}
    for name, rows in (("low", ~high), ("high", high)):
        half = _subset(kappa, rows)
        bins = measure_dipole(numbers, randoms, half, cosmo, mconfig)
        xi = np.concatenate([np.asarray(b["xi"])[keep] for b in bins])
        cov = block_diag(*[np.asarray(b["noise_cov"])[np.ix_(keep, keep)] for b in bins])
        t = np.asarray(template(half))[:, keep].ravel()
        fitted = gls_amplitude(xi, t, np.linalg.inv(cov))
        edges = mconfig.z_edges
        n = [int(np.count_nonzero((half.z >= a) & (half.z < b))) for a, b in zip(edges, edges[1:])]
        halves[name] = {**fitted, "n_kappa": n, "xi": xi.tolist(), "template": t.tolist()}
    diff = halves["low"]["A_D"] - halves["high"]["A_D"]
    err = float(np.hypot(halves["low"]["A_D_error"], halves["high"]["A_D_error"]))
    z = diff / err
    return {
        "rule": rules,
        "halves": halves,
        "difference": diff,
        "difference_error": err,
        "z": z,
        "p_value": float(2.0 * norm.sf(abs(z))),
    }


def read_mark(
    path, column: str, kappa_mapping: dict | None, n_rows: int, field: str = "marks"
) -> np.ndarray:
    """The column ``column`` of the kappa catalogue's file, on the rows the measurement read
    (a kappa.csv's selected rows with a kappa_hat: sky/catalogues.kappa_run_rows, as
    read_sky_catalogue takes them); ``field`` the option a refusal names."""
    from jaxdipole._tables import read_columns
    from jaxdipole.sky.catalogues import SELECTED, kappa_run_rows

    kappa_name = (kappa_mapping or {}).get("kappa_hat", "kappa_hat")
    try:
        cols = read_columns(Path(path), [column, kappa_name], optional=(SELECTED,))
    except ConfigError as exc:
        raise ConfigError(f"{WHAT} '{field}': {exc}", fields=(field,)) from None
    values = np.asarray(cols[column], dtype=float)
    keep, _ = kappa_run_rows(
        Path(path), "kappa", {"kappa_hat": cols[kappa_name]}, selected=cols.get(SELECTED)
    )
    if keep is not None:
        values = values[keep]
    if len(values) != n_rows or not np.all(np.isfinite(values)):
        raise ConfigError(
            f"{WHAT} '{field}': column {column!r} of {str(path)!r} has {len(values)} rows "
            f"({int(np.count_nonzero(~np.isfinite(values)))} not finite) where the measurement "
            f"read {n_rows}",
            fields=(field,),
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
    # the kappa file's SHA-256 checked once more for the columns, not once per column
    columns = config.marks or config.splits
    kappa_path = measured_catalogue_path(summary, "kappa") if columns else None
    mapping, n_kappa = summary["columns"].get("kappa"), len(cats["kappa"].z)
    marks = {m: read_mark(kappa_path, m, mapping, n_kappa) for m in config.marks}
    splits = {m: read_mark(kappa_path, m, mapping, n_kappa, "splits") for m in config.splits}
    fit = _fit_of(measurement, summary) if splits else None
    result = {
        "jaxdipole_version": __version__,
        "measurement": str(measurement),
        "null_options": {
            "shuffles": config.shuffles,
            "seed": config.seed,
            "marks": list(config.marks),
            "splits": list(config.splits),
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
    result["splits"] = {}
    if splits:
        from jaxdipole.measure.fit_run import fit_template

        fconfig, keep = fit
        result["split_fit_options"] = fconfig.as_dict()
        for m, values in splits.items():
            note(f"split by {m!r}: the template of each half")
            result["splits"][m] = split_null(
                cats["numbers"],
                cats["randoms"],
                cats["kappa"],
                values,
                cosmo,
                mconfig,
                lambda half: fit_template(summary, fconfig, cosmo, half, cats["randoms"]),
                keep,
            )
    write_text_atomic(out / "nulls.json", json.dumps(result, indent=1))
    return result


def _fit_of(measurement: Path, summary: dict):
    """(the FitConfig of the measurement's fit.json, the separations it fitted): a split's
    halves are fitted as the measurement was."""
    import json

    from jaxdipole.measure.fit import FitConfig

    path = measurement / "fit.json"
    if not path.is_file():
        raise ConfigError(
            f"{WHAT} 'splits': {str(measurement)!r} has no fit.json; the halves are fitted with "
            "the measurement's own fit options (run jaxdipole fit on it first)",
            fields=("splits",),
        )
    from jaxdipole.measure.fit_run import fitted_separations

    fconfig = FitConfig(**json.loads(path.read_text())["fit_options"])
    return fconfig, fitted_separations(summary, fconfig)
