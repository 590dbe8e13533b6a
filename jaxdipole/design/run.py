"""``jaxdipole optimise``: the optimiser and its grid-scan check on a prepared survey."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from jaxdipole.design.optimise import (
    OptimiseConfig,
    grid_scan,
    make_problem,
    numbers_for_design,
    objective_at_design,
    optimise,
    response_prior_at_design,
)
from jaxdipole.design.report import write_optimise_outputs
from jaxdipole.dipole.prepare import Prepared
from jaxdipole.fisher.matrix import clustering_integrals


def _design_row(prob, m_lim, l_p, z_edges=None):
    z = None if z_edges is None else np.asarray(z_edges, dtype=float)
    nums = numbers_for_design(m_lim, l_p, prob, z)
    val = float(objective_at_design(m_lim, l_p, prob, z))
    return {
        "m_lim": float(m_lim),
        "area_deg2": float(nums.area_deg2),
        "l_p_mpc_h": float(l_p),
        "z_edges": [float(x) for x in (prob.survey.z_edges if z is None else z)],
        "objective": -val if prob.config.objective == "snr" else val,
        "nbar_h3_mpc3": [float(x) for x in nums.nbar_h3_mpc3],
        "b": [float(x) for x in nums.b],
        "sigma_kappa": [float(x) for x in nums.sigma_kappa],
        # the response amplitudes' prior at this design's area (None: not in the objective)
        "response_prior_frac": _response_prior_row(prob, nums),
    }


def _response_prior_row(prob, nums):
    if prob.config.objective == "snr":
        return None
    bins, widths = response_prior_at_design(prob, nums)
    if not bins:
        return None
    out = [None] * prob.survey.n_bins
    for i, w in zip(bins, np.asarray(widths)):
        out[i] = float(w)
    return out


def run_optimise(
    prep: Prepared,
    config: OptimiseConfig,
    out: str | Path,
    n_grid: int = 25,
    figures: bool = True,
    on_step: Callable | None = None,
) -> dict:
    """Optimise the design with optax, check it against a vmap grid scan over the magnitude
    limit, and write the outputs into ``out`` (design/optimise.py has the cost model).

    Parameters
    ----------
    prep : Prepared
        The preset survey, prepared (its design is the starting point).
    config : OptimiseConfig
        The objective, the free design variables and their bounds.
    out : str or pathlib.Path
        The output folder (optimise.json, the trajectory, figures).
    n_grid : int
        Points of the grid scan.
    figures : bool
        Write the figures.
    on_step : callable or None
        Called at each optimiser step (progress).

    Returns
    -------
    dict
        The summary written to optimise.json: the config and forecast options, the cost
        model and bounds, the ``fiducial`` (preset) and ``optimum`` designs with their
        objective values and the ``gain``, the ``grid`` scan's best and whether the
        optimum lies within its spacing, the response prior (sigma objectives); the
        written paths under "paths".
    """
    survey = prep.survey
    ci = None
    if config.objective != "snr" and config.probe == "both":
        ci, _ = clustering_integrals(
            prep.cosmo, survey.z_edges, survey.separations_mpc_h, prep.tables
        )
    prob = make_problem(prep, config, ci)
    theta, hist = optimise(prob, on_step=on_step)
    m_grid = np.linspace(prob.m_lo, prob.m_hi, n_grid)
    lp_grid = np.linspace(*config.lp_bounds_mpc_h, max(3, n_grid // 2)) if config.free_lp else None
    z0 = np.asarray(survey.z_edges)
    edge_grid = (
        np.linspace(z0[0] + config.min_width, z0[-1] - config.min_width, 6)
        if config.free_edges
        else None
    )
    scan = grid_scan(prob, m_grid, lp_grid, edge_grid)
    idx = np.unravel_index(int(np.nanargmin(scan)), scan.shape)
    axis = iter(idx)
    grid_best = {
        "m_lim": float(m_grid[next(axis)]),
        "l_p_mpc_h": float(lp_grid[next(axis)]) if lp_grid is not None else float(survey.l_p_mpc_h),
    }
    if edge_grid is not None:
        grid_best["z_edges"] = (
            [float(z0[0])]
            + [float(edge_grid[next(axis)]) for _ in range(survey.n_bins - 1)]
            + [float(z0[-1])]
        )
    last = hist.last()
    m_opt, lp_opt, z_opt = last.m_lim, last.l_p_mpc_h, np.asarray(last.z_edges)
    dm = float(m_grid[1] - m_grid[0])
    within = abs(m_opt - grid_best["m_lim"]) <= dm
    if lp_grid is not None:
        within = within and abs(lp_opt - grid_best["l_p_mpc_h"]) <= float(lp_grid[1] - lp_grid[0])
    if edge_grid is not None:
        within = within and bool(
            np.all(
                np.abs(z_opt - np.asarray(grid_best["z_edges"]))
                <= edge_grid[1] - edge_grid[0] + 1e-12
            )
        )
    fid = _design_row(prob, config.m_fiducial, survey.l_p_mpc_h, z0 if config.free_edges else None)
    best = _design_row(prob, m_opt, lp_opt, z_opt if config.free_edges else None)
    sign = -1.0 if config.objective == "snr" else 1.0
    grid_val = sign * float(np.nanmin(scan))
    summary = {
        "config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(config).items()},
        "survey": survey.name,
        "kappa_estimator": survey.kappa_estimator,
        "kappa_noise_follows": "the known-model bound's g(m_lim), the learned estimator taken "
        "as the same multiple of the bound at every limit"
        if survey.kappa_estimator == "learned"
        else None,
        "forecast_options": prep.options.as_dict(),
        # epsilon_z with doppler_response 'velocity': held at the survey's at every design
        "redshift_response": None
        if survey.redshift_response is None
        else list(survey.redshift_response),
        "response_prior": survey.response_prior_record()
        if config.objective != "snr" and config.response_calibration
        else None,
        "cost": {
            "n_spectra": prob.n_spec,
            "note": "area x counts per deg^2 (r < m_lim, survey z range) held at the preset's",
        },
        "bounds": {
            "m_lim": [prob.m_lo, prob.m_hi],
            "m_lo_reason": f"area reaches area_max_deg2 = {config.area_max_deg2}",
        },
        "fiducial": fid,
        "optimum": best,
        "gain": (best["objective"] / fid["objective"])
        if config.objective == "snr"
        else (fid["objective"] / best["objective"]),
        "grid": {
            "m_lim": [float(x) for x in m_grid],
            "l_p_mpc_h": None if lp_grid is None else [float(x) for x in lp_grid],
            "inner_edges": None if edge_grid is None else [float(x) for x in edge_grid],
            "objective": np.where(np.isnan(scan), None, sign * scan).tolist(),
            "best": {**grid_best, "objective": grid_val},
            "m_spacing": dm,
            "optimum_within_spacing": bool(within),
        },
        "at_bound": {"m_lo": bool(m_opt - prob.m_lo < dm), "m_hi": bool(prob.m_hi - m_opt < dm)},
    }
    paths = write_optimise_outputs(out, summary, hist, figures)
    summary["paths"] = [str(p) for p in paths]
    return summary
