"""The paper's forecast figures (Figs. xi, snr, covar_corr, app:cov) with matplotlib."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np


def _labels(z_edges):
    return [f"{lo:.2f} <= z < {hi:.2f}" for lo, hi in zip(z_edges[:-1], z_edges[1:])]


def _finish_line_plot(fig, ax, ylabel, path):
    ax.set_xlabel(r"$d$ [Mpc/$h$]")
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_signal(d, xi, cov, z_edges, path):
    """d^2 xi_dip with 1-sigma bands (the paper's Fig. xi shape is that of d^2 xi)."""
    fig, ax = plt.subplots(figsize=(6, 4))
    for x, c, lab in zip(xi, cov, _labels(z_edges)):
        sig = np.sqrt(np.diag(c))
        line = ax.plot(d, d**2 * x, label=lab)[0]
        ax.fill_between(d, d**2 * (x - sig), d**2 * (x + sig), color=line.get_color(), alpha=0.2)
    ax.axhline(0, color="k", lw=0.5)
    _finish_line_plot(fig, ax, r"$d^2\,\xi^{\Delta\kappa}_{\rm dip}(d)$ [(Mpc/$h$)$^2$]", path)


def plot_snr(d, snr_d, z_edges, path):
    fig, ax = plt.subplots(figsize=(6, 4))
    for s, lab in zip(snr_d, _labels(z_edges)):
        ax.plot(d, s, marker=".", label=lab)
    _finish_line_plot(fig, ax, r"$S/N(d)$", path)


def plot_cov_matrices(d, terms, z_label, path):
    """Covariance (top) and correlation (bottom) of Xi_1, Xi_2, Xi_3 and their total, one bin."""
    names = [r"$\Xi_1$", r"$\Xi_2$", r"$\Xi_3$", "Total"]
    mats = list(terms) + [sum(terms)]
    fig, axes = plt.subplots(2, 4, figsize=(15, 7.2), constrained_layout=True)
    vmax = max(np.abs(m).max() for m in mats)
    ext = [d[0], d[-1], d[-1], d[0]]
    for ax, m, name in zip(axes[0], mats, names):
        im0 = ax.imshow(m, extent=ext, cmap="viridis", vmin=0, vmax=vmax)
        ax.set_title(f"{name} covariance")
    fig.colorbar(im0, ax=axes[0], shrink=0.8)
    for ax, m, name in zip(axes[1], mats, names):
        s = np.sqrt(np.diag(m))
        im1 = ax.imshow(m / np.outer(s, s), extent=ext, cmap="RdBu_r", vmin=-1, vmax=1)
        ax.set_title(f"{name} correlation")
    fig.colorbar(im1, ax=axes[1], shrink=0.8)
    for ax in axes.ravel():
        ax.set_xlabel(r"$d'$ [Mpc/$h$]")
        ax.set_ylabel(r"$d$ [Mpc/$h$]")
    fig.suptitle(f"Dipole covariance, {z_label}")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_cov_diagonals(d, terms_by_bin, z_edges, path):
    """sqrt of the diagonal of each Xi_i against d, one panel per bin (paper Fig. app:cov)."""
    n = len(terms_by_bin)
    fig, axes = plt.subplots(1, n, figsize=(3.6 * n, 3.4), sharey=True, constrained_layout=True)
    axes = np.atleast_1d(axes)
    for ax, terms, lab in zip(axes, terms_by_bin, _labels(z_edges)):
        for m, name in zip(
            list(terms) + [sum(terms)], [r"$\Xi_1$", r"$\Xi_2$", r"$\Xi_3$", "Total"]
        ):
            ax.loglog(d, np.sqrt(np.diag(m)), label=name, ls="--" if name == "Total" else "-")
        ax.set_title(lab, fontsize=9)
        ax.set_xlabel(r"$d$ [Mpc/$h$]")
    axes[0].set_ylabel(r"$\sqrt{\Xi_i(d,d)}$")
    axes[0].legend(fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_forecast_figures(outdir, d, result, z_edges) -> list[Path]:
    """All four forecast figures into ``outdir``; returns their paths."""
    outdir = Path(outdir)
    xi, cov = np.asarray(result.xi), np.asarray(result.cov)
    t = result.terms
    terms = [
        (np.asarray(t.xi1[i]), np.asarray(t.xi2[i]), np.asarray(t.xi3[i]))
        for i in range(xi.shape[0])
    ]
    paths = [
        outdir / n
        for n in ("signal.png", "snr.png", "covariance_bin0.png", "covariance_diagonals.png")
    ]
    plot_signal(d, xi, cov, z_edges, paths[0])
    plot_snr(d, np.asarray(result.snr_d), z_edges, paths[1])
    plot_cov_matrices(d, terms[0], _labels(z_edges)[0], paths[2])
    plot_cov_diagonals(d, terms, z_edges, paths[3])
    return paths
