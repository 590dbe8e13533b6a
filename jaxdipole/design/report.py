"""``jaxdipole optimise``'s report: the summary table, history.csv and the convergence figure."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from jaxdipole._io import write_text_atomic
from jaxdipole._version import __version__
from jaxdipole.design.optimise import History


def write_optimise_outputs(out, summary: dict, hist: History, figures: bool = True) -> list[Path]:
    """optimise.json, history.csv and (``figures``) convergence.png, each written atomically."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary = {"jaxdipole_version": __version__, **summary}
    write_text_atomic(out / "optimise.json", json.dumps(summary, indent=1))
    buf = io.StringIO()
    # a plain header (genfromtxt(names=True) reads a comment line as the names); the
    # version is in optimise.json beside it
    w = csv.writer(buf)
    w.writerow(
        ["step", "objective_minimised", "m_lim", "area_deg2", "l_p_mpc_h"]
        + [f"z_edge_{i}" for i in range(hist.z_edges.shape[1])]
    )
    for i in range(len(hist.step)):
        w.writerow(
            [
                int(hist.step[i]),
                float(hist.objective[i]),
                float(hist.m_lim[i]),
                float(hist.area_deg2[i]),
                float(hist.l_p_mpc_h[i]),
                *(float(z) for z in hist.z_edges[i]),
            ]
        )
    write_text_atomic(out / "history.csv", buf.getvalue())
    paths = [out / "optimise.json", out / "history.csv"]
    if figures:
        sign = -1.0 if summary["config"]["objective"] == "snr" else 1.0
        paths.append(_figure(out, summary, hist, sign))
    return paths


def _figure(out, summary, hist, sign):
    import matplotlib.pyplot as plt

    label = {"snr": "combined S/N", "sigma_gamma": "sigma(gamma)", "sigma_f": "sigma(f)/f"}[
        summary["config"]["objective"]
    ]
    edges = summary["config"]["free_edges"]
    fig, ax = plt.subplots(1, 4 if edges else 3, figsize=(17 if edges else 13, 3.8))
    ax[0].plot(hist.step, sign * hist.objective)
    ax[0].axhline(summary["grid"]["best"]["objective"], ls=":", c="k", label="grid-scan best")
    ax[0].set(xlabel="optax step", ylabel=label, title="objective")
    ax[0].legend()
    ax[1].plot(hist.step, hist.m_lim, label="m_lim")
    ax[1].axhline(summary["grid"]["best"]["m_lim"], ls=":", c="k", label="grid-scan best")
    ax[1].axhline(summary["bounds"]["m_lim"][0], ls="--", c="r", lw=0.8, label="area bound")
    ax[1].set(xlabel="optax step", ylabel="r-band limit", title="design")
    ax[1].legend(loc="upper center")
    if summary["config"]["free_lp"]:
        tw = ax[1].twinx()
        tw.plot(hist.step, hist.l_p_mpc_h, c="g", label="l_p")
        tw.set_ylabel("l_p [Mpc/h]", color="g")
    g = np.asarray(summary["grid"]["objective"], dtype=float)
    m = np.asarray(summary["grid"]["m_lim"])
    if g.ndim > 1:  # best over the other design axes at each limit
        g = g.reshape(len(m), -1)
        g = np.nanmax(g, axis=1) if sign < 0 else np.nanmin(g, axis=1)
    ax[2].plot(m, g, "o-", ms=3, label="grid scan (vmap)")
    ax[2].plot(hist.m_lim, sign * hist.objective, "r.", ms=3, label="optimiser path")
    ax[2].set(
        xlabel="r-band limit (area follows the cost)", ylabel=label, title="objective vs limit"
    )
    ax[2].legend()
    if edges:
        for k in range(1, hist.z_edges.shape[1] - 1):
            ax[3].plot(hist.step, hist.z_edges[:, k], c="C0")
        for z in summary["grid"]["best"]["z_edges"][1:-1]:
            ax[3].axhline(z, ls=":", c="k")
        ax[3].set(
            xlabel="optax step", ylabel="inner bin edges z", title="bin edges (dotted: grid best)"
        )
    fig.tight_layout()
    path = out / "convergence.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _response_lines(summary) -> list[str]:
    """The response amplitudes' prior at the preset and at the optimum, where the
    objective frees them."""
    f, o = summary["fiducial"], summary["optimum"]
    if f.get("response_prior_frac") is None:
        return []

    def widths(row):
        return ", ".join("-" if w is None else f"{w:.4f}" for w in row["response_prior_frac"])

    return [
        "the kappa response's amplitude A_i per bin is marginalised with the prior its "
        f"design's area gives (survey.response_prior_frac): {widths(f)} at the preset, "
        f"{widths(o)} at the optimum"
    ]


def format_summary(summary) -> str:
    cfg = summary["config"]
    name = {
        "snr": "S/N (combined)",
        "sigma_gamma": "sigma(gamma)",
        "sigma_f": f"sigma(f)/f in bin {cfg['f_bin']}",
    }[cfg["objective"]]
    if cfg["objective"] != "snr":
        name += f" ({cfg['probe']}, b prior {cfg['b_prior_frac']:g})"
    f, o, g = summary["fiducial"], summary["optimum"], summary["grid"]
    opts = summary["forecast_options"]
    lines = [
        f"objective: {name}, noise {opts['noise']}, P(k) {opts['power']}; N_spectra fixed at {summary['cost']['n_spectra']:.4g}",
        f"{'':10} {'r_lim':>6} {'area':>8} {'l_p':>5} {'value':>8}",
        f"{'preset':10} {f['m_lim']:6.2f} {f['area_deg2']:8.0f} {f['l_p_mpc_h']:5.2f} {f['objective']:8.4g}",
        f"{'optimum':10} {o['m_lim']:6.2f} {o['area_deg2']:8.0f} {o['l_p_mpc_h']:5.2f} {o['objective']:8.4g}",
        f"{'grid best':10} {g['best']['m_lim']:6.2f} {'':8} {g['best']['l_p_mpc_h']:5.2f} {g['best']['objective']:8.4g}",
        f"gain {summary['gain']:.3f}x; optimiser within one grid spacing ({g['m_spacing']:.3f} mag) of the grid best: "
        f"{'yes' if g['optimum_within_spacing'] else 'NO'}",
        *_response_lines(summary),
    ]
    if cfg["free_edges"]:
        lines.append(
            "bin edges: preset "
            + ", ".join(f"{z:.3f}" for z in f["z_edges"])
            + "; optimum "
            + ", ".join(f"{z:.3f}" for z in o["z_edges"])
            + "; grid best "
            + ", ".join(f"{z:.3f}" for z in g["best"]["z_edges"])
        )
    if summary["at_bound"]["m_lo"]:
        lines.append(
            f"the optimum is at the area bound (area_max_deg2 = {cfg['area_max_deg2']:g}): spreading the spectra wider wins"
        )
    if summary["at_bound"]["m_hi"]:
        lines.append(f"the optimum is at the faint bound m_max = {cfg['m_max']:g}")
    return "\n".join(lines)
