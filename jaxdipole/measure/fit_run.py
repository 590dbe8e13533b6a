"""``jaxdipole fit``: A_D from a finished ``jaxdipole measure`` folder, written to its
fit.json.

The measurement's own catalogues (their paths and SHA-256 from measure.json: a file
changed since is refused) give the template's footprint, n(z) and kappa positions
(measure/expectation.py); its jackknife or noise covariance gives the errors
(measure/fit.py). The template, the expensive part, is kept in
``fit_templates/<key>.npz`` under the output folder, keyed by everything it depends on, so
a second fit with other separations or another covariance reuses it; fit.json records the
fit's options, the template and the covariance it used.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from jaxdipole._io import file_sha256, read_chunk, write_atomic, write_text_atomic
from jaxdipole._version import __version__
from jaxdipole.cosmology import Cosmology
from jaxdipole.errors import ConfigError, RunStateError
from jaxdipole.measure.estimator import MeasureConfig
from jaxdipole.measure.fit import FitConfig, covariances, fit_amplitudes

MEASUREMENT = "measure.json"


def read_measurement_summary(folder) -> dict:
    """measure.json of a finished ``jaxdipole measure`` run in ``folder``."""
    path = Path(folder) / MEASUREMENT
    if not path.is_file():
        raise ConfigError(
            f"'measurement' = {str(folder)!r}: no {MEASUREMENT} (a finished jaxdipole measure "
            "folder)",
            fields=("measurement",),
        )
    try:
        return json.loads(path.read_text())
    except ValueError as exc:
        raise RunStateError(f"{path}: unreadable ({exc})") from None


def redshift_response_of(summary: dict) -> tuple[tuple[float, ...] | None, str]:
    """(epsilon_z per measurement bin, where from) out of the kappa.json beside the
    measurement's kappa catalogue (a kappa.csv of jaxdipole kappa), or (None, why not)."""
    from jaxdipole.sizes.estimators.sigma_kappa_file import read_redshift_response

    kappa_path = Path(
        summary.get("catalogue_paths_resolved", {}).get(
            "kappa", summary["catalogues"]["kappa"]["path"]
        )
    )
    kj = kappa_path.parent / "kappa.json"
    if not kj.is_file():
        return None, f"no kappa.json beside the kappa catalogue {str(kappa_path)!r}"
    eps = read_redshift_response(kj)
    if eps is None:
        return None, f"{str(kj)!r} holds no redshift_response"
    edges = json.loads(kj.read_text()).get("z_edges")
    z_edges = summary["config"]["z_edges"]
    if edges is None or not np.allclose(edges, z_edges, rtol=0, atol=1e-12):
        return None, f"{str(kj)!r} has redshift bins {edges}, the measurement {z_edges}"
    return eps, str(kj)


def measured_catalogue_path(summary: dict, kind: str) -> Path:
    """The ``kind`` catalogue's file of the measurement (measure.json's resolved path),
    refused when it is missing or changed since (its SHA-256)."""
    entry = summary["catalogues"][kind]
    path = Path(summary.get("catalogue_paths_resolved", {}).get(kind, entry["path"]))
    if not path.is_file() or file_sha256(path) != entry["sha256"]:
        raise ConfigError(
            f"'measurement': its {kind} catalogue {str(path)!r} is missing or changed since "
            "the measurement (SHA-256 differs); what follows needs the measured one",
            fields=("measurement",),
        )
    return path


def measured_catalogue(summary: dict, kind: str):
    """The ``kind`` catalogue the measurement read (:func:`measured_catalogue_path`), with
    its column mapping."""
    from jaxdipole.sky.catalogues import read_sky_catalogue

    path = measured_catalogue_path(summary, kind)
    return read_sky_catalogue(path, kind, summary["columns"].get(kind) or None)


