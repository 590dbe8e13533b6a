"""`jaxdipole fisher`: errors on f per bin and on gamma, dipole / clustering / both, files, figure."""

from __future__ import annotations

import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from jaxdipole.fisher.matrix import (
    PROBES,
    FisherSetup,
    add_priors,
    clustering_integrals,
    fiducial_values,
    fisher_per_bin,
    invert_fisher,
    parameter_names,
)
from jaxdipole.dipole.pipeline import forecast
from jaxdipole.dipole.quadrature import make_kgrid

LABELS = {"dipole": "dipole (+ b prior)", "clustering": "clustering", "both": "dipole + clustering"}


def run_fisher(survey, cosmo, noise="galaxy", b_prior_frac=0.1, cross=True, cov_term=False, kappa_shot=False) -> dict:
    """Fisher matrices and errors for the 'f' (f_i, b_i) and 'gamma' (gamma, b_i) sets.

    The b prior (width b_prior_frac * b_i) is applied to the dipole alone, which cannot
    separate f and b without it; clustering and the combination are quoted without it.
    """
    if not (np.isfinite(b_prior_frac) and b_prior_frac > 0):
        raise ValueError(f"option '--b-prior' = {b_prior_frac!r}: must be a fraction > 0")
    kg = make_kgrid()
    _, numbers, integ = forecast(survey, cosmo, noise=noise)
    ci, jl = clustering_integrals(cosmo, survey.z_edges, survey.separations_mpc_h, kg)
    z_edges, z_mid = jnp.asarray(survey.z_edges), np.asarray(survey.z_mid)
    n = survey.n_bins
    out = {"noise": noise, "b_prior_frac": b_prior_frac, "cross": cross, "cov_term": cov_term, "sets": {}}
    for growth in ("f", "gamma"):
        names = parameter_names(n, growth)
        theta = fiducial_values(names, cosmo, numbers, z_mid)
        for probe in PROBES:
            setup = FisherSetup(names=names, probe=probe, noise=noise, kappa_shot=kappa_shot, cross=cross, cov_term=cov_term)
            per_bin = np.asarray(fisher_per_bin(jnp.asarray(theta), setup, cosmo, numbers, z_edges, integ, ci, kg, jl))
            priors = {f"b_{i}": b_prior_frac * float(numbers.b[i]) for i in range(n)} if probe == "dipole" else None
            total = add_priors(per_bin.sum(0), names, priors)
            errs = invert_fisher(total, names)
            out["sets"][f"{growth}_{probe}"] = {
                "names": list(names),
                "fiducial": theta.tolist(),
                "priors": priors or {},
                "fisher": total.tolist(),
                "fisher_per_bin": per_bin.tolist(),
                "marginal": errs.marginal.tolist(),
                "conditional": errs.conditional.tolist(),
                "correlation": errs.correlation.tolist(),
            }
    return out


def format_fisher_table(res, survey) -> str:
    sets = res["sets"]
    head = f"{'z bin':>11} {'f':>6} " + " ".join(f"{LABELS[p]:>22}" for p in PROBES)
    lines = [
        f"Fisher forecast, kappa noise model '{res['noise']}': marginalised sigma(f)/f per bin "
        f"(b free in every bin; dipole alone with a {res['b_prior_frac']:.0%} prior on b)",
        head,
        "-" * len(head),
    ]
    for i in range(survey.n_bins):
        fid = sets["f_both"]["fiducial"][i]
        cells = " ".join(f"{sets[f'f_{p}']['marginal'][i] / fid:22.4f}" for p in PROBES)
        lines.append(f"{survey.z_edges[i]:5.2f}-{survey.z_edges[i + 1]:<5.2f} {fid:6.3f} {cells}")
    g = " ".join(f"{sets[f'gamma_{p}']['marginal'][0]:22.4f}" for p in PROBES)
    lines.append(f"{'sigma(gamma)':>11} {0.55:6.2f} {g}")
    return "\n".join(lines)


def write_fisher_outputs(outdir, res) -> list[Path]:
    """fisher.json; fisher.npz (names, fiducial, matrices); per set a GetDist-style
    .paramnames and a whitespace text matrix with the names as a header comment."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "fisher.json", out / "fisher.npz"]
    paths[0].write_text(json.dumps(res, indent=1))
    arrays = {}
    for key, s in res["sets"].items():
        arrays[f"{key}_fisher"] = np.asarray(s["fisher"])
        arrays[f"{key}_fisher_per_bin"] = np.asarray(s["fisher_per_bin"])
        arrays[f"{key}_names"] = np.asarray(s["names"])
        arrays[f"{key}_fiducial"] = np.asarray(s["fiducial"])
        pn = out / f"fisher_{key}.paramnames"
        pn.write_text("".join(f"{n}\t{_latex(n)}\n" for n in s["names"]))
        mat = out / f"fisher_{key}.txt"
        np.savetxt(mat, np.asarray(s["fisher"]), header=" ".join(s["names"]))
        paths += [pn, mat]
    np.savez(paths[1], **arrays)
    return paths


def _latex(name: str) -> str:
    if name == "gamma":
        return r"\gamma"
    if name[:2] in ("f_", "b_"):
        return f"{name[0]}_{{{name[2:]}}}"
    return name


def plot_ellipses(res, path) -> None:
    """1- and 2-sigma ellipses in (f_0, b_0) and (gamma, b_0) for the three probes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    t = np.linspace(0, 2 * np.pi, 200)
    for ax, growth, pair in ((axes[0], "f", ("f_0", "b_0")), (axes[1], "gamma", ("gamma", "b_0"))):
        for c, probe in zip(("C0", "C1", "C2"), PROBES):
            s = res["sets"][f"{growth}_{probe}"]
            names = s["names"]
            i, j = names.index(pair[0]), names.index(pair[1])
            cov = np.linalg.inv(np.asarray(s["fisher"]))[np.ix_([i, j], [i, j])]
            w, v = np.linalg.eigh(cov)
            centre = np.array([s["fiducial"][i], s["fiducial"][j]])
            for k, ls in ((1.52, "-"), (2.48, "--")):  # sqrt of chi^2_2 quantiles 68%, 95%
                xy = centre[:, None] + v @ (k * np.sqrt(w)[:, None] * np.array([np.cos(t), np.sin(t)]))
                ax.plot(xy[0], xy[1], color=c, ls=ls, label=LABELS[probe] if ls == "-" else None)
        ax.set_xlabel(f"${_latex(pair[0])}$")
        ax.set_ylabel(f"${_latex(pair[1])}$")
        ax.set_title(f"lowest bin, noise '{res['noise']}': 68% and 95%", fontsize=9)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
