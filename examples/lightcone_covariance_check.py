"""The footprint covariance against light-cone mocks, term by term.

For each light-cone mock of the footprint (validation/lightcone.py, as
examples/lightcone_check.py draws them: clustered number counts, kappa_hat = kappa_v +
noise at the galaxies with the preset's sigma_kappa), per redshift bin:

- the estimator's kappa-noise covariance given the mock's positions, exact
  (jaxdipole/measure/noise.py). Its mean over the mocks is the noise part of the
  covariance: Xi_2 (kappa noise x Delta's clustering) + (1 + alpha) Xi_3 (kappa noise x
  shot noise, alpha the randoms' share);
- the estimator on kappa_v alone (kappa_hat less its noise, info["kappa_v"]). Its variance
  over the mocks is the rest: Xi_1 (cosmic variance) + (1 + alpha) Xi_4 (the counts' and
  randoms' shot noise x kappa_v's correlation). kappa_hat is kappa_v plus noise drawn
  independently of everything else, so the two add exactly: the measured xi's variance is
  their sum (also printed, from xi itself, with its larger scatter). Last, the S/N of the
forecast's signal per bin with each model's full covariance and with the mocks' own.

Each is over the forecast's term with ``--footprint`` (its defaults: Xi_2's window from
the kept shells, none on Xi_1 beyond the footprint's volume), with ``--footprint-window
aligned-pair --footprint-xi1-window aligned-pair`` (the pair-count factor on every term)
and with the slab window at the footprint's area (the preset's per-bin nbar, b, f and sigma_kappa; the mocks' nbar falls as
1/r^2 within each bin, the forecast's is constant). The forecast takes the mocks' spectra:
Delta is smoothed by W = exp(-k^2 R^2 / 2), kappa_v is not, and both ends of a pair are
jittered within their mock cells c (their difference has variance c^2 / 6 per axis: a factor
J = exp(-k^2 c^2 / 12) on each two-point function). Xi_2 holds P_DeltaDelta = W^2 J P; Xi_1
holds P_DD P_kk + P_Dk^2 = (W J P)^2, so the forecast's one P is W J P for it, and Xi_4's
P_kk = J P is then W J P too (kappa_v's power sits at k < 0.05 h/Mpc, where W > 0.98).
Errors: of the mean over the mocks for the noise part; of a variance, sqrt(2 / (N - 1)),
for the others. The estimator's grid is ``--cell`` Mpc/h (NGP).

Each mock's numbers are written to OUT/mock_NNN.npz as it finishes (atomically), so a
killed run resumes and a longer one reuses them. About 60 s per DES x DECaLS mock on
2 cores.

    python examples/lightcone_covariance_check.py [--mocks 8] [--footprint des-decals]

docs/physics.md section 13 quotes its output.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import jaxdipole as jd
from jaxdipole._io import write_atomic
from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.measure.geometry import distance_table, positions_mpc_h
from jaxdipole.measure.grid import grid_pair_sums
from jaxdipole.measure.noise import noise_covariance
from jaxdipole.power import linear_power_z0, load_power_emulator, make_power_table
from jaxdipole.validation.lightcone import LightconeConfig, lightcone_mock

D_MPC_H = np.arange(20.0, 161.0, 20.0)
WIDTH, Z_EDGES = 20.0, (0.1, 0.2, 0.3)


def mock_inputs(seed: int, footprint: str, mock_cell: float, smoothing: float):
    """(survey, cosmo, config, power_z0) of one light-cone mock as these checks draw it:
    the preset at PLANCK18_PAPER over Z_EDGES, ``power_z0`` its linear P(k, z = 0)
    (examples/lightcone_cosmic_variance.py draws the same fields)."""
    survey, cosmo = jd.load_preset("desi-bgs-lsst-y1"), PLANCK18_PAPER
    emu = load_power_emulator()
    cfg = LightconeConfig(
        footprint=footprint,
        z_min=Z_EDGES[0],
        z_max=Z_EDGES[-1],
        cell_mpc_h=mock_cell,
        smoothing_mpc_h=smoothing,
        seed=seed,
    )
    return survey, cosmo, cfg, lambda k: np.asarray(linear_power_z0(cosmo, np.asarray(k), emu))


def forecast_survey(footprint: str, cosmo):
    """The preset with these checks' separations and the footprint's area (for the slab
    models at the same area)."""
    from jaxdipole.measure.window import footprint_mask_area_deg2

    return jd.load_preset("desi-bgs-lsst-y1", cosmo).replace(
        separations_mpc_h=tuple(D_MPC_H), area_deg2=footprint_mask_area_deg2(footprint)
    )


def mock_measurement(seed, footprint, cell, smoothing, mock_cell, unclustered=False) -> dict:
    """One mock, per redshift bin [n_bins, n_d]: 'noise_var' (the exact kappa-noise
    variance for its positions), 'xi' (the estimator on kappa_hat), 'xi_v' (on kappa_v),
    and 'alpha' [n_bins]; with ``unclustered``, 'xi_v_unclustered' too: kappa_v at as many
    randoms as galaxies, chosen at random (an unclustered kappa sample on the same
    fields)."""
    survey, cosmo, cfg, power_z0 = mock_inputs(seed, footprint, mock_cell, smoothing)
    numbers, randoms, kappa, info = lightcone_mock(survey, cosmo, cfg, power_z0)
    table = distance_table(cosmo, Z_EDGES[-1] + 0.01)
    out = {key: [] for key in ("noise_var", "xi", "xi_v", "alpha")}
    for i, (lo, hi) in enumerate(zip(Z_EDGES[:-1], Z_EDGES[1:])):
        in_bin = [(c.z >= lo) & (c.z < hi) for c in (numbers, randoms, kappa)]
        d_c, r_c, k_c = (c.take(m) for c, m in zip((numbers, randoms, kappa), in_bin))
        (xd, nd), (xr, nr), (xk, _) = (positions_mpc_h(c, table) for c in (d_c, r_c, k_c))
        a = len(xd) / len(xr)
        ones_r, ones_k = np.ones(len(xr)), np.ones(len(xk))
        norm = a * grid_pair_sums(xr, nr, ones_r, xk, ones_k, D_MPC_H, WIDTH, 2, cell)
        x_dr, n_dr = np.concatenate([xd, xr]), np.concatenate([nd, nr])
        w_dr = np.concatenate([np.ones(len(xd)), -a * ones_r])
        for key, kap in (("xi", k_c.kappa_hat), ("xi_v", info["kappa_v"][in_bin[2]])):
            s1 = grid_pair_sums(x_dr, n_dr, w_dr, xk, kap, D_MPC_H, WIDTH, 1, cell)
            out[key].append(s1 / norm)
        if unclustered:
            m = len(xk)  # a seeded random choice of the randoms (they come in cell order)
            pick = np.random.default_rng([seed, 7, i]).choice(len(xr), m, replace=False)
            xu, ku = xr[pick], info["kappa_v_randoms"][in_bin[1]][pick]
            n_u = a * grid_pair_sums(xr, nr, ones_r, xu, np.ones(m), D_MPC_H, WIDTH, 2, cell)
            s1 = grid_pair_sums(x_dr, n_dr, w_dr, xu, ku, D_MPC_H, WIDTH, 1, cell)
            out.setdefault("xi_v_unclustered", []).append(s1 / n_u)
        sigma2 = np.full(len(xk), float(survey.sigma_kappa[i]) ** 2)
        cov = noise_covariance(x_dr, n_dr, w_dr, xk, sigma2, norm, D_MPC_H, WIDTH, cell)
        out["noise_var"].append(np.diag(cov))
        out["alpha"].append(a)
    return {key: np.asarray(v) for key, v in out.items()}


def forecast_terms(footprint, smoothing, mock_cell, k_min=0.0) -> dict:
    """{'footprint' | 'aligned-pair' | 'slab': {'xi1'..'xi4': [2, n_d, n_d]}} for the
    mocks' spectra (module docstring: W^2 J P in Xi_2 and Xi_3, W J P in Xi_1 and Xi_4):
    the footprint with its default windows (Xi_2 from the kept shells, none on Xi_1), with
    the aligned-pair factor on every term, and the slab at the footprint's area; ``k_min``
    (h/Mpc): P set to (nearly) zero below it, as the mocks' periodic cube lacks its modes
    below 2 pi / side."""
    cosmo = PLANCK18_PAPER
    emu = load_power_emulator()
    k = np.geomspace(1e-5, 50.0, 4000)
    p = np.asarray(linear_power_z0(cosmo, k, emu)) * np.where(k < k_min, 1e-6, 1.0)
    jitter = np.exp(-(k**2) * mock_cell**2 / 12.0)
    w = np.exp(-0.5 * k**2 * smoothing**2)
    survey = forecast_survey(footprint, cosmo)
    out = {}
    models = (
        ("footprint", dict(footprint=footprint)),
        (
            "aligned-pair",
            dict(
                footprint=footprint,
                footprint_window="aligned-pair",
                footprint_xi1_window="aligned-pair",
            ),
        ),
        ("slab", {}),
    )
    for name, opts in models:
        out[name] = {}
        for keys, pk in ((("xi2", "xi3"), w**2 * jitter * p), (("xi1", "xi4"), w * jitter * p)):
            table = make_power_table(k, np.maximum(pk, 1e-300))
            t = jd.forecast(survey, cosmo, power_table=table, **opts).result.terms
            for key in keys:
                out[name][key] = np.asarray(getattr(t, key))[:2]
        # the signal, as the mocks' (their mean agrees with it within errors): W J P
        out[name]["signal"] = np.asarray(jd.forecast(survey, cosmo, power_table=table).result.xi)[
            :2
        ]
    return out


def run_mocks(n_mocks, footprint, cell, smoothing, mock_cell, out=None, unclustered=False):
    """Every mock's :func:`mock_measurement` stacked [n_mocks, ...]; with ``out`` each
    is read from or written to out/mock_NNN.npz (refused if made with other settings)."""
    setting = dict(footprint=footprint, cell=cell, smoothing=smoothing, mock_cell=mock_cell)
    if unclustered:
        setting["unclustered"] = True
    settings = json.dumps(setting, sort_keys=True)
    keys = ("noise_var", "xi", "xi_v", "alpha") + (("xi_v_unclustered",) if unclustered else ())
    runs = []
    for seed in range(n_mocks):
        path = None if out is None else Path(out) / f"mock_{seed:03d}.npz"
        if path is not None and path.exists():
            with np.load(path) as f:
                if str(f["settings"]) != settings:
                    raise SystemExit(f"{path}: made with other settings; use another --out")
                runs.append({key: f[key] for key in keys})
            continue
        res = mock_measurement(seed, footprint, cell, smoothing, mock_cell, unclustered)
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(path, {**res, "settings": np.asarray(settings)})
        runs.append(res)
        print(f"  mock {seed} done", flush=True)
    return {key: np.array([r[key] for r in runs]) for key in runs[0]}


def compare(runs: dict, terms: dict) -> dict:
    """Per model, ratios mocks / forecast with errors [2, n_d]: 'noise' (Xi_2 + (1 +
    alpha) Xi_3), 'kappa_v' (Xi_1 + (1 + alpha) Xi_4), 'sum' (the two added) and 'xi' (the
    measured xi's variance over the total)."""
    n = len(runs["xi"])
    alpha = runs["alpha"].mean(0)[:, None]
    noise_mean = runs["noise_var"].mean(0)
    noise_err = runs["noise_var"].std(0, ddof=1) / np.sqrt(n)
    var_v = runs["xi_v"].var(0, ddof=1)
    var_xi = runs["xi"].var(0, ddof=1)
    rel = np.sqrt(2.0 / (n - 1))
    out = {}
    for name, full in terms.items():
        t = {key: np.einsum("bii->bi", full[key]) for key in ("xi1", "xi2", "xi3", "xi4")}
        noise = t["xi2"] + (1 + alpha) * t["xi3"]
        signal = t["xi1"] + (1 + alpha) * t["xi4"]
        total = noise + signal
        out[name] = {
            "noise": (noise_mean / noise, noise_err / noise),
            "kappa_v": (var_v / signal, rel * var_v / signal),
            "sum": ((noise_mean + var_v) / total, np.hypot(noise_err, rel * var_v) / total),
            "xi": (var_xi / total, rel * var_xi / total),
            "noise_share": noise / total,
        }
        if "xi_v_unclustered" in runs:
            var_u = runs["xi_v_unclustered"].var(0, ddof=1)
            out[name]["kappa_v_unclustered"] = (var_u / signal, rel * var_u / signal)
    return out


def snr_with(runs: dict, terms: dict) -> dict:
    """S/N per bin of the forecast's signal (noise-free: the mocks' mean scatters, and its
    scatter adds to a quadratic form) with each model's covariance (the four terms, the
    randoms' share in Xi_3 and Xi_4) and with the mocks' own sample covariance ('mocks',
    inverse scaled by Hartlap et al. 2007's (N - p - 2) / (N - 1))."""
    n, p = runs["xi"].shape[0], runs["xi"].shape[-1]
    alpha = runs["alpha"].mean(0)
    mean = terms["footprint"]["signal"]
    out = {}
    for name, t in terms.items():
        cov = t["xi1"] + t["xi2"] + (1 + alpha[:, None, None]) * (t["xi3"] + t["xi4"])
        out[name] = [float(np.sqrt(m @ np.linalg.solve(c, m))) for m, c in zip(mean, cov)]
    hartlap = (n - p - 2) / (n - 1)
    out["mocks"] = [
        float(np.sqrt(hartlap * m @ np.linalg.solve(np.cov(x.T), m)))
        for m, x in zip(mean, runs["xi"].transpose(1, 0, 2))
    ]
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--footprint", default="des-decals")
    p.add_argument("--mocks", type=int, default=8)
    p.add_argument("--cell", type=float, default=8.0, help="the estimator's grid cell")
    p.add_argument("--smoothing", type=float, default=12.0)
    p.add_argument("--mock-cell", type=float, default=8.0)
    p.add_argument(
        "--k-min",
        type=float,
        default=0.0,
        help="the forecast without the modes below this k [h/Mpc] (the mocks' cube lacks "
        "those below 2 pi / its side; default 0: all)",
    )
    p.add_argument("--out", default="lightcone_covariance_out")
    p.add_argument(
        "--unclustered",
        action="store_true",
        help="also measure kappa_v at randoms (an unclustered kappa sample, same fields)",
    )
    args = p.parse_args()
    runs = run_mocks(
        args.mocks,
        args.footprint,
        args.cell,
        args.smoothing,
        args.mock_cell,
        args.out,
        args.unclustered,
    )
    terms = forecast_terms(args.footprint, args.smoothing, args.mock_cell, args.k_min)
    ratios = compare(runs, terms)
    print(f"{args.mocks} mocks of {args.footprint}: variance, mocks / forecast (+- error)")
    for i in range(2):
        print(f"z {Z_EDGES[i]}-{Z_EDGES[i + 1]} (alpha {runs['alpha'].mean(0)[i]:.3f})")
        for name in ("footprint", "aligned-pair", "slab"):
            r = ratios[name]
            print(f"  {name}: noise share of the forecast " + _row(r["noise_share"][i]))
            for key in ("noise", "kappa_v", "kappa_v_unclustered", "sum", "xi"):
                if key in r:
                    val, err = r[key]
                    print(f"    {key:>8}: " + _row(val[i], err[i]))
    print(f"d (Mpc/h): {' '.join(f'{d:.0f}' for d in D_MPC_H)}")
    snr = snr_with(runs, terms)
    print("S/N of the forecast's xi over these separations, per bin, with the covariance of")
    for name, vals in snr.items():
        print(f"  {name:>12}: " + " ".join(f"{v:.3f}" for v in vals))


def _row(val, err=None):
    if err is None:
        return " ".join(f"{v:.3f}" for v in val)
    return " ".join(f"{v:.3f}+-{e:.3f}" for v, e in zip(val, err))


if __name__ == "__main__":
    main()
