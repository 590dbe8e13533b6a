"""The likelihood kappa estimator with its population learned from the observed catalogue
(docs/sizes.md, "The learned estimator").

The population model is a Gaussian mixture in y = (z, ln R_kpc, M0, g - r), with
M0 = m_r - DM(z) (no K-correction: any smooth function of m_r and z at fixed z would do)
and g - r the observed colour, which lensing does not change. The survey sees only the
flux-limited sample, so the mixture is fitted to it *with the selection in the
likelihood*: per galaxy

    ln p(x | z, sel) = ln p(x, z) - ln p(z) - ln N(z),
    N(z) = sum_k w_k(z) Phi((T(z) - m_k(z)) / s_k(z)),   T(z) = m_lim - DM(z),

where w_k(z), m_k(z) and s_k(z) are the weight, the conditional mean of M0 and its
conditional width of component k given z: for a mixture the truncated normalisation is
analytic, which is why a mixture and not a normalizing flow (whose N(z) would need a
Monte Carlo integral inside every likelihood evaluation). A fit without the truncation
learns a density that ends at the limit, and its score loses the selection term and
nearly all the response (docs/sizes.md). Widths are floored (``WIDTH_FLOOR``), so no
component can collapse onto a few galaxies and give the score outliers a learned density
is prone to, and the number of components is chosen by the likelihood of held-out
galaxies (:func:`fit_population`).

The score at kappa = 0 (a magnification shifts ln R by ln(1 + kappa) and M0 by
-delta(kappa) = -2.5 log10(1 + 2 kappa)),

    s = -d ln p/d ln R + (5 / ln 10) d ln p/d M0 - d ln N/d kappa,

is by autodiff, the selection term included. Its response is 1 only where the mixture
is the population; sizes/estimators/calibration.py measures it from the same catalogue, so a model
error costs variance, not bias.
"""

from __future__ import annotations

import dataclasses
import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxdipole._io import read_chunk, write_atomic
from jaxdipole.cosmology import PLANCK18_PAPER, Cosmology, comoving_distance_mpc_h
from jaxdipole.errors import ConfigError
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.catalogue import BGS_BRIGHT, Catalogue
from jaxdipole.ranges import is_integer
from jaxdipole.sizes.estimators.calibration import ScoreEstimator

DIM = 4  # (z, ln R_kpc, M0, g - r)
FEATURE_NAMES = ("z", "ln R_kpc (r_half_arcsec)", "m_r - DM(z) (mag_r)", "g - r (mag_g)")
I_LNR, I_M = 1, 2
# smallest width of a component along each coordinate: 0.01 in z, 0.03 in ln R (3%),
# 0.03 mag, 0.01 mag of colour; well below the population's widths (0.1, 0.5, 1, 0.2)
WIDTH_FLOOR = np.array([0.01, 0.03, 0.03, 0.01])
DELTA_PRIME = 5.0 / math.log(10.0)
_ARCSEC_PER_RAD = 180.0 / math.pi * 3600.0


@dataclasses.dataclass(frozen=True)
class LearnedPopulation:
    """A fitted truncated mixture: the parameters (``params``: logits [K], means [K, 4],
    raw Cholesky factors [K, 4, 4]), the standardisation (``shift``, ``scale``) of y, the
    flux limit, the components, the held-out log-likelihood per galaxy of each number of
    components tried, and the seed."""

    params: dict
    shift: np.ndarray
    scale: np.ndarray
    m_lim: float
    n_components: int
    held_out: dict
    seed: int
    cosmo: Cosmology = PLANCK18_PAPER

    def identity(self) -> dict:
        return {
            "model": "truncated Gaussian mixture in (z, ln R_kpc, m_r - DM(z), g - r)",
            "n_components": self.n_components,
            "held_out_loglike_per_galaxy": {str(k): v for k, v in self.held_out.items()},
            "width_floor": WIDTH_FLOOR.tolist(),
            "m_lim": self.m_lim,
            "seed": self.seed,
        }


