"""Per-bin summary of a forecast: the printed table and the files written by the CLI."""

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


def format_table(rows, combined, options, kappa_estimator: str = "eta1") -> str:
    """The printed per-bin table; ``options``: the :class:`ForecastOptions` it was made with,
    ``kappa_estimator`` what its sigma_kappa is (survey.KAPPA_ESTIMATORS)."""
    head = (
        f"{'z range':>11} {'b':>5} {'f':>5} {'nbar[h3/Mpc3]':>13} {'nbar*lp^3':>9} {'sig_k':>5} "
        f"{'V[Gpc3/h3]':>10} {'peak S/N':>8} {'at d':>5} {'total S/N':>9} {'paper':>6}"
    )
    shells = (
        "paper (l_p)"
        if options.shell_width_mpc_h is None
        else f"contiguous {options.shell_width_mpc_h:g} Mpc/h"
    )
    fog = (
        f", fingers of god {options.fog} sigma_v = {options.fog_sigma_v_mpc_h:g} Mpc/h"
        if options.fog_sigma_v_mpc_h > 0
        else ""
    )
    lines = [
        f"Doppler magnification dipole forecast, kappa noise model '{options.noise}', P(k) {options.power}, "
        f"spectra {options.spectra}{fog}, separation shells {shells}, depth {options.depth}, "
        f"sky {options.sky}"
        + (
            f", footprint {options.footprint} (its area and pair-count window; Xi_2's window "
            f"{options.footprint_window}, Xi_1's {options.footprint_xi1_window})"
            if options.footprint is not None
            else ""
        )
        + (", with Xi_4" if options.kappa_shot else ""),
        "sig_k: "
        + (
            "sigma_kappa as given, the noise per unit response (an effective sigma_kappa, or a "
            "scatter with the response taken as 1, the paper's assumption)"
            if kappa_estimator == "eta1"
            else f"sigma_kappa,effective of the '{kappa_estimator}' kappa estimator (total / |response|)"
        ),
        head,
        "-" * len(head),
    ]
    for r in rows:
        paper = "" if r["paper_total_snr"] is None else f"{r['paper_total_snr']:6.2f}"
        lines.append(
            f"{r['z_lo']:5.2f}-{r['z_hi']:<5.2f} {r['b']:5.2f} {r['f']:5.3f} {r['nbar_h3_mpc3']:13.3e} "
            f"{r['nbar_lp3']:9.3f} {r['sigma_kappa']:5.2f} {r['volume_gpc3_h3']:10.3f} {r['peak_snr']:8.2f} "
            f"{r['peak_d_mpc_h']:5.0f} {r['total_snr']:9.2f} {paper:>6}"
        )
    lines.append(f"all bins combined: S/N = {combined:.2f}")
    if rows[0].get("lensing_over_doppler") is not None:
        lines.append(
            "lensing dipole (Delta in front of the kappa galaxy) / Doppler dipole, best-fit "
            "amplitude per bin: "
            + ", ".join(f"{r['lensing_over_doppler']:+.4f}" for r in rows)
            + (
                " (included in the signal)"
                if options.lensing
                else " (not in the signal: --lensing)"
            )
        )
    if rows[0].get("b_kappa") is not None:
        lines.append(
            "kappa_hat's environment term (b_kappa delta_m): b_kappa per bin "
            + ", ".join(f"{r['b_kappa']:.4f}" for r in rows)
            + "; its power / the white kappa noise at k = 0.1 h/Mpc "
            + ", ".join(f"{r['environment_power_over_kappa_noise_k0.1']:.3g}" for r in rows)
            + "; spurious dipole / Doppler dipole, best-fit amplitude "
            + ", ".join(f"{r['environment_dipole_over_doppler']:+.4f}" for r in rows)
            + "; S/N with its power in the covariance "
            + ", ".join(f"{r['total_snr_with_environment_power']:.2f}" for r in rows)
            + " (not in the forecast above)"
        )
    if rows[0].get("amplitude_ratio") is not None:
        lines.append(
            f"averaged over {options.z_nodes} sub-shells per bin (pair weights); bin-centre S/N: "
            + ", ".join(f"{r['centre_total_snr']:.2f}" for r in rows)
            + "; amplitude of the bin-centre template fitted to the averaged signal: "
            + ", ".join(f"{r['amplitude_ratio']:.4f}" for r in rows)
        )
    if any(r["paper_total_snr"] is not None for r in rows):
        lines.append(
            "paper: Ye et al. 2025, cell model, b and nbar from Andrianomena et al. 2019 (see docs/results.md)"
        )
    return "\n".join(lines)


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


# Xi_4 (the kappa galaxies' own velocity shot noise) left out by default: worth a note when
# it would add more than this fraction of the covariance's diagonal somewhere
KAPPA_SHOT_NOTE_FRACTION = 0.1


def kappa_shot_note(fc) -> str | None:
    """A note when the forecast leaves Xi_4 out (no --kappa-shot) and Xi_4 is more than
    KAPPA_SHOT_NOTE_FRACTION of the covariance's diagonal in some bin: a survey with little
    size noise (sigma_kappa -> 0) or few galaxies is then limited by it, and the S/N
    without it is too high."""
    if fc.prepared.options.kappa_shot:
        return None
    t = fc.result.terms
    diag = lambda x: np.diagonal(np.asarray(x), axis1=-2, axis2=-1)  # noqa: E731
    ratio = diag(t.xi4) / np.maximum(diag(t.xi1) + diag(t.xi2) + diag(t.xi3), 1e-300)
    worst = float(np.max(ratio))
    if not worst > KAPPA_SHOT_NOTE_FRACTION:
        return None
    b = int(np.unravel_index(np.argmax(ratio), ratio.shape)[0])
    return (
        f"the kappa shot noise Xi_4, left out by default, is {worst:.3g} times the rest of "
        f"the covariance's diagonal in z bin {b}: this S/N leaves it out; --kappa-shot "
        "includes it"
    )