def _template_key(summary: dict, config: FitConfig) -> str:
    parts = {
        "catalogues": summary["catalogues"],
        "columns": summary["columns"],
        "cosmology": summary["cosmology"],
        "measure_config": summary["config"],
        "fit": {
            k: v
            for k, v in config.as_dict().items()
            if k not in ("covariance", "covariance_file", "covariance_samples", "d_min_mpc_h")
        },
    }
    text = json.dumps(parts, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _power(cosmo: Cosmology, name: str):
    from jaxdipole.power import linear_power_z0, load_power_emulator

    emu = load_power_emulator() if name == "camb-emu" else None
    return lambda k: np.asarray(linear_power_z0(cosmo, np.asarray(k), emu))


def fit_template(
    summary: dict, config: FitConfig, cosmo: Cosmology, kappa=None, randoms=None
) -> np.ndarray:
    """The fit's template [n_bins, n_d] for the measurement of ``summary`` (module
    docstring); ``kappa``: other kappa positions than the measurement's (a null test's half),
    ``randoms``: the measurement's randoms where the caller has read them."""
    from jaxdipole.measure.expectation import b0_bias, footprint_expectation

    randoms = measured_catalogue(summary, "randoms") if randoms is None else randoms
    kappa = measured_catalogue(summary, "kappa") if kappa is None else kappa
    mconfig = MeasureConfig(**summary["config"])
    return footprint_expectation(
        randoms,
        cosmo,
        mconfig,
        b0_bias(config.bias_b0, cosmo),
        _power(cosmo, config.power),
        smoothing_mpc_h=config.smoothing_mpc_h,
        n_numbers=config.n_numbers,
        n_kappa=config.n_kappa,
        seed=config.seed,
        kappa_positions=kappa,
        redshift_response=config.epsilon(mconfig.n_bins),
    )


def fitted_separations(summary: dict, config: FitConfig) -> np.ndarray:
    """Which of the measurement's separations the fit keeps (d >= d_min_mpc_h); fewer than
    two is refused."""
    d = np.asarray(summary["config"]["d_mpc_h"], dtype=float)
    keep = d >= (config.d_min_mpc_h or 0.0)
    if keep.sum() < 2:
        raise ConfigError(
            f"fit option 'd_min_mpc_h' = {config.d_min_mpc_h}: leaves {int(keep.sum())} of the "
            f"measurement's separations {d.tolist()}; at least two are needed",
            fields=("d_min_mpc_h",),
        )
    return keep


def run_fit(measurement, config: FitConfig, out=None, note=None, summary=None) -> dict:
    """Fit A_D to the measurement in folder ``measurement`` (module docstring); writes
    ``fit.json`` into ``out`` (default: the measurement folder) and returns its content.
    ``summary``: its measure.json, where the caller has read it already."""
    measurement = Path(measurement)
    out = measurement if out is None else Path(out)
    note = note or (lambda text: None)
    if summary is None:
        summary = read_measurement_summary(measurement)
    cosmo = Cosmology(**summary["cosmology"])
    d = np.asarray(summary["config"]["d_mpc_h"], dtype=float)
    keep = fitted_separations(summary, config)
    cov = covariances(summary, config, keep)  # refused before the template's cost
    key = _template_key(summary, config)
    path = out / "fit_templates" / f"{key}.npz"
    if path.exists():
        template = read_chunk(path, ("template",), "fit template")["template"]
    else:
        note("computing the template over the measurement's own pairs")
        template = fit_template(summary, config, cosmo)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, {"template": template})
    xi = np.asarray([b["xi"] for b in summary["bins"]], dtype=float)
    z_edges = summary["config"]["z_edges"]
    result = {
        "jaxdipole_version": __version__,
        "measurement": str(measurement),
        "fit_options": config.as_dict(),
        "template": {
            "what": "linear-theory mean of the estimator over the measurement's own "
            "footprint, n(z) and kappa positions (measure/expectation.py), b(z) = b0 / D(z), "
            f"P(k) {config.power}, smoothing {config.smoothing_mpc_h:g} Mpc/h, kappa_hat's Doppler "
            f"response: {config.doppler_response}",
            "redshift_response": config.epsilon(len(xi)).tolist(),
            "file": str(path),
            "d_mpc_h": d[keep].tolist(),
            "xi": template[:, keep].tolist(),
        },
        "covariance": {
            "kind": cov["kind"],
            **({"n_regions": cov["n_regions"]} if "n_regions" in cov else {}),
            **({"file": cov["file"]} if "file" in cov else {}),
            "hartlap_factor_per_bin": cov["hartlap_per_bin"],
            "hartlap_factor_combined": cov["hartlap_joint"],
            "per_bin": [c.tolist() for c in cov["per_bin"]],
        },
        "fit": fit_amplitudes(xi[:, keep], template[:, keep], cov, z_edges),
    }
    write_text_atomic(out / "fit.json", json.dumps(result, indent=1))
    return result