def features(cat: Catalogue, cosmo: Cosmology = PLANCK18_PAPER) -> np.ndarray:
    """y = (z, ln R_kpc, m_r - DM(z), g - r) per galaxy [n, 4]."""
    chi = np.asarray(comoving_distance_mpc_h(cosmo, cat.z))
    d_a_kpc = chi / (1 + cat.z) / cosmo.h * 1e3
    dm = np.asarray(sel.distance_modulus(cosmo, cat.z))
    return np.stack(
        [
            cat.z,
            np.log(cat.r_half_arcsec * d_a_kpc / _ARCSEC_PER_RAD),
            cat.mag_r - dm,
            cat.mag_g - cat.mag_r,
        ],
        axis=1,
    )


def _cholesky(raw, floor):
    """Lower-triangular factors with diagonals >= floor (standardised units)."""
    lower = jnp.tril(raw, -1)
    diag = floor + jax.nn.softplus(jnp.diagonal(raw, axis1=-2, axis2=-1))
    return lower + jnp.einsum("...i,ij->...ij", diag, jnp.eye(DIM))


def _components(params, floor):
    """(log weights [K], means [K, 4], Cholesky factors [K, 4, 4], covariances [K, 4, 4])."""
    chol = _cholesky(params["raw"], floor)
    cov = chol @ jnp.swapaxes(chol, -1, -2)
    return jax.nn.log_softmax(params["logits"]), params["means"], chol, cov


def _log_terms(params, floor, y, t_std):
    """Per galaxy [n]: ln p(y), ln p(z), ln N(z) in standardised units; ``t_std`` is the
    truncation T(z) of M0 in the same units."""
    logw, mean, chol, cov = _components(params, floor)
    inv = jnp.linalg.inv(chol)  # [K, 4, 4], lower triangular
    # one [n, 4] x [4, 4K] product (a batched einsum over components is 10x slower on CPU)
    k = mean.shape[0]
    proj = jnp.transpose(inv, (2, 0, 1)).reshape(DIM, k * DIM)
    offset = jnp.einsum("kij,kj->ki", inv, mean)
    white = (y @ proj).reshape(-1, k, DIM) - offset[None]
    log_det = jnp.sum(jnp.log(jnp.diagonal(chol, axis1=-2, axis2=-1)), axis=-1)
    ln_gauss = -0.5 * jnp.sum(white**2, -1) - log_det - 0.5 * DIM * math.log(2 * math.pi)
    ln_joint = jax.nn.logsumexp(logw + ln_gauss, axis=-1)
    var_z = cov[:, 0, 0]
    dz = y[:, :1] - mean[None, :, 0]  # [n, K]
    ln_pz_k = logw - 0.5 * (dz**2 / var_z + jnp.log(2 * math.pi * var_z))
    ln_pz = jax.nn.logsumexp(ln_pz_k, axis=-1)
    m_cond = mean[None, :, I_M] + cov[None, :, I_M, 0] / var_z * dz
    s_cond = jnp.sqrt(cov[:, I_M, I_M] - cov[:, I_M, 0] ** 2 / var_z)
    ln_phi = jax.scipy.stats.norm.logcdf((t_std[:, None] - m_cond) / s_cond)
    ln_n = jax.nn.logsumexp(ln_pz_k + ln_phi, axis=-1) - ln_pz
    return ln_joint, ln_pz, ln_n


def _loss(params, floor, y, t_std):
    ln_joint, ln_pz, ln_n = _log_terms(params, floor, y, t_std)
    return -jnp.mean(ln_joint - ln_pz - ln_n)


# the held-out evaluation, compiled: called op by op it is ~100 small XLA programs per fit
_held_out_loss = jax.jit(_loss)


@jax.jit
def _fit_steps(params, opt_state, floor, y, t_std, lr):
    opt = optax.adam(lr)

    def step(carry, _):
        p, s = carry
        loss, g = jax.value_and_grad(_loss)(p, floor, y, t_std)
        upd, s = opt.update(g, s, p)
        return (optax.apply_updates(p, upd), s), loss

    (params, opt_state), losses = jax.lax.scan(step, (params, opt_state), None, length=100)
    return params, opt_state, losses


