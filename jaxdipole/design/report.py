"""``jaxdipole optimise``: run the optimiser and the grid-scan check, write the results."""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import numpy as np

from jaxdipole.design.optimise import OptimiseConfig, grid_scan, make_problem, numbers_for_design, objective_at_design, optimise


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".partial_{path.name}")  # a kill never leaves a half-written result
    tmp.write_text(text)
    os.replace(tmp, path)


def _design_row(prob, m_lim, l_p, z_edges=None):
    z = None if z_edges is None else np.asarray(z_edges, dtype=float)
    nums = numbers_for_design(m_lim, l_p, prob, z)
    val = float(objective_at_design(m_lim, l_p, prob, z))
    return {"m_lim": float(m_lim), "area_deg2": float(nums.area_deg2), "l_p_mpc_h": float(l_p),
            "z_edges": [float(x) for x in (prob.survey.z_edges if z is None else z)],
            "objective": -val if prob.config.objective == "snr" else val,
            "nbar_h3_mpc3": [float(x) for x in nums.nbar_h3_mpc3], "b": [float(x) for x in nums.b],
            "sigma_kappa": [float(x) for x in nums.sigma_kappa]}


def run_optimise(survey, cosmo, config: OptimiseConfig, out, n_grid: int = 25, figures: bool = True, on_step=None) -> dict:
    from jaxdipole.fisher.matrix import clustering_integrals
    from jaxdipole.dipole.pipeline import forecast
    from jaxdipole.dipole.quadrature import make_kgrid

    _, numbers, integ = forecast(survey, cosmo, noise=config.noise)
    ci = None
    if config.objective != "snr" and config.probe == "both":
        ci, _ = clustering_integrals(cosmo, survey.z_edges, survey.separations_mpc_h, make_kgrid())
    prob = make_problem(survey, cosmo, numbers, integ, ci, config)
    theta, hist = optimise(prob, on_step=on_step)
    m_grid = np.linspace(prob.m_lo, prob.m_hi, n_grid)
    lp_grid = np.linspace(*config.lp_bounds_mpc_h, max(3, n_grid // 2)) if config.free_lp else None
    z0 = np.asarray(survey.z_edges)
    edge_grid = np.linspace(z0[0] + config.min_width, z0[-1] - config.min_width, 6) if config.free_edges else None
    scan = grid_scan(prob, m_grid, lp_grid, edge_grid)
    idx = np.unravel_index(int(np.nanargmin(scan)), scan.shape)
    axis = iter(idx)
    grid_best = {"m_lim": float(m_grid[next(axis)]), "l_p_mpc_h": float(lp_grid[next(axis)]) if lp_grid is not None
                 else float(survey.l_p_mpc_h)}
    if edge_grid is not None:
        grid_best["z_edges"] = [float(z0[0])] + [float(edge_grid[next(axis)]) for _ in range(survey.n_bins - 1)] + [float(z0[-1])]
    m_opt, lp_opt, z_opt = float(hist[-1, 2]), float(hist[-1, 4]), hist[-1, 5:]
    dm = float(m_grid[1] - m_grid[0])
    within = abs(m_opt - grid_best["m_lim"]) <= dm
    if lp_grid is not None:
        within = within and abs(lp_opt - grid_best["l_p_mpc_h"]) <= float(lp_grid[1] - lp_grid[0])
    if edge_grid is not None:
        within = within and bool(np.all(np.abs(z_opt - np.asarray(grid_best["z_edges"])) <= edge_grid[1] - edge_grid[0] + 1e-12))
    fid = _design_row(prob, config.m_fiducial, survey.l_p_mpc_h, z0 if config.free_edges else None)
    best = _design_row(prob, m_opt, lp_opt, z_opt if config.free_edges else None)
    sign = -1.0 if config.objective == "snr" else 1.0
    grid_val = sign * float(np.nanmin(scan))
    summary = {
        "config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(config).items()},
        "cost": {"n_spectra": prob.n_spec, "note": "area x counts per deg^2 (r < m_lim, survey z range) held at the preset's"},
        "bounds": {"m_lim": [prob.m_lo, prob.m_hi], "m_lo_reason": f"area reaches area_max_deg2 = {config.area_max_deg2}"},
        "fiducial": fid, "optimum": best,
        "gain": (best["objective"] / fid["objective"]) if config.objective == "snr" else (fid["objective"] / best["objective"]),
        "grid": {"m_lim": [float(x) for x in m_grid], "l_p_mpc_h": None if lp_grid is None else [float(x) for x in lp_grid],
                 "inner_edges": None if edge_grid is None else [float(x) for x in edge_grid],
                 "objective": np.where(np.isnan(scan), None, sign * scan).tolist(), "best": {**grid_best, "objective": grid_val},
                 "m_spacing": dm, "optimum_within_spacing": bool(within)},
        "at_bound": {"m_lo": bool(m_opt - prob.m_lo < dm), "m_hi": bool(prob.m_hi - m_opt < dm)},
    }
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _write_text(out / "optimise.json", json.dumps(summary, indent=1))
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["step", "objective_minimised", "m_lim", "area_deg2", "l_p_mpc_h"]
               + [f"z_edge_{i}" for i in range(hist.shape[1] - 5)])
    w.writerows(hist.tolist())
    _write_text(out / "history.csv", buf.getvalue())
    paths = [out / "optimise.json", out / "history.csv"]
    if figures:
        paths.append(_figure(out, summary, hist, sign))
    summary["paths"] = [str(p) for p in paths]
    return summary


def _figure(out, summary, hist, sign):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    label = {"snr": "combined S/N", "sigma_gamma": "sigma(gamma)", "sigma_f": "sigma(f)/f"}[summary["config"]["objective"]]
    edges = summary["config"]["free_edges"]
    fig, ax = plt.subplots(1, 4 if edges else 3, figsize=(17 if edges else 13, 3.8))
    ax[0].plot(hist[:, 0], sign * hist[:, 1])
    ax[0].axhline(summary["grid"]["best"]["objective"], ls=":", c="k", label="grid-scan best")
    ax[0].set(xlabel="optax step", ylabel=label, title="objective")
    ax[0].legend()
    ax[1].plot(hist[:, 0], hist[:, 2], label="m_lim")
    ax[1].axhline(summary["grid"]["best"]["m_lim"], ls=":", c="k", label="grid-scan best")
    ax[1].axhline(summary["bounds"]["m_lim"][0], ls="--", c="r", lw=0.8, label="area bound")
    ax[1].set(xlabel="optax step", ylabel="r-band limit", title="design")
    ax[1].legend(loc="upper center")
    if summary["config"]["free_lp"]:
        tw = ax[1].twinx()
        tw.plot(hist[:, 0], hist[:, 4], c="g", label="l_p")
        tw.set_ylabel("l_p [Mpc/h]", color="g")
    g = np.asarray(summary["grid"]["objective"], dtype=float)
    m = np.asarray(summary["grid"]["m_lim"])
    if g.ndim > 1:  # best over the other design axes at each limit
        g = g.reshape(len(m), -1)
        g = np.nanmax(g, axis=1) if sign < 0 else np.nanmin(g, axis=1)
    ax[2].plot(m, g, "o-", ms=3, label="grid scan (vmap)")
    ax[2].plot(hist[:, 2], sign * hist[:, 1], "r.", ms=3, label="optimiser path")
    ax[2].set(xlabel="r-band limit (area follows the cost)", ylabel=label, title="objective vs limit")
    ax[2].legend()
    if edges:
        for k in range(6, hist.shape[1] - 1):
            ax[3].plot(hist[:, 0], hist[:, k], c="C0")
        for z in summary["grid"]["best"]["z_edges"][1:-1]:
            ax[3].axhline(z, ls=":", c="k")
        ax[3].set(xlabel="optax step", ylabel="inner bin edges z", title="bin edges (dotted: grid best)")
    fig.tight_layout()
    path = out / "convergence.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def format_summary(summary) -> str:
    cfg = summary["config"]
    name = {"snr": "S/N (combined)", "sigma_gamma": "sigma(gamma)", "sigma_f": f"sigma(f)/f in bin {cfg['f_bin']}"}[cfg["objective"]]
    if cfg["objective"] != "snr":
        name += f" ({cfg['probe']}, b prior {cfg['b_prior_frac']:g})"
    f, o, g = summary["fiducial"], summary["optimum"], summary["grid"]
    lines = [f"objective: {name}, noise {cfg['noise']}; N_spectra fixed at {summary['cost']['n_spectra']:.4g}",
             f"{'':10} {'r_lim':>6} {'area':>8} {'l_p':>5} {'value':>8}",
             f"{'preset':10} {f['m_lim']:6.2f} {f['area_deg2']:8.0f} {f['l_p_mpc_h']:5.2f} {f['objective']:8.4g}",
             f"{'optimum':10} {o['m_lim']:6.2f} {o['area_deg2']:8.0f} {o['l_p_mpc_h']:5.2f} {o['objective']:8.4g}",
             f"{'grid best':10} {g['best']['m_lim']:6.2f} {'':8} {g['best']['l_p_mpc_h']:5.2f} {g['best']['objective']:8.4g}",
             f"gain {summary['gain']:.3f}x; optimiser within one grid spacing ({g['m_spacing']:.3f} mag) of the grid best: "
             f"{'yes' if g['optimum_within_spacing'] else 'NO'}"]
    if cfg["free_edges"]:
        lines.append("bin edges: preset " + ", ".join(f"{z:.3f}" for z in f["z_edges"]) + "; optimum "
                     + ", ".join(f"{z:.3f}" for z in o["z_edges"]) + "; grid best " + ", ".join(f"{z:.3f}" for z in g["best"]["z_edges"]))
    if summary["at_bound"]["m_lo"]:
        lines.append(f"the optimum is at the area bound (area_max_deg2 = {cfg['area_max_deg2']:g}): spreading the spectra wider wins")
    if summary["at_bound"]["m_hi"]:
        lines.append(f"the optimum is at the faint bound m_max = {cfg['m_max']:g}")
    return "\n".join(lines)
