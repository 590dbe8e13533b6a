"""The table and the figure of `jaxdipole compare`."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _bins(values, fmt) -> str:
    return ", ".join(fmt.format(v) for v in values)


def format_compare_table(summary: dict) -> str:
    """Markdown: one row per pairing, best total S/N first."""
    s = summary["settings"]
    opts = s["forecast_options"]
    head = (
        f"kappa estimator {s['estimator']}, noise {opts['noise']}, spectra {opts['spectra']}, "
        f"shells {opts['shells']}, depth {opts['depth']}, "
        + ("each region's own footprint, " if s.get("footprint") == "own" else "")
        + "d_min "
        f"{s['d_min_mpc_h'] if s['d_min_mpc_h'] is not None else 'survey first'}, "
        f"dipole Fisher with a {s['b_prior_frac']:g} b prior"
    )
    rows = [
        head,
        "",
        "| pairing | imaging | area deg^2 | S/N | S/N per bin | sigma(f)/f per bin | sigma(gamma) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in sorted(summary["pairings"], key=lambda r: -r["snr_total"]):
        rows.append(
            f"| {r['pairing']} | {' + '.join(_imaging(reg) for reg in r['regions'])} | "
            f"{r['area_deg2']:,.0f} | "
            f"{r['snr_total']:.2f} | {_bins(r['snr_bins'], '{:.2f}')} | "
            f"{_bins(r['sigma_f_over_f'], '{:.2f}')} | {r['sigma_gamma']:.2f} |"
        )
    return "\n".join(rows)


def _imaging(region: dict) -> str:
    fp = region.get("footprint")
    return region["imaging"] + (f" ({fp})" if fp else "")


def plot_compare(summary: dict, path) -> Path:
    """Four panels: total S/N, S/N per bin, sigma(f)/f per bin, sigma(gamma)."""
    import matplotlib.pyplot as plt

    res = sorted(summary["pairings"], key=lambda r: -r["snr_total"])
    names = [r["pairing"] for r in res]
    fig, ax = plt.subplots(2, 2, figsize=(12, 8))
    y = np.arange(len(res))
    ax[0, 0].barh(y, [r["snr_total"] for r in res])
    ax[0, 0].set(yticks=y, yticklabels=names, xlabel="total S/N")
    ax[0, 0].invert_yaxis()
    ax[1, 1].barh(y, [r["sigma_gamma"] for r in res])
    ax[1, 1].set(yticks=y, yticklabels=names, xlabel="sigma(gamma), dipole alone")
    ax[1, 1].invert_yaxis()
    for r in res:
        z = np.asarray(r["z_edges"])
        zm = 0.5 * (z[1:] + z[:-1])
        ax[0, 1].plot(zm, r["snr_bins"], "o-", label=r["pairing"])
        ax[1, 0].plot(zm, r["sigma_f_over_f"], "o-", label=r["pairing"])
    ax[0, 1].set(xlabel="z", ylabel="S/N per bin")
    ax[1, 0].set(xlabel="z", ylabel="sigma(f)/f per bin", yscale="log")
    ax[0, 1].legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