def _truncation(z, m_lim, cosmo):
    return m_lim - np.asarray(sel.distance_modulus(cosmo, z))


def _fit_one(y_std, t_std, k, rng, steps, floor, lr=0.02):
    n = len(y_std)
    start = y_std[rng.choice(n, size=k, replace=False)]
    raw = np.tile(np.log(np.expm1(0.5)) * np.eye(DIM), (k, 1, 1))
    params = {"logits": jnp.zeros(k), "means": jnp.asarray(start), "raw": jnp.asarray(raw)}
    opt_state = optax.adam(lr).init(params)
    floor = jnp.asarray(floor)
    for _ in range(max(1, steps // 100)):
        params, opt_state, _ = _fit_steps(params, opt_state, floor, y_std, t_std, lr)
    return params


def fit_population(
    cat: Catalogue,
    m_lim: float = BGS_BRIGHT["r_max"],
    components=(4, 8),
    steps: int = 600,
    held_out_fraction: float = 0.2,
    seed: int = 0,
    cosmo: Cosmology = PLANCK18_PAPER,
    max_galaxies: int = 50_000,
) -> LearnedPopulation:
    """Fit the truncated mixture to the selected sample ``cat`` (all of it is r < m_lim):
        each number of ``components`` is fitted to a random (1 - held_out_fraction) of the
        galaxies (at most ``max_galaxies``), the one with the best held-out log-likelihood per
        galaxy is refitted to all of them. Adam, ``steps`` steps in compiled blocks of 100
    (rounded down, at least one block), every draw seeded."""
    if not len(cat) > 50 * DIM:
        raise ConfigError(f"learned population: {len(cat)} galaxies; needs more than {50 * DIM}")
    comps = tuple(components)
    if not comps or not all(is_integer(k) and k >= 1 for k in comps):
        raise ConfigError(f"learned population components = {comps!r}: positive integers")
    comps = tuple(int(k) for k in comps)
    if not cat.has("mag_g"):
        raise ConfigError(
            f"learned population: catalogue {cat.source!r} has no g-band magnitude (mag_g is "
            "NaN in every row); the learned estimator models the g - r colour: give mag_g, or "
            "use the paper estimator, which needs only r and the size"
        )
    rng = np.random.default_rng(seed)
    with np.errstate(divide="ignore", invalid="ignore"):  # reported below, by column
        y = features(cat, cosmo)
    bad = ~np.isfinite(y)
    if bad.any():
        raise ConfigError(
            f"learned population: {int(bad.any(axis=1).sum())} of {len(y)} galaxies have a "
            f"non-finite {', '.join(n for n, b in zip(FEATURE_NAMES, bad.any(axis=0)) if b)} "
            f"(first, 0-based: {np.flatnonzero(bad.any(axis=1))[:10].tolist()})"
        )
    if len(y) > max_galaxies:
        y = y[rng.choice(len(y), size=max_galaxies, replace=False)]
    t = _truncation(y[:, 0], m_lim, cosmo)
    shift, scale = y.mean(axis=0), y.std(axis=0)
    y_std = (y - shift) / scale
    t_std = (t - shift[I_M]) / scale[I_M]
    floor = WIDTH_FLOOR / scale
    perm = rng.permutation(len(y))
    n_train = int(round((1 - held_out_fraction) * len(y)))
    tr, te = perm[:n_train], perm[n_train:]
    held = {}
    for k in comps:
        params = _fit_one(jnp.asarray(y_std[tr]), jnp.asarray(t_std[tr]), k, rng, steps, floor)
        held[k] = -float(
            _held_out_loss(
                params, jnp.asarray(floor), jnp.asarray(y_std[te]), jnp.asarray(t_std[te])
            )
        ) - float(np.sum(np.log(scale)))
    best = max(held, key=held.get)
    params = _fit_one(jnp.asarray(y_std), jnp.asarray(t_std), best, rng, steps, floor)
    return LearnedPopulation(
        params=jax.tree_util.tree_map(np.asarray, params),
        shift=shift,
        scale=scale,
        m_lim=float(m_lim),
        n_components=best,
        held_out=held,
        seed=seed,
        cosmo=cosmo,
    )


@jax.jit
def _scores_std(params, floor, y_std, t_std, scale):
    """The score of each galaxy (module docstring) from the standardised features."""

    def ln_like(kappa, y, t):
        shifted = y.at[I_LNR].add(-jnp.log1p(kappa) / scale[I_LNR])
        shifted = shifted.at[I_M].add(2.5 * jnp.log10(1 + 2 * kappa) / scale[I_M])
        # the truncation in the unlensed M0 moves the other way: T + delta(kappa)
        t_k = t + 2.5 * jnp.log10(1 + 2 * kappa) / scale[I_M]
        ln_joint, ln_pz, ln_n = _log_terms(params, floor, shifted[None, :], t_k[None])
        return (ln_joint - ln_pz - ln_n)[0]

    return jax.vmap(lambda y, t: jax.grad(ln_like)(0.0, y, t))(y_std, t_std)


def learned_scores(pop: LearnedPopulation, cat: Catalogue, chunk: int = 65536) -> np.ndarray:
    """The score of every galaxy of ``cat`` under the learned population, in padded chunks
    of ``chunk`` galaxies (one compilation for any catalogue length)."""
    y = features(cat, pop.cosmo)
    t = _truncation(cat.z, pop.m_lim, pop.cosmo)
    y_std = (y - pop.shift) / pop.scale
    t_std = (t - pop.shift[I_M]) / pop.scale[I_M]
    floor = jnp.asarray(WIDTH_FLOOR / pop.scale)
    params = jax.tree_util.tree_map(jnp.asarray, pop.params)
    out = np.empty(len(y))
    for i in range(0, len(y), chunk):
        yy, tt = y_std[i : i + chunk], t_std[i : i + chunk]
        pad = chunk - len(yy)
        yy = np.concatenate([yy, np.zeros((pad, DIM))])
        tt = np.concatenate([tt, np.zeros(pad)])
        out[i : i + chunk] = np.asarray(_scores_std(params, floor, yy, tt, pop.scale))[
            : chunk - pad
        ]
    return out


def save_population(pop: LearnedPopulation, path) -> None:
    """Write a fitted population (atomically) for a resumed run to read back; the
    cosmology is not stored: :func:`load_population` is given it."""
    meta = {
        "m_lim": pop.m_lim,
        "n_components": pop.n_components,
        "held_out": {str(k): v for k, v in pop.held_out.items()},
        "seed": pop.seed,
    }
    write_atomic(
        path,
        {
            **{f"param_{k}": v for k, v in pop.params.items()},
            "shift": pop.shift,
            "scale": pop.scale,
            "meta": np.array(json.dumps(meta)),
        },
    )


def load_population(path, cosmo: Cosmology = PLANCK18_PAPER) -> LearnedPopulation:
    """A population written by :func:`save_population`."""
    keys = ("param_logits", "param_means", "param_raw", "shift", "scale", "meta")
    f = read_chunk(path, keys, "fitted population")
    meta = json.loads(str(f["meta"]))
    return LearnedPopulation(
        params={k: f[f"param_{k}"] for k in ("logits", "means", "raw")},
        shift=f["shift"],
        scale=f["scale"],
        m_lim=float(meta["m_lim"]),
        n_components=int(meta["n_components"]),
        held_out={int(k): v for k, v in meta["held_out"].items()},
        seed=int(meta["seed"]),
        cosmo=cosmo,
    )


def learned_estimator(m_lim: float = BGS_BRIGHT["r_max"], seed: int = 0, **fit_options):
    """The learned likelihood estimator as a :class:`ScoreEstimator`: the population is
    fitted on the calibration sample (the observed catalogue)."""
    return ScoreEstimator(
        "learned",
        fit=lambda base, z_edges: fit_population(base, m_lim=m_lim, seed=seed, **fit_options),
        score=learned_scores,
    )
