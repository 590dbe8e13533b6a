"""``jaxdipole measure`` as a resumable run: catalogues in, xi_hat per redshift bin out.

The folder holds manifest.json (the catalogues' SHA-256, column mappings, cosmology and
:class:`~jaxdipole.measure.estimator.MeasureConfig`: a rerun with anything else is
refused), one bins/bin_NN.npz per finished redshift bin (written atomically as each bin
finishes, so a killed run resumes at the first unfinished bin and never repeats or loses
one), and at the end measure.json and measure.csv, which record every option.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from jaxdipole._io import (
    file_sha256,
    holds_run_folder,
    read_chunk,
    write_atomic,
    write_manifest,
    write_text_atomic,
)
from jaxdipole._version import __version__
from jaxdipole.cosmology import Cosmology
from jaxdipole.measure.estimator import (
    MeasureConfig,
    check_catalogues,
    jackknife_regions,
    measure_bin,
)
from jaxdipole.sky.catalogues import check_redshifts, read_sky_catalogue
from jaxdipole.sky.footprint import footprint_area_deg2
from jaxdipole.sky.geometry import distance_table
from jaxdipole.sky.regions import jackknife_covariance

BIN_KEYS = ("xi", "signal_sum", "norm_sum", "alpha", "n_objects")
NOISE_KEYS = ("noise_cov", "kappa_hat_variance")
JACKKNIFE_KEYS = ("xi_jackknife",)
COSMOLOGY_FIELDS = ("Omega_c", "Omega_b", "h", "sigma8", "n_s", "N_eff", "T_cmb_K")


def _identity(paths: dict, mappings: dict, cosmo: Cosmology, config: MeasureConfig) -> dict:
    """What the run's numbers depend on, as JSON gives it back (tuples as lists), so that
    the manifest on disk compares equal to a rerun's."""
    identity = {
        "catalogues": {k: {"path": str(p), "sha256": file_sha256(p)} for k, p in paths.items()},
        "columns": {k: dict(mappings.get(k) or {}) for k in paths},
        "cosmology": {f: float(getattr(cosmo, f)) for f in COSMOLOGY_FIELDS},
        "config": dataclasses.asdict(config),
    }
    return json.loads(json.dumps(identity))


