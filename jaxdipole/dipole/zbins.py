"""Redshift-integrated bins: the signal and covariance of each bin averaged over z within
it with the estimator's pair weights, instead of evaluated at the bin centre.

A bin's estimator sums every Delta-kappa pair in it, so it is the pair-weighted mean of the
estimators of thin sub-shells j (docs/physics.md section 7):

    xi_bin = sum_j w_j xi_j,   C_bin = sum_j w_j^2 C_j,   w_j = N_j / sum_j N_j,
    N_j ∝ nbar_j nbar_kappa_j V_j        (pairs per separation shell in sub-shell j),

with xi_j and C_j the forecast of sub-shell j alone (its own calH, r, f, b, nbar, P(k) and
volume V_j). The covariance sum is the local (FKP) approximation: the covariance density
is that of the sub-shell's own numbers, so it does not depend on how the bin is cut, as
long as b, f and nbar vary slowly over the separations. One sub-shell is the bin-centre
forecast exactly. Within a bin b follows b0/D(z) and nbar the survey's dN/dz where the
survey came from those laws (Survey.bias_b0, Survey.dndz_*); otherwise both are held at
the bin's value, and sigma_kappa always is.

The amplitude ratio reported per bin is the best-fit amplitude of the bin-centre signal
template to the bin-averaged signal, A = (t^T C^-1 s) / (t^T C^-1 t): a template fitted at
the centre returns A f sigma_8-like amplitudes, i.e. biases f by about that factor.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from jaxdipole.cosmology import growth, shell_volume_mpc3_h3
from jaxdipole.dipole.prepare import Prepared, prepare
from jaxdipole.errors import ConfigError
from jaxdipole.survey import Survey, nbar_from_dndz


def sub_shells(survey: Survey, cosmo, n_z: int) -> tuple[Survey, np.ndarray]:
    """(the survey cut into n_z equal-z sub-shells per bin, pair weights [n_bins, n_z])."""
    ze = np.asarray(survey.z_edges, dtype=float)
    edges = np.concatenate(
        [np.linspace(lo, hi, n_z + 1)[:-1] for lo, hi in zip(ze[:-1], ze[1:])] + [ze[-1:]]
    )
    z_mid = 0.5 * (edges[1:] + edges[:-1])
    rep = lambda x: None if x is None else tuple(np.repeat(np.asarray(x, float), n_z))  # noqa: E731
    b = rep(survey.b)
    if survey.bias_b0 is not None:
        d, _ = growth(cosmo, jnp.asarray(z_mid))
        b = tuple(float(x) for x in survey.bias_b0 / np.asarray(d))
    nbar = np.asarray(rep(survey.nbar_h3_mpc3))
    if survey.dndz_z_edges is not None:
        try:
            nbar = nbar_from_dndz(cosmo, edges, survey.dndz_z_edges, survey.dndz_per_deg2)
        except ConfigError as exc:
            raise ConfigError(f"{exc} (sub-shells of --z-nodes {n_z}: use fewer)") from None
    scale = nbar / np.asarray(rep(survey.nbar_h3_mpc3))
    nbar_k = None
    if survey.nbar_kappa_h3_mpc3 is not None:
        nbar_k = tuple(np.asarray(rep(survey.nbar_kappa_h3_mpc3)) * scale)
    sub = dataclasses.replace(
        survey,
        name=f"{survey.name} ({n_z} sub-shells per bin)",
        z_edges=tuple(edges),
        b=b,
        nbar_h3_mpc3=tuple(nbar),
        nbar_kappa_h3_mpc3=nbar_k,
        sigma_kappa=rep(survey.sigma_kappa),
        sigma_kappa_measured=rep(survey.sigma_kappa_measured),
    )
    vol = np.asarray(shell_volume_mpc3_h3(cosmo, edges[:-1], edges[1:], 1.0))
    pairs = (nbar * (nbar if nbar_k is None else np.asarray(nbar_k)) * vol).reshape(-1, n_z)
    return sub, pairs / pairs.sum(axis=1, keepdims=True)


def combine_mean(x_sub, weights):
    """sum_j w_j x_j per bin: x_sub [n_bins * n_z, ...] -> [n_bins, ...]."""
    n_bins, n_z = weights.shape
    x = x_sub.reshape((n_bins, n_z) + x_sub.shape[1:])
    return jnp.einsum("bj,bj...->b...", jnp.asarray(weights), x)


def combine_cov(c_sub, weights):
    """sum_j w_j^2 C_j per bin (independent sub-volumes, the local approximation)."""
    return combine_mean(c_sub, jnp.asarray(weights) ** 2)


def prepare_sub_shells(prep: Prepared, n_z: int) -> tuple[Prepared, np.ndarray]:
    """The prepared sub-shell survey (same cosmology, options, tables) and its weights."""
    sub, w = sub_shells(prep.survey, prep.cosmo, n_z)
    return prepare(sub, prep.cosmo, prep.options, tables=prep.tables), w
