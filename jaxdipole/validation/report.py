"""The simulation check's report: the printed table and validation_table.txt."""

from __future__ import annotations

from pathlib import Path

from jaxdipole._io import write_text_atomic


def write_validation_outputs(out, summary: dict, figures: bool = True) -> list[Path]:
    """validation_table.txt (validation.json is written by the run) and the figures."""
    out = Path(out)
    write_text_atomic(out / "validation_table.txt", format_validation_table(summary) + "\n")
    paths = [out / "validation.json", out / "validation_table.txt"]
    if figures:
        from jaxdipole.validation.plots import write_validation_figures

        paths += write_validation_figures(out, summary)
    return paths


def format_validation_table(summary: dict) -> str:
    """The printed table: mean chi^2 and variance ratios per case and treatment."""
    cfg = summary["config"]
    head = (
        f"{'z':>5} {'nbar*lp^3':>9} {'data':>12} {'chi2/dof (p) vs lattice':>24} {'amplitude':>13} "
        f"{'noise var / galaxy':>18} {'/ cell':>12} {'total var / lattice':>19} {'/ continuum':>11}"
    )
    lines = [
        f"Simulation check: {cfg['n_realisations']} boxes per case, {cfg['n_side']}^3 cells of {cfg['l_p_mpc_h']} Mpc/h, "
        f"counts {cfg['counts']}",
        head,
        "-" * len(head),
    ]
    own = {"cell": "cell", "galaxy_sum": "galaxy", "galaxy_mean": "galaxy_mean"}
    for row in summary["cases"]:
        r = row["result"]
        for name in ("cell", "galaxy_sum", "galaxy_mean"):
            m = r["mean"][name]
            nv = r["noise_variance"][name]
            tv = r["total_variance"][name]
            cont = tv["continuum_cell" if name == "cell" else "continuum_galaxy"]
            lines.append(
                f"{row['z_mid']:5.2f} {row['nbar_lp3']:9.3f} {name:>12} "
                f"{m['chi2_lattice']:8.1f}/{m['dof']:<3d} ({m['p_lattice']:.2f}){'':>6} "
                f"{m['amplitude']:6.3f}+-{m['amplitude_err']:.3f} "
                f"{nv['galaxy']['mean']:8.3f}+-{nv['galaxy']['err']:.3f} "
                f"{nv['cell']['mean']:6.2f}+-{nv['cell']['err']:.2f} "
                f"{tv[own[name]]['mean']:11.3f}+-{tv[own[name]]['err']:.3f} {cont['mean']:11.3f}"
            )
    lines.append("amplitude: A fitted in <xi_hat> = A xi_lattice")
    if cfg["counts"] == "clustered":
        for row in summary["cases"]:
            r = row["result"]
            lines.append(
                f"clustered counts, z = {row['z_mid']:.2f}: rms Delta per cell {r['sigma_delta_cell']:.2f}; clipping at -1 "
                f"predicts galaxy amplitudes ~{r['clipping_factor']:.3f} (Price's theorem), and the Gaussian covariances do not apply"
            )
    lines.append(
        "noise var: Var(xi_hat(Delta_obs, kappa_noise)) over the model's Xi_2 + Xi_3 on the lattice, mean over d"
    )
    lines.append(
        "total var: Var(xi_hat) over the lattice covariance of the data's own model; continuum: over the forecast's"
    )
    lines += summary["verdict"]
    return "\n".join(lines)