@holds_run_folder("measure")
def run_measure(
    paths: dict, mappings: dict, cosmo: Cosmology, config: MeasureConfig, out, on_bin=None
) -> dict:
    """Measure xi_hat per bin for the catalogues ``paths`` into ``out``, resumably (each
    bin's result is written as it finishes; a rerun with the same inputs reuses them).

    Parameters
    ----------
    paths : dict
        Catalogue files, keys "numbers", "randoms", "kappa".
    mappings : dict
        Column mappings per catalogue (same keys, optional; :func:`read_sky_catalogue`).
    cosmo : Cosmology
    config : MeasureConfig
    out : str or pathlib.Path
        The output folder (measure.json, measure.csv, bins/).
    on_bin : callable or None
        ``on_bin(i, done)`` after each bin.

    Returns
    -------
    dict
        The summary written to measure.json: inputs, footprint area, the estimator, and per
        bin xi, its sums, alpha, the counts (and the noise covariance with
        ``noise_errors``).
    """
    out = Path(out)
    cats = {}
    for k in ("numbers", "randoms", "kappa"):
        cats[k] = read_sky_catalogue(paths[k], k, mappings.get(k))
        # a file's redshifts outside the bins are refused before the next file is read
        check_redshifts(cats[k], config.z_edges)
    occupied = check_catalogues(cats["numbers"], cats["randoms"], cats["kappa"], config)
    identity = _identity(paths, mappings, cosmo, config)
    write_manifest(
        out / "manifest.json",
        identity,
        what="measurement",
        results=("bins/*.npz", "measure.json", "measure.csv"),
    )
    table = distance_table(cosmo, config.z_edges[-1])
    regions = jackknife_regions(cats["randoms"], config)
    keys = (
        BIN_KEYS
        + (NOISE_KEYS if config.noise_errors else ())
        + (JACKKNIFE_KEYS if config.jackknife else ())
    )
    results = []
    for i in range(config.n_bins):
        path = out / "bins" / f"bin_{i:02d}.npz"
        if path.exists():
            results.append(read_chunk(path, keys, "measurement"))
        else:
            res = measure_bin(
                cats["numbers"], cats["randoms"], cats["kappa"], table, config, i, regions
            )
            path.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(path, res)
            results.append(res)
        if on_bin is not None:
            on_bin(i, path)
    summary = {
        "jaxdipole_version": __version__,
        **identity,
        # as given they may be relative to where measure ran: the fit reads them from anywhere
        "catalogue_paths_resolved": {k: str(Path(p).resolve()) for k, p in paths.items()},
        "footprint_area_deg2": footprint_area_deg2(cats["randoms"], occupied),
        # rows of a kappa.csv from jaxdipole kappa left out (sky/catalogues.py), by reason
        "rows_skipped": {k: dict(c.skipped) for k, c in cats.items() if c.skipped},
        "estimator": "xi = [S1(D, K kappa) - alpha S1(R, K kappa)] / [alpha S2(R, K)], "
        "end-point line of sight at the number-count galaxy (docs/physics.md section 12)",
        **({"jackknife_regions": regions.as_dict()} if regions is not None else {}),
        "bins": [
            {
                "z_lo": config.z_edges[i],
                "z_hi": config.z_edges[i + 1],
                "alpha": float(r["alpha"]),
                "n_numbers": int(r["n_objects"][0]),
                "n_randoms": int(r["n_objects"][1]),
                "n_kappa": int(r["n_objects"][2]),
                "xi": [float(v) for v in r["xi"]],
                "signal_sum": [float(v) for v in r["signal_sum"]],
                "norm_sum": [float(v) for v in r["norm_sum"]],
                **(
                    {
                        "xi_noise_err": [float(v) for v in np.sqrt(np.diag(r["noise_cov"]))],
                        "noise_cov": np.asarray(r["noise_cov"]).tolist(),
                        "kappa_hat_variance": float(r["kappa_hat_variance"]),
                    }
                    if config.noise_errors
                    else {}
                ),
                **(_jackknife_entry(r["xi_jackknife"]) if config.jackknife else {}),
            }
            for i, r in enumerate(results)
        ],
    }
    write_text_atomic(out / "measure.json", json.dumps(summary, indent=1))
    write_text_atomic(out / "measure.csv", _csv(config, results))
    return summary


def _jackknife_entry(samples) -> dict:
    """measure.json's jackknife keys of one bin: the delete-one samples (the fit builds the
    covariance between bins from them), the bin's covariance and its diagonal's root."""
    cov = jackknife_covariance(samples)
    return {
        "xi_jackknife_err": [float(v) for v in np.sqrt(np.diag(cov))],
        "jackknife_cov": cov.tolist(),
        "xi_jackknife": np.asarray(samples).tolist(),
    }


def _csv(config: MeasureConfig, results) -> str:
    """One row per (z bin, d); the options are in measure.json beside it (a comment line
    would break np.genfromtxt(names=True))."""
    extra = (["xi_noise_err"] if config.noise_errors else []) + (
        ["xi_jackknife_err"] if config.jackknife else []
    )
    lines = [",".join(["z_lo", "z_hi", "d_mpc_h", "xi", "signal_sum", "norm_sum"] + extra)]
    for i, r in enumerate(results):
        errs = []
        if config.noise_errors:
            errs.append(np.sqrt(np.diag(r["noise_cov"])))
        if config.jackknife:
            errs.append(np.sqrt(np.diag(jackknife_covariance(r["xi_jackknife"]))))
        for j, d in enumerate(config.d_mpc_h):
            lines.append(
                f"{config.z_edges[i]:.6g},{config.z_edges[i + 1]:.6g},{d:.6g},"
                f"{r['xi'][j]:.10g},{r['signal_sum'][j]:.10g},{r['norm_sum'][j]:.10g}"
                + "".join(f",{e[j]:.10g}" for e in errs)
            )
    return "\n".join(lines) + "\n"


def read_measurement(out) -> tuple[np.ndarray, np.ndarray]:
    """(d_mpc_h [n_d], xi [n_bins, n_d]) from a finished run's measure.json."""
    summary = json.loads((Path(out) / "measure.json").read_text())
    d = np.asarray(summary["config"]["d_mpc_h"], dtype=float)
    return d, np.asarray([b["xi"] for b in summary["bins"]], dtype=float)
