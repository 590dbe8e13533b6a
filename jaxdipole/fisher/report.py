"""`jaxdipole fisher`'s report: the table, the files and the ellipse figure of :func:`run_fisher`'s result."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from jaxdipole._io import write_atomic, write_text_atomic
from jaxdipole._version import __version__
from jaxdipole.constants import GAMMA_FIDUCIAL
from jaxdipole.fisher.matrix import PROBES

LABELS = {"dipole": "dipole (+ b prior)", "clustering": "clustering", "both": "dipole + clustering"}


def format_fisher_table(res, survey) -> str:
    sets = res["sets"]
    head = f"{'z bin':>11} {'f':>6} " + " ".join(f"{LABELS[p]:>22}" for p in PROBES)
    lines = [
        f"Fisher forecast, kappa noise model '{res['noise']}', P(k) {res['forecast_options']['power']}: marginalised sigma(f)/f per bin "
        f"(b free in every bin; dipole alone with a {res['b_prior_frac']:.0%} prior on b)",
        head,
        "-" * len(head),
    ]
    for i in range(survey.n_bins):
        fid = sets["f_both"]["fiducial"][i]
        cells = " ".join(f"{sets[f'f_{p}']['marginal'][i] / fid:22.4f}" for p in PROBES)
        lines.append(f"{survey.z_edges[i]:5.2f}-{survey.z_edges[i + 1]:<5.2f} {fid:6.3f} {cells}")
    g = " ".join(f"{sets[f'gamma_{p}']['marginal'][0]:22.4f}" for p in PROBES)
    lines.append(f"{'sigma(gamma)':>11} {GAMMA_FIDUCIAL:6.2f} {g}")
    rc = res["response_calibration"]
    if rc["included"]:
        widths = ", ".join(f"{x:.4f}" for x in rc["response_error_frac"])
        rp = rc["response_prior"]
        made = (
            f"the calibration's error over {rp['response_area_deg2']:g} deg^2 scaled to "
            f"{rp['area_deg2']:g} deg^2"
            if rp["response_area_deg2"] is not None
            else "the calibration's error as given"
        )
        if rp["response_floor_frac"] is not None:
            made += ", the verified floor in quadrature"
        lines.append(
            "the dipole's errors include the kappa response's calibration: an amplitude A_i per "
            f"bin, marginalised with a prior of fractional width {widths} ({made})"
        )
    else:
        lines.append(f"kappa response calibration not included: {rc['why_not']}")
    return "\n".join(lines)


def write_fisher_outputs(outdir, res) -> list[Path]:
    """fisher.json; fisher.npz (names, fiducial, matrices); per set a GetDist-style
    .paramnames and a whitespace text matrix with the names as a header comment."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "fisher.json", out / "fisher.npz"]
    write_text_atomic(paths[0], json.dumps({"jaxdipole_version": __version__, **res}, indent=1))
    arrays = {}
    for key, s in res["sets"].items():
        arrays[f"{key}_fisher"] = np.asarray(s["fisher"])
        arrays[f"{key}_fisher_per_bin"] = np.asarray(s["fisher_per_bin"])
        arrays[f"{key}_names"] = np.asarray(s["names"])
        arrays[f"{key}_fiducial"] = np.asarray(s["fiducial"])
        pn = out / f"fisher_{key}.paramnames"
        write_text_atomic(pn, "".join(f"{n}\t{_latex(n)}\n" for n in s["names"]))
        mat = out / f"fisher_{key}.txt"
        buf = io.StringIO()
        np.savetxt(buf, np.asarray(s["fisher"]), header=" ".join(s["names"]))
        write_text_atomic(mat, buf.getvalue())
        paths += [pn, mat]
    write_atomic(paths[1], arrays)
    return paths


def _latex(name: str) -> str:
    if name == "gamma":
        return r"\gamma"
    if name[:2] in ("f_", "b_", "A_"):
        return f"{name[0]}_{{{name[2:]}}}"
    return name


def plot_ellipses(res, path) -> None:
    """1- and 2-sigma ellipses in (f_0, b_0) and (gamma, b_0) for the three probes."""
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
                xy = centre[:, None] + v @ (
                    k * np.sqrt(w)[:, None] * np.array([np.cos(t), np.sin(t)])
                )
                ax.plot(xy[0], xy[1], color=c, ls=ls, label=LABELS[probe] if ls == "-" else None)
        ax.set_xlabel(f"${_latex(pair[0])}$")
        ax.set_ylabel(f"${_latex(pair[1])}$")
        ax.set_title(f"lowest bin, noise '{res['noise']}': 68% and 95%", fontsize=9)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
