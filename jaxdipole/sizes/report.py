"""``jaxdipole sizes``'s report: the printed per-bin table of a run's summary."""

from __future__ import annotations


def format_sizes_table(summary: dict, out) -> str:
    """The printed per-bin table of a sizes run (``out``: its folder, for the hint)."""
    head = f"{'z bin':>11} {'N_obj':>6} {'failed':>6} {'sig_meas':>8} {'sig_int':>8} {'(lnR)':>6} {'sig_tot':>8} {'b_kappa':>8}"
    lines = [
        f"size noise, measurer {summary['config']['measurer']}: {summary['n_measured']} galaxies imaged of "
        f"{summary['n_selected']} selected",
        head,
    ]
    for b in summary["bins"]:
        lines.append(
            f"{b['z_lo']:5.2f}-{b['z_hi']:<5.2f} {b['n_obj']:6d} {b['n_failed']:6d} {b['sigma_kappa_measured']:8.4f} "
            f"{b['sigma_kappa_intrinsic']:8.4f} {b['sigma_kappa_intrinsic_lnR']:6.3f} {b['sigma_kappa_total']:8.4f} "
            f"{b['b_kappa_arcsec']:8.4f}"
        )
    lines.append(
        f"dropped rows: {summary['dropped_rows']}; outside the BGS cut or z range: {summary['failed_bgs_cut_or_z']}; "
        f"cuts applied: {', '.join(summary['cuts_applied'])}"
    )
    lines.append(
        f"wrote {out}/sigma_kappa.json (use: jaxdipole forecast --sigma-kappa {out}/sigma_kappa.json)"
        + (f" and {len(summary.get('figures', []))} figures" if summary.get("figures") else "")
    )
    return "\n".join(lines)
