"""``jaxdipole sizes``'s printed per-bin table of a run's summary."""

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
    lines += _estimator_lines(summary)
    lines.append(
        f"dropped rows: {summary['dropped_rows']}; outside the BGS cut or z range: {summary['failed_bgs_cut_or_z']}; "
        f"cuts applied: {', '.join(summary['cuts_applied'])}"
    )
    lines.append(
        f"wrote {out}/sigma_kappa.json (use: jaxdipole forecast --sigma-kappa {out}/sigma_kappa.json)"
        + (f" and {len(summary.get('figures', []))} figures" if summary.get("figures") else "")
    )
    return "\n".join(lines)


def _estimator_lines(summary: dict) -> list[str]:
    """Per estimator: response +- error and sigma_kappa_effective per bin."""
    if "estimators" not in summary:
        return []
    lines = [
        f"kappa estimators (response from: {summary['response_method']}; default "
        f"{summary['default_estimator']!r}): response, sigma_kappa_effective = total / |response|"
    ]
    for name, rows in summary["estimators"].items():
        cells = []
        for r in rows:
            resp = (
                "  n/a "
                if r["response"] is None
                else f"{r['response']:6.3f}+-{r['response_error']:.3f}"
            )
            eff = (
                "no kappa info"
                if r["sigma_kappa_effective"] is None
                else f"{r['sigma_kappa_effective']:.3f}"
            )
            cells.append(f"{resp} {eff}")
        lines.append(f"  {name:19s} " + " | ".join(cells))
    return lines
