"""Figures of the size-noise stage (the paper's Figs. of Section 3)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np

from jaxdipole.sizes.estimators.scatter import fine_curve


def _bin_labels(z_edges):
    return [f"{lo:.2f}-{hi:.2f}" for lo, hi in zip(z_edges[:-1], z_edges[1:])]


def plot_distributions(sel, z_edges, path):
    """dN/dz, dN/dR and dN/dm_r of the selected galaxies, per redshift bin."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    axes[0].hist(
        sel.z, bins=np.arange(z_edges[0], z_edges[-1] + 1e-9, 0.01), histtype="step", color="k"
    )
    for e in z_edges:
        axes[0].axvline(e, color="0.7", lw=0.5)
    axes[0].set_xlabel("z")
    axes[0].set_ylabel("galaxies per 0.01 in z")
    ib = np.digitize(sel.z, z_edges) - 1
    r_bins = np.geomspace(max(sel.r_half_arcsec.min(), 1e-2), sel.r_half_arcsec.max(), 40)
    m_bins = np.arange(np.floor(sel.mag_r.min()), np.ceil(sel.mag_r.max()) + 0.1, 0.1)
    for i, lab in enumerate(_bin_labels(z_edges)):
        axes[1].hist(sel.r_half_arcsec[ib == i], bins=r_bins, histtype="step", label=lab)
        axes[2].hist(sel.mag_r[ib == i], bins=m_bins, histtype="step", label=lab)
    axes[1].set_xscale("log")
    axes[1].set_xlabel("R [arcsec]")
    axes[2].set_xlabel("$m_r$")
    for ax in axes[1:]:
        ax.set_ylabel("galaxies")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_intrinsic_map(intrinsic, path):
    """sigma_kappa,intrinsic in (m_r, z) cells with count contours."""
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    ext = [
        intrinsic.z_fine_edges[0],
        intrinsic.z_fine_edges[-1],
        intrinsic.mag_edges[0],
        intrinsic.mag_edges[-1],
    ]
    im = ax.imshow(
        intrinsic.cell_sigma_ratio,
        origin="lower",
        aspect="auto",
        extent=ext,
        vmin=0,
        vmax=1,
        cmap="viridis",
    )
    zc = 0.5 * (intrinsic.z_fine_edges[1:] + intrinsic.z_fine_edges[:-1])
    mc = 0.5 * (intrinsic.mag_edges[1:] + intrinsic.mag_edges[:-1])
    if (
        intrinsic.cell_counts.max() > 0 and min(intrinsic.cell_counts.shape) >= 2
    ):  # contour needs a 2-d grid
        ax.contour(zc, mc, intrinsic.cell_counts, levels=6, colors="w", linewidths=0.6)
    fig.colorbar(im, ax=ax, label=r"$\sigma_{\kappa,\rm intrinsic}$ = std(R)/mean(R)")
    ax.set_xlabel("z")
    ax.set_ylabel("$m_r$")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_intrinsic_curve(intrinsic, path):
    """<sigma_kappa,intrinsic>(z): fine cells and the redshift bins."""
    zf, sig = fine_curve(intrinsic)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(zf, sig, "--", color="C1", label="fine z cells, averaged over $m_r$")
    ax.stairs(intrinsic.sigma_ratio, intrinsic.z_edges, color="maroon", label="redshift bins")
    mids = 0.5 * (intrinsic.z_edges[1:] + intrinsic.z_edges[:-1])
    ax.plot(mids, intrinsic.sigma_ratio, "s", color="maroon")
    ax.plot(
        mids, intrinsic.sigma_lnr, "o", mfc="none", color="k", label="std(ln R) (Alsing et al.)"
    )
    ax.set_xlabel("z")
    ax.set_ylabel(r"$\langle\sigma_{\kappa,\rm intrinsic}\rangle$")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_measured(res, path):
    """|R_meas - R_true| / R_true of each imaged galaxy against m_r, z and R."""
    ok = res["ok"].astype(bool)
    frac = np.abs(res["r_meas_arcsec"][ok] - res["r_true_arcsec"][ok]) / res["r_true_arcsec"][ok]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4), sharey=True)
    for ax, key, lab in zip(axes, ("mag_r", "z", "r_true_arcsec"), ("$m_r$", "z", "R [arcsec]")):
        ax.plot(res[key][ok], frac, ".", ms=2)
        ax.set_xlabel(lab)
        ax.set_yscale("log")
    axes[2].set_xscale("log")
    axes[2].xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    axes[0].set_ylabel(r"$|R_{\rm meas} - R_{\rm true}| / R_{\rm true}$")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_stamps(folder: Path, res, path, n=6):
    """Six example stamps (if kept), spread in R."""
    stamps = {}
    for p in sorted(Path(folder).glob("stamps_*.npz")):
        with np.load(p) as f:
            stamps.update({k: f[k] for k in f.files if k.startswith("image_")})
    index = {int(r): i for i, r in enumerate(res["row"])}
    rows = sorted(
        (r for r in index if f"image_{r}" in stamps), key=lambda r: res["r_true_arcsec"][index[r]]
    )
    if not rows:
        return False
    pick = [rows[i] for i in np.linspace(0, len(rows) - 1, min(n, len(rows))).astype(int)]
    fig, axes = plt.subplots(1, len(pick), figsize=(2.6 * len(pick), 2.9), squeeze=False)
    for ax, r in zip(axes[0], pick):
        i = index[r]
        img = stamps[f"image_{r}"]
        ax.imshow(np.arcsinh(img / max(np.std(img), 1e-12)), cmap="gray", origin="lower")
        ax.set_title(
            f'R={res["r_true_arcsec"][i]:.2f}", $m_r$={res["mag_r"][i]:.1f}, z={res["z"][i]:.2f}',
            fontsize=7,
        )
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def write_sizes_figures(out, sel, intrinsic, res, z_edges) -> list[Path]:
    out = Path(out)
    paths = [
        out / "sizes_distributions.png",
        out / "sizes_intrinsic_map.png",
        out / "sizes_intrinsic_z.png",
        out / "sizes_measured.png",
    ]
    plot_distributions(sel, np.asarray(z_edges), paths[0])
    plot_intrinsic_map(intrinsic, paths[1])
    plot_intrinsic_curve(intrinsic, paths[2])
    plot_measured(res, paths[3])
    if plot_stamps(out, res, out / "sizes_stamps.png"):
        paths.append(out / "sizes_stamps.png")
    return paths
