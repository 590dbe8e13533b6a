"""Figures of the simulation check, from the summary that validation/run.py writes."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from jaxdipole.validation.theory import correlation


def _title(row):
    return f"z = {row['z_mid']:.2f}, $\\bar n l_p^3$ = {row['nbar_lp3']:.3f}"


def plot_mean(summary, path):
    """d^2 <xi_hat> with the error of the mean, against the continuum and lattice theory."""
    d = np.asarray(summary["d_mpc_h"])
    cases = summary["cases"]
    fig, axes = plt.subplots(1, len(cases), figsize=(5.5 * len(cases), 4), squeeze=False)
    for ax, row in zip(axes[0], cases):
        n = row["result"]["n_realisations"]
        th = row["theory"]
        ax.plot(d, d**2 * np.asarray(th["xi_cont"]), "k-", label="continuum (forecast)")
        ax.plot(d, d**2 * np.asarray(th["xi_lat"]), "k--", label="lattice theory")
        for name, off in (("galaxy_sum", -1.0), ("cell", 1.0)):
            m = np.asarray(row["sim_mean"][name])
            e = np.sqrt(np.diag(np.asarray(row["sim_cov"][name])) / n)
            chi = row["result"]["mean"][name]
            ax.errorbar(
                d + off,
                d**2 * m,
                d**2 * e,
                fmt=".",
                capsize=2,
                label=f"{name}: $\\chi^2$/dof = {chi['chi2_lattice']:.1f}/{chi['dof']} (p = {chi['p_lattice']:.2f})",
            )
        ax.axhline(0, color="0.5", lw=0.5)
        ax.set_xlabel(r"$d$ [Mpc/$h$]")
        ax.set_ylabel(r"$d^2\,\hat\xi_{\rm dip}(d)$ [(Mpc/$h$)$^2$]")
        ax.set_title(f"{_title(row)}, {n} boxes")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_variance(summary, path):
    """Simulated variance over analytic (lattice) variance against d, per treatment and model."""
    d = np.asarray(summary["d_mpc_h"])
    cases = summary["cases"]
    fig, axes = plt.subplots(1, len(cases), figsize=(5.5 * len(cases), 4), squeeze=False)
    curves = (
        ("galaxy_sum", "galaxy", "kappa-noise part: Poisson galaxies / galaxy model", "C0", "o"),
        ("galaxy_sum", "cell", "Poisson galaxies / cell model", "C3", "o"),
        ("galaxy_mean", "galaxy_mean", "galaxies, cell mean / its model", "C2", "s"),
        ("cell", "cell", "cell-noise boxes / cell model", "C1", "^"),
    )
    for ax, row in zip(axes[0], cases):
        n = row["result"]["n_realisations"]
        nv = row["result"]["noise_variance"]
        for name, model, label, color, marker in curves:
            ax.plot(
                d, nv[name][model]["per_d"], marker=marker, ms=3, lw=0.8, color=color, label=label
            )
        tv = row["result"]["total_variance"]["galaxy_sum"]["continuum_galaxy"]["per_d"]
        ax.plot(d, tv, color="0.4", lw=0.8, ls=":", label="galaxies total / continuum galaxy model")
        ax.axhspan(0.9, 1.1, color="0.9")
        ax.axhline(1.0, color="k", lw=0.5)
        ax.set_yscale("log")
        ax.set_xlabel(r"$d$ [Mpc/$h$]")
        ax.set_ylabel("variance: simulated / analytic (lattice)")
        ax.set_title(f"{_title(row)} (1$\\sigma$ per point {np.sqrt(2 / (n - 1)):.0%})")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_correlation(summary, path):
    """Correlation matrices: simulated (Poisson galaxies), lattice and continuum galaxy model."""
    d = np.asarray(summary["d_mpc_h"])
    cases = summary["cases"]
    ext = [d[0], d[-1], d[-1], d[0]]
    fig, axes = plt.subplots(
        len(cases), 3, figsize=(12, 3.9 * len(cases)), squeeze=False, constrained_layout=True
    )
    for axrow, row in zip(axes, cases):
        mats = (
            (np.asarray(row["sim_cov"]["galaxy_sum"]), "simulated (Poisson galaxies)"),
            (np.asarray(row["theory"]["cov_lat_galaxy"]), "lattice, galaxy model"),
            (np.asarray(row["theory"]["cov_cont_galaxy"]), "continuum, galaxy model"),
        )
        for ax, (m, name) in zip(axrow, mats):
            im = ax.imshow(correlation(m), extent=ext, cmap="RdBu_r", vmin=-1, vmax=1)
            ax.set_title(f"{_title(row)}\n{name}", fontsize=9)
        fig.colorbar(im, ax=axrow, shrink=0.8)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_grid_effect(summary, path):
    """Lattice over continuum: the signal, the covariance diagonal, and the a_N normalisation."""
    d = np.asarray(summary["d_mpc_h"])
    fig, ax = plt.subplots(figsize=(6, 4))
    for i, row in enumerate(summary["cases"]):
        g = row["result"]["grid"]
        c = f"C{i}"
        ax.plot(
            d, g["xi_lattice_over_continuum"], color=c, marker=".", label=f"signal, {_title(row)}"
        )
        ax.plot(
            d,
            g["diag_lattice_over_continuum_galaxy"],
            color=c,
            ls="--",
            label="cov. diagonal (galaxy model)",
        )
    ax.plot(
        d,
        summary["cases"][0]["result"]["grid"]["norm_paper_over_counted"],
        "k:",
        label=r"$a_N$ / counted normalisation",
    )
    ax.axhline(1.0, color="k", lw=0.5)
    ax.set_xlabel(r"$d$ [Mpc/$h$]")
    ax.set_ylabel("lattice / continuum")
    ax.set_title("grid effects (small d) and the finite box (large d)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def write_validation_figures(outdir, summary) -> list[Path]:
    out = Path(outdir)
    paths = []
    for name, fn in (
        ("validation_mean.png", plot_mean),
        ("validation_variance.png", plot_variance),
        ("validation_correlation.png", plot_correlation),
        ("validation_grid.png", plot_grid_effect),
    ):
        fn(summary, out / name)
        paths.append(out / name)
    return paths
