"""The footprint covariance against light-cone mocks, term by term.

For each light-cone mock of the footprint (lightcone.py, as
lightcone_signal.py draws them: clustered number counts, kappa_hat = kappa_v +
noise at the galaxies with the preset's sigma_kappa), per redshift bin:

- the estimator's kappa-noise covariance given the mock's positions, exact
  (jaxdipole/sky/noise.py). Its mean over the mocks is the noise part of the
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

Each mock's numbers are written to out/mock_NNN.npz as it finishes (mock_runs.per_seed),
so a killed run resumes and a longer one reuses them. About 60 s per DES x DECaLS mock on
2 cores. examples/lightcone_covariance_check.py drives it; docs/physics.md section 13
quotes its output.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxdipole._io import holds_run_folder
from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.dipole.pipeline import forecast
from jaxdipole.errors import ConfigError
from jaxdipole.power import linear_power_z0, load_power_emulator, make_power_table
from jaxdipole.sky.geometry import distance_table, positions_mpc_h
from jaxdipole.sky.grid import grid_pair_sums
from jaxdipole.sky.noise import noise_covariance
from jaxdipole.sky.window import footprint_mask_area_deg2
from jaxdipole.survey import load_preset
from jaxdipole.validation.lightcone import (
    LightconeConfig,
    check_lightcone_footprint,
    lightcone_mock,
)
from jaxdipole.validation.mock_runs import check_count, check_length_mpc_h, per_seed

D_MPC_H = np.arange(20.0, 161.0, 20.0)
WIDTH, Z_EDGES = 20.0, (0.1, 0.2, 0.3)


@dataclasses.dataclass(frozen=True)
class LightconeCovarianceConfig:
    """The mocks and the models of :func:`lightcone_covariance_check`.

    Parameters
    ----------
    footprint : str
        A name of sky.footprint.FOOTPRINTS.
    cell_mpc_h : float
        The estimator's grid cell [Mpc/h].
    smoothing_mpc_h : float
        Delta's Gaussian smoothing R [Mpc/h].
    mock_cell_mpc_h : float
        The light cone's grid cell [Mpc/h].
    k_min_h_mpc : float
        The forecast without the modes below this k [h/Mpc] (the mocks' cube lacks those
        below 2 pi / its side); 0: all.
    unclustered : bool
        Also kappa_v at as many randoms as galaxies (an unclustered kappa sample on the
        same fields).
    """

    footprint: str = "des-decals"
    cell_mpc_h: float = 8.0
    smoothing_mpc_h: float = 12.0
    mock_cell_mpc_h: float = 8.0
    k_min_h_mpc: float = 0.0
    unclustered: bool = False

    def __post_init__(self):
        check_lightcone_footprint(self.footprint)
        for name in ("cell_mpc_h", "smoothing_mpc_h", "mock_cell_mpc_h"):
            object.__setattr__(self, name, check_length_mpc_h(name, getattr(self, name)))
        k_min = check_length_mpc_h("k_min_h_mpc", self.k_min_h_mpc, allow_zero=True)
        object.__setattr__(self, "k_min_h_mpc", k_min)
        if not isinstance(self.unclustered, bool):
            raise ConfigError(
                f"unclustered = {self.unclustered!r}: must be true or false",
                fields=("unclustered",),
            )

    def settings(self) -> dict:
        """What each mock's numbers depend on, as stored with them.

        Returns
        -------
        dict
            footprint, cell, smoothing, mock_cell (and unclustered when set); the
            forecast's k_min does not enter the mocks.
        """
        out = dict(
            footprint=self.footprint,
            cell=self.cell_mpc_h,
            smoothing=self.smoothing_mpc_h,
            mock_cell=self.mock_cell_mpc_h,
        )
        if self.unclustered:
            out["unclustered"] = True
        return out


def mock_inputs(seed: int, footprint: str, mock_cell: float, smoothing: float):
    """(survey, cosmo, config, power_z0) of one light-cone mock as these checks draw it:
    the preset at PLANCK18_PAPER over Z_EDGES, ``power_z0`` its linear P(k, z = 0)
    (lightcone_cosmic_variance.py draws the same fields)."""
    survey, cosmo = load_preset("desi-bgs-lsst-y1"), PLANCK18_PAPER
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
    return load_preset("desi-bgs-lsst-y1", cosmo).replace(
        separations_mpc_h=tuple(D_MPC_H), area_deg2=footprint_mask_area_deg2(footprint)
    )


def mock_measurement(
    seed: int, footprint: str, cell: float, smoothing: float, mock_cell: float, unclustered=False
) -> dict:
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
            t = forecast(survey, cosmo, power_table=table, **opts).result.terms
            for key in keys:
                out[name][key] = np.asarray(getattr(t, key))[:2]
        # the signal, as the mocks' (their mean agrees with it within errors): W J P
        out[name]["signal"] = np.asarray(forecast(survey, cosmo, power_table=table).result.xi)[:2]
    return out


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
    inverse scaled by Hartlap et al. 2007's (N - p - 2) / (N - 1); NaN for N <= p + 2
    mocks, p the separations)."""
    n, p = runs["xi"].shape[0], runs["xi"].shape[-1]
    alpha = runs["alpha"].mean(0)
    mean = terms["footprint"]["signal"]
    out = {}
    for name, t in terms.items():
        cov = t["xi1"] + t["xi2"] + (1 + alpha[:, None, None]) * (t["xi3"] + t["xi4"])
        out[name] = [float(np.sqrt(m @ np.linalg.solve(c, m))) for m, c in zip(mean, cov)]
    hartlap = (n - p - 2) / (n - 1)
    # below p + 3 mocks the sample covariance is singular or its inverse unbiasable: NaN
    out["mocks"] = [
        float(np.sqrt(hartlap * m @ np.linalg.solve(np.cov(x.T), m))) if n > p + 2 else np.nan
        for m, x in zip(mean, runs["xi"].transpose(1, 0, 2))
    ]
    return out


