"""The simulation check of the kappa estimators' response: boxes whose galaxies carry sizes
and fluxes, magnified by the box's own kappa field, selected by the flux limit and turned
into kappa_hat by an estimator (docs/validation.md, "Magnified galaxies").

Per case (one redshift bin of the survey):
- a *pool* of unlensed galaxies: the built-in mock drawn past the flux limit (r < 19.8)
  within the bin's redshifts, with the BGS colour cuts (lensing leaves colours alone); the
  estimators are calibrated on its r < 19.5 selection, as a survey calibrates on itself;
- per box, the Gaussian (Delta, kappa) fields of ``simulate.gaussian_fields``; N_c ~
  Poisson(lambda) candidate galaxies per cell with lambda = nbar l_p^3 N_pool / N_sel, so
  that nbar l_p^3 of them pass the flux limit on average, each a random pool member; the
  candidates' counts give Delta_obs = Delta + N_c / <N_c> - 1 (unclustered positions);
- each candidate sees its cell's kappa: R x (1 + kappa), flux x (1 + 2 kappa); those with
  r < 19.5 are kept and give kappa_hat, gridded as the sum over the cell divided by the
  mean number kept per cell (``galaxy_noise``'s 'sum' gridding).

The mean dipole of (Delta_obs, kappa_hat) is then eta xi_dip, eta the estimator's response
on the pool, which the injection of sizes/estimators/response.py measures on the same pool. Estimators:
'paper' (cells in m_r, z; exact per galaxy) and 'optimal' (the score of the galaxy model:
kappa_hat = (s + kappa ds/dkappa) / <F>, linear in kappa about each pool galaxy, exact to
O(kappa^2) ~ 1e-6 of the signal, which keeps 10^6 scores per box out of the loop).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole._io import holds_run_folder
from jaxdipole._version import __version__
from jaxdipole.constants import SEED_MAX
from jaxdipole.cosmology import Cosmology
from jaxdipole.errors import ConfigError
from jaxdipole.galaxies.catalogue import Catalogue, bgs_bright
from jaxdipole.ranges import is_integer

MAGNIFIED_ESTIMATORS = ("paper", "optimal")
R_MAX = 19.5
POOL_R_MAX = 19.8  # past the limit by more than a kappa of 0.1 moves a flux
SCORE_STEP = 1e-3  # kappa step of the score's central difference (error ~1e-6 relative)


@dataclasses.dataclass(frozen=True)
class Pool:
    """Unlensed galaxies of one bin and what each estimator needs of them."""

    cat: Catalogue
    z_edges: tuple[float, float]
    n_selected: int
    calibration: object  # the paper estimator's (sizes/estimators/calibrated.py)
    score: np.ndarray  # the likelihood score at kappa = 0
    dscore: np.ndarray  # its derivative along the lensing direction
    information: float  # <F> of the selected pool galaxies (Var(s))


def make_pool(z_lo: float, z_hi: float, cosmo: Cosmology, seed: int) -> Pool:
    from jaxdipole.galaxies import selection as sel
    from jaxdipole.galaxies.mock import bgs_mock_past_limit, load_mock_params
    from jaxdipole.sizes.estimators.calibrated import PAPER
    from jaxdipole.sizes.estimators.optimal import galaxy_scores
    from jaxdipole.sizes.estimators.response import magnify

    deep = bgs_mock_past_limit(seed=seed, r_max=POOL_R_MAX, cosmo=cosmo)
    keep = (deep.z >= z_lo) & (deep.z < z_hi) & bgs_bright(deep, r_max=math.inf)
    cat = deep.take(keep)
    base = cat.take(cat.mag_r < R_MAX)
    if len(base) < 1000:
        raise ConfigError(
            f"magnified validation: {len(base)} mock galaxies in z {z_lo}-{z_hi}; need >= 1000"
        )
    p = sel.model_arrays(load_mock_params())
    z_range = (z_lo, z_hi)
    score = galaxy_scores(p, cosmo, cat, R_MAX, z_range=z_range, n_z=9)
    up, down = (
        galaxy_scores(p, cosmo, magnify(cat, k), R_MAX, z_range=z_range, n_z=9)
        for k in (SCORE_STEP, -SCORE_STEP)
    )
    selected = cat.mag_r < R_MAX
    return Pool(
        cat=cat,
        z_edges=(z_lo, z_hi),
        n_selected=int(selected.sum()),
        calibration=PAPER.calibrate(base, [z_lo, z_hi]),
        score=score,
        dscore=(up - down) / (2 * SCORE_STEP),
        information=float(np.mean(score[selected] ** 2)),
    )


def galaxy_kappa_hat(pool: Pool, idx: np.ndarray, kappa: np.ndarray, estimator: str):
    """(kept, kappa_hat) of pool galaxies ``idx`` seen through convergences ``kappa``."""
    from jaxdipole.sizes.estimators.calibrated import PAPER

    m_obs = pool.cat.mag_r[idx] - 2.5 * np.log10(1.0 + 2.0 * kappa)
    kept = m_obs < R_MAX
    if estimator == "paper":
        lensed = Catalogue(
            z=pool.cat.z[idx],
            mag_g=pool.cat.mag_g[idx] - pool.cat.mag_r[idx] + m_obs,
            mag_r=m_obs,
            mag_z=m_obs,
            r_half_arcsec=pool.cat.r_half_arcsec[idx] * (1.0 + kappa),
        )
        khat = PAPER.kappa_hat(lensed, pool.calibration)
        kept &= np.isfinite(khat)  # the brightest cell edge: no calibration there
        return kept, np.where(kept, khat, 0.0)
    if estimator == "optimal":
        khat = (pool.score[idx] + kappa * pool.dscore[idx]) / pool.information
        return kept, np.where(kept, khat, 0.0)
    raise ConfigError(
        f"magnified validation estimator {estimator!r}: must be one of {', '.join(MAGNIFIED_ESTIMATORS)}"
    )


def measure_magnified(key, rng, box, lp, params, bins, pool: Pool, estimators):
    """xi_hat of (Delta_obs, kappa_hat) for each estimator, and of the noise-free fields
    ('signal'), for one realisation: a dict of [n_d] arrays."""
    from jaxdipole.validation.run import _cross
    from jaxdipole.validation.simulate import gaussian_fields, mean_count

    delta, kappa = gaussian_fields(key, box, lp, params)
    kappa_np = np.asarray(kappa).ravel()
    lam = float(mean_count(box, params)) * len(pool.cat) / pool.n_selected
    n_c = rng.poisson(lam, box.n_cells)
    cell = np.repeat(np.arange(box.n_cells), n_c)
    idx = rng.integers(0, len(pool.cat), cell.size)
    delta_obs = delta + jnp.asarray((n_c / n_c.mean() - 1.0).reshape(box.shape))
    fields = []
    for name in estimators:
        kept, khat = galaxy_kappa_hat(pool, idx, kappa_np[cell], name)
        grid = np.bincount(cell, weights=khat, minlength=box.n_cells)
        fields.append(jnp.asarray((grid / (kept.sum() / box.n_cells)).reshape(box.shape)))
    out = {"signal": _cross(delta, [kappa], bins)[0]}
    out.update(dict(zip(estimators, _cross(delta_obs, fields, bins))))
    return jax.tree_util.tree_map(np.asarray, out)


# ------------------------------------------------------------------ the run


@dataclasses.dataclass(frozen=True)
class MagnifiedConfig:
    """What to simulate: the survey bins, a box of n_side^3 cells of l_p, separations
    d_min..d_max, realisations per bin, the estimators, the seeds of the fields (seed) and
    of the galaxy pool (pool_seed)."""

    preset: str = "desi-bgs-lsst-y1"
    bins: tuple[int, ...] = (0,)
    n_side: int = 64
    l_p_mpc_h: float = 4.0
    d_min_mpc_h: float = 10.0
    d_max_mpc_h: float = 100.0
    d_step_mpc_h: float = 10.0
    n_realisations: int = 200
    chunk: int = 20
    seed: int = 0
    pool_seed: int = 11
    estimators: tuple[str, ...] = MAGNIFIED_ESTIMATORS
    shells: str = "contiguous"

    def __post_init__(self):
        bad = [e for e in self.estimators if e not in MAGNIFIED_ESTIMATORS]
        if bad or not self.estimators:
            raise ConfigError(
                f"magnified validation estimators = {list(self.estimators)!r}: each must be one "
                f"of {', '.join(MAGNIFIED_ESTIMATORS)}"
            )
        self.as_validation()  # the shared checks: bins, seed, box, separations
        if not is_integer(self.pool_seed) or not 0 <= self.pool_seed < SEED_MAX:
            raise ConfigError(
                f"magnified validation pool_seed = {self.pool_seed!r}: must be an integer in "
                f"[0, {SEED_MAX}) (the pool's mock draw)"
            )
        object.__setattr__(self, "pool_seed", int(self.pool_seed))  # JSON: an int

    def as_validation(self):
        from jaxdipole.validation.run import ValidationConfig

        return ValidationConfig(
            preset=self.preset,
            bins=self.bins,
            n_side=self.n_side,
            l_p_mpc_h=self.l_p_mpc_h,
            d_min_mpc_h=self.d_min_mpc_h,
            d_max_mpc_h=self.d_max_mpc_h,
            d_step_mpc_h=self.d_step_mpc_h,
            n_realisations=self.n_realisations,
            chunk=self.chunk,
            seed=self.seed,
            shells=self.shells,
        )

    def as_dict(self) -> dict:
        return {
            k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()
        }


def _measurements(config):
    return ("signal",) + tuple(config.estimators)


@holds_run_folder("validate run")
def run_magnified(config: MagnifiedConfig, out, cosmo=None, progress_factory=None) -> dict:
    """Run (or resume) every case into folder ``out`` (one file per chunk of realisations,
    realisation i depending only on (seed, case, i)), then fit the mean dipole of each
    estimator as A xi_lattice and compare A with the estimator's response on the pool.
    Writes out/magnified.json and returns its contents."""
    import json
    from pathlib import Path

    from jaxdipole._io import write_atomic, write_manifest, write_text_atomic
    from jaxdipole.cosmology import PLANCK18_PAPER
    from jaxdipole.dipole.prepare import prepare
    from jaxdipole.sizes.estimators.calibrated import PAPER
    from jaxdipole.sizes.estimators.response import injection_response
    from jaxdipole.validation.run import (
        _chunk_path,
        case_key,
        case_params,
        done_indices,
        load_case,
        survey_of,
    )
    from jaxdipole.validation.simulate import make_lattice_power
    from jaxdipole.validation.theory import amplitude_fit, case_theory

    cosmo = PLANCK18_PAPER if cosmo is None else cosmo
    out = Path(out)
    survey = survey_of(config, cosmo)
    write_manifest(
        out / "config.json",
        config.as_dict(),
        ignore=("n_realisations", "chunk"),
        what="magnified validation run",
        results=("case_*/real_*.npz", "magnified.json"),
    )
    vc = config.as_validation()
    sv = survey.replace(separations_mpc_h=tuple(float(x) for x in vc.separations_mpc_h))
    prep = prepare(sv, cosmo, vc.forecast_options())
    box = vc.box
    bins = vc.bins_of_box()
    names = _measurements(config)
    rows = []
    for case, b in enumerate(config.bins):
        z_lo, z_hi = survey.z_edges[b], survey.z_edges[b + 1]
        params = case_params(survey, prep.numbers, prep.integ, b)
        lp = make_lattice_power(cosmo, box, float(survey.z_mid[b]))
        pool = make_pool(z_lo, z_hi, cosmo, config.pool_seed)
        folder = out / f"case_{case}_bin{b}"
        folder.mkdir(parents=True, exist_ok=True)
        done = done_indices(folder)
        todo = [i for i in range(config.n_realisations) if i not in done]
        step = None
        if progress_factory is not None:
            step = progress_factory(
                config.n_realisations, config.n_realisations - len(todo), f"z={z_lo:.2f}-{z_hi:.2f}"
            )
        for pos in range(0, len(todo), config.chunk):
            idx = np.array(todo[pos : pos + config.chunk])
            res = [
                measure_magnified(
                    case_key(config.seed, case, int(i)),
                    np.random.default_rng([config.seed, case, int(i)]),
                    box,
                    lp,
                    params,
                    bins,
                    pool,
                    config.estimators,
                )
                for i in idx
            ]
            arrays = {n: np.stack([r[n] for r in res]) for n in names}
            write_atomic(_chunk_path(folder, int(idx[0]), int(idx[-1])), {"index": idx, **arrays})
            if step is not None:
                step(len(idx))
        sims = load_case(folder, config.n_realisations, names)
        template = case_theory(prep, b, box, lp, params, bins)["xi_lat"]
        inj = injection_response(pool.cat, (z_lo, z_hi), estimator=PAPER, n_boot=20, seed=1)
        expected = {"paper": (float(inj.eta[0]), float(inj.eta_error[0])), "optimal": (1.0, 0.0)}
        fits = {}
        for name in names:
            a, err = amplitude_fit(sims[name], template)
            eta, eta_err = expected.get(name, (1.0, 0.0))
            pull = (a - eta) / math.hypot(err, eta_err)
            fits[name] = {
                "amplitude": a,
                "amplitude_err": err,
                "response": eta,
                "response_err": eta_err,
                "pull": pull,
                "agrees": bool(abs(pull) < 3.0),
            }
        rows.append(
            {
                "bin": b,
                "z_lo": z_lo,
                "z_hi": z_hi,
                "n_pool": len(pool.cat),
                "n_pool_selected": pool.n_selected,
                "fits": fits,
            }
        )
    summary = {
        "jaxdipole_version": __version__,
        "config": config.as_dict(),
        "d_mpc_h": vc.separations_mpc_h.tolist(),
        "cases": rows,
    }
    write_text_atomic(out / "magnified.json", json.dumps(summary, indent=1))
    return summary


def format_magnified(summary) -> str:
    lines = [
        "magnified galaxies: mean dipole fitted as A xi_lattice, against the estimator's "
        "response on the pool (paper: injection of kappa = +-0.02; optimal: 1)"
    ]
    for row in summary["cases"]:
        lines.append(
            f"z {row['z_lo']:.2f}-{row['z_hi']:.2f} ({row['n_pool_selected']} pool galaxies)"
        )
        for name, f in row["fits"].items():
            lines.append(
                f"  {name:8s} A = {f['amplitude']:.3f} +- {f['amplitude_err']:.3f}   response "
                f"{f['response']:.3f} +- {f['response_err']:.3f}   pull {f['pull']:+.2f}  "
                + ("agrees" if f["agrees"] else "DISAGREES")
            )
    return "\n".join(lines)
