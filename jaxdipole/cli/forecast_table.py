"""``jaxdipole forecast``'s printed table and its notes (the rows are dipole/report.py's)."""

from __future__ import annotations

import numpy as np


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
    o = options.as_dict()  # by flat key: the grouped options read as the flat ones did
    fog = (
        f", fingers of god {o['fog']} sigma_v = {o['fog_sigma_v_mpc_h']:g} Mpc/h"
        if o["fog_sigma_v_mpc_h"] > 0
        else ""
    )
    lines = [
        f"Doppler magnification dipole forecast, kappa noise model '{options.noise}', P(k) {options.power}, "
        f"spectra {o['spectra']}{fog}, separation shells {shells}, depth {options.depth}, "
        f"sky {options.sky}"
        + (
            f", footprint {o['footprint']} (its area and pair-count window; Xi_2's window "
            f"{o['footprint_window']}, Xi_1's {o['footprint_xi1_window']})"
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