def run_mocks(n_mocks: int, config: LightconeCovarianceConfig, out=None, progress=None) -> dict:
    """Every mock's :func:`mock_measurement` stacked [n_mocks, ...]; with ``out`` each is
    read from or written to out/mock_NNN.npz (mock_runs.per_seed)."""
    c = config
    runs = per_seed(
        check_count("n_mocks", n_mocks),
        lambda seed: mock_measurement(
            seed, c.footprint, c.cell_mpc_h, c.smoothing_mpc_h, c.mock_cell_mpc_h, c.unclustered
        ),
        c.settings(),
        out,
        "mock",
        lambda seed, _: f"  mock {seed} done",
        progress,
    )
    return {key: np.array([r[key] for r in runs]) for key in runs[0]}


@holds_run_folder("light-cone covariance check")
def lightcone_covariance_check(
    n_mocks: int = 8, config: LightconeCovarianceConfig | None = None, out=None, progress=None
) -> dict:
    """The mocks' variance against the forecast's covariance, term by term.

    Parameters
    ----------
    n_mocks : int
        Mocks, seeds 0 .. n_mocks - 1 (at least 2: a variance).
    config : LightconeCovarianceConfig, optional
        Default: LightconeCovarianceConfig().
    out : str or Path
        Folder for each mock's numbers; held for this process while it runs.
    progress : callable, optional
        Called with one line per mock drawn.

    Returns
    -------
    dict
        'runs' (:func:`run_mocks`), 'terms' (:func:`forecast_terms`), 'ratios'
        (:func:`compare`), 'snr' (:func:`snr_with`) and 'text' (the report).
    """
    check_count("n_mocks", n_mocks, 2, "the check compares variances")
    config = LightconeCovarianceConfig() if config is None else config
    runs = run_mocks(n_mocks, config, out, progress)
    terms = forecast_terms(
        config.footprint, config.smoothing_mpc_h, config.mock_cell_mpc_h, config.k_min_h_mpc
    )
    ratios = compare(runs, terms)
    snr = snr_with(runs, terms)
    text = covariance_check_text(n_mocks, config.footprint, runs, ratios, snr)
    return {"runs": runs, "terms": terms, "ratios": ratios, "snr": snr, "text": text}


def covariance_check_text(n_mocks: int, footprint: str, runs: dict, ratios: dict, snr: dict):
    """The report: per bin and model the noise share, the ratios mocks / forecast with
    their errors, then the S/N per bin with each covariance."""
    lines = [f"{n_mocks} mocks of {footprint}: variance, mocks / forecast (+- error)"]
    for i in range(2):
        lines.append(f"z {Z_EDGES[i]}-{Z_EDGES[i + 1]} (alpha {runs['alpha'].mean(0)[i]:.3f})")
        for name in ("footprint", "aligned-pair", "slab"):
            r = ratios[name]
            lines.append(f"  {name}: noise share of the forecast " + _row(r["noise_share"][i]))
            for key in ("noise", "kappa_v", "kappa_v_unclustered", "sum", "xi"):
                if key in r:
                    val, err = r[key]
                    lines.append(f"    {key:>8}: " + _row(val[i], err[i]))
    lines.append(f"d (Mpc/h): {' '.join(f'{d:.0f}' for d in D_MPC_H)}")
    lines.append("S/N of the forecast's xi over these separations, per bin, with the covariance of")
    for name, vals in snr.items():
        lines.append(f"  {name:>12}: " + " ".join(f"{v:.3f}" for v in vals))
    return "\n".join(lines)


def _row(val, err=None):
    if err is None:
        return " ".join(f"{v:.3f}" for v in val)
    return " ".join(f"{v:.3f}+-{e:.3f}" for v, e in zip(val, err))
