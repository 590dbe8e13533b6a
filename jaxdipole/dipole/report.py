"""Per-bin summary of a forecast: the rows of its table and the files it writes (the
printed table is the command line's, jaxdipole/cli/forecast_table.py)."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import numpy as np

from jaxdipole._io import write_atomic, write_text_atomic
from jaxdipole._version import __version__
from jaxdipole.dipole.pipeline import Forecast

# Ye et al. (2025) Sec. 4: total S/N per bin for the desi-bgs-lsst-y1 set-up (cell model).
PAPER_SNR = {"ye2025": (12.98, 12.97, 12.66, 10.41)}


def summary_rows(fc: Forecast) -> list[dict]:
    """One dict per redshift bin: the survey numbers and the S/N of forecast ``fc``."""
    # one copy to NumPy: indexing a JAX array eagerly compiles a slice per call
    survey = fc.prepared.survey
    numbers, integ, result = jax.tree.map(np.asarray, (fc.numbers, fc.integ, fc.result))
    d, snr_d = integ.d_mpc_h, result.snr_d
    vol = integ.vol_per_deg2_mpc3_h3 * survey.area_deg2
    paper = PAPER_SNR.get(survey.name)
    rows = []
    for i in range(survey.n_bins):
        nbar = float(numbers.nbar_h3_mpc3[i])
        rows.append(
            {
                "z_lo": survey.z_edges[i],
                "z_hi": survey.z_edges[i + 1],
                "b": float(numbers.b[i]),
                "f": float(numbers.f[i]),
                "nbar_h3_mpc3": nbar,
                "nbar_lp3": nbar * survey.l_p_mpc_h**3,
                "sigma_kappa": float(numbers.sigma_kappa[i]),
                "volume_gpc3_h3": float(vol[i]) / 1e9,
                "peak_snr": float(snr_d[i].max()),
                "peak_d_mpc_h": float(d[snr_d[i].argmax()]),
                "total_snr": float(result.snr_bins[i]),
                "paper_total_snr": None if paper is None else paper[i],
                # z_nodes > 1: the bin-centre S/N and the centre template's best-fit
                # amplitude to the bin-averaged signal (a centre fit biases f by this)
                "centre_total_snr": None if fc.centre is None else float(fc.centre.snr_bins[i]),
                "amplitude_ratio": None
                if fc.amplitude_ratio is None
                else float(fc.amplitude_ratio[i]),
                # the lensing dipole in units of the Doppler one (best-fit amplitude)
                "lensing_over_doppler": None
                if fc.lensing_ratio is None
                else float(fc.lensing_ratio[i]),
                **_environment_row(fc, i),
            }
        )
    return rows


def _environment_row(fc: Forecast, i: int) -> dict:
    """The environment term of bin i (dipole/environment.py), where the survey gives it."""
    if fc.environment is None:
        return {}
    # NumPy first: each eager index of a JAX array compiles a slice (0.1 s a forecast)
    env, ratio, snr = jax.tree.map(
        np.asarray, tuple(fc.environment[k] for k in ("terms", "ratio", "snr"))
    )
    return {
        # the kappa estimator's environment bias, its power over the white kappa noise at
        # k = 0.1 h/Mpc, the spurious dipole's best-fit amplitude in units of the Doppler
        # one, and the S/N with its power in the covariance
        "b_kappa": float(env.b_kappa[i]),
        "environment_power_over_kappa_noise_k0.1": float(env.power_ratio[i]),
        "environment_dipole_over_doppler": float(ratio[i]),
        "total_snr_with_environment_power": float(snr[i]),
    }


def velocity_response_ratio(prep) -> np.ndarray:
    """eta_v / eta per bin at the bin centre: the Doppler prefactor over 1 - 1/(calH r)
    (1 unless the options' doppler_response is 'velocity')."""
    from jaxdipole.dipole.signal import doppler_prefactor

    integ = prep.integ
    bare = 1.0 - 1.0 / (np.asarray(integ.calH_h_mpc) * np.asarray(integ.r_mpc_h))
    return np.asarray(doppler_prefactor(integ, prep.numbers)) / bare


def write_outputs(outdir, fc: Forecast, rows) -> list[Path]:
    """forecast.json (inputs, options, table, S/N), forecast.csv (table), forecast.npz (arrays)."""
    prep, result = fc.prepared, fc.result
    survey, cosmo, integ = prep.survey, prep.cosmo, prep.integ
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    meta = {
        "jaxdipole_version": __version__,
        "survey": survey.name,
        "survey_description": survey.description,
        "kappa_estimator": survey.kappa_estimator,
        "sigma_kappa": list(survey.sigma_kappa),
        # not in the S/N (the response taken as known); the prior `fisher` marginalises
        "response_prior": survey.response_prior_record(),
        # epsilon_z = eta_z / eta, and eta_v / eta at each bin's centre: 1 unless the
        # doppler_response is 'velocity' (sizes/estimators/velocity.py)
        "redshift_response": None
        if survey.redshift_response is None
        else list(survey.redshift_response),
        "doppler_response_over_magnification_response": velocity_response_ratio(prep).tolist(),
        "noise_model": prep.options.noise,
        "forecast_options": prep.options.as_dict(),
        "cosmology": {
            k: float(getattr(cosmo, k))
            for k in ("Omega_c", "Omega_b", "h", "sigma8", "n_s", "N_eff")
        },
        "area_deg2": survey.area_deg2,
        "l_p_mpc_h": survey.l_p_mpc_h,
        "separations_mpc_h": list(survey.separations_mpc_h),
        "d_min_mpc_h": survey.separations_mpc_h[0],
        "bins": rows,
        "total_snr_combined": float(result.snr_all),
        "snr_d": np.asarray(result.snr_d).tolist(),
        "xi_dipole": np.asarray(result.xi).tolist(),
    }
    paths = [outdir / "forecast.json", outdir / "forecast.csv", outdir / "forecast.npz"]
    write_text_atomic(paths[0], json.dumps(meta, indent=1))
    keys = list(rows[0])
    opts = " ".join(f"{k}={v}" for k, v in prep.options.as_dict().items())
    csv = [f"# jaxdipole {__version__}, forecast options: {opts}", ",".join(keys)]
    csv += [",".join("" if r[k] is None else repr(r[k]) for k in keys) for r in rows]
    write_text_atomic(paths[1], "\n".join(csv) + "\n")
    t = result.terms
    write_atomic(
        paths[2],
        dict(
            options=np.asarray(json.dumps(prep.options.as_dict())),
            d_mpc_h=np.asarray(integ.d_mpc_h),
            z_edges=np.asarray(survey.z_edges),
            xi=np.asarray(result.xi),
            cov=np.asarray(result.cov),
            xi1=np.asarray(t.xi1),
            xi2=np.asarray(t.xi2),
            xi3=np.asarray(t.xi3),
            xi4=np.asarray(t.xi4),
            snr_d=np.asarray(result.snr_d),
            snr_bins=np.asarray(result.snr_bins),
        ),
    )
    return paths
