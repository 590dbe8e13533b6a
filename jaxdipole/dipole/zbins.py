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
the bin's value, and sigma_kappa always is. The laws set the shape within each bin, the
survey's per-bin b and nbar its level (for a survey loaded from the laws the two agree).

With depth 'slab' (the default) a pair counts only when both galaxies lie in the bin, so
the weights depend on the separation (docs/physics.md section 9): with P_jj'(d) the
mu^2-weighted number of pairs with Delta in sub-shell j and kappa in j' at separation d,

    P_jj'(d) = N_j nbar_kappa_j' (3/2) int dmu mu^2 |[a_j, b_j] cap [a_j' - d mu, b_j' - d mu]| / (b_j - a_j)

([a_j, b_j] the sub-shell's comoving extent, N_j = nbar_j V_j), the signal and covariance are

    xi_bin(d)    = sum_j u_j(d) xi_j(d),    u_j = sum_j' P_jj' rho_j'j / sum_jj' P_jj',
    C_bin(d, d') = sum_j v_j(d) v_j(d') C_j(d, d') m_j(max(d, d')) / (m_j(d) m_j(d')),

with rho_j'j = (A D)_j' / (A D)_j the kappa amplitude (A = (1 - 1/(calH r)) f calH, D the
growth) at the kappa end relative to the Delta end, v_j = sum_j' P_jj' / sum_jj' P_jj' and
m_j = sum_j' P_jj' / (N_j nbar_kappa_j), the share of sub-shell j's pairs that stay in the
bin (the aligned-pair window of depth.py per sub-shell; C_j without a window). Edge
sub-shells lose pairs as d grows, so the bin average moves towards the middle of the bin:
the first-order effect of the bin's edges that the separation-independent weights miss
(docs/validation.md "Light-cone slabs"). With ``lensing`` the lensing dipole of each
sub-shell is weighted by v (rho is the Doppler kappa's amplitude, not the lensing one's).

The amplitude ratio reported per bin is the best-fit amplitude of the bin-centre signal
template to the bin-averaged signal, A = (t^T C^-1 s) / (t^T C^-1 t): a template fitted at
the centre returns A f sigma_8-like amplitudes, i.e. biases f by about that factor.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from jaxdipole._gauss import gauss_legendre
from jaxdipole.cosmology import comoving_distance_mpc_h, growth, shell_volume_mpc3_h3
from jaxdipole.dipole.depth import aligned_pair_factor
from jaxdipole.dipole.prepare import Prepared, prepare
from jaxdipole.dipole.signal import doppler_prefactor
from jaxdipole.dipole.wide_angle import with_depth
from jaxdipole.errors import ConfigError
from jaxdipole.survey import PER_BIN_FIELDS, Survey, nbar_from_dndz


def sub_shells(survey: Survey, cosmo, n_z: int) -> tuple[Survey, np.ndarray]:
    """(the survey cut into n_z equal-z sub-shells per bin, pair weights [n_bins, n_z])."""
    ze = np.asarray(survey.z_edges, dtype=float)
    edges = np.concatenate(
        [np.linspace(lo, hi, n_z + 1)[:-1] for lo, hi in zip(ze[:-1], ze[1:])] + [ze[-1:]]
    )
    z_mid = 0.5 * (edges[1:] + edges[:-1])
    rep = lambda x: None if x is None else tuple(np.repeat(np.asarray(x, float), n_z))  # noqa: E731
    # the laws give each bin's shape in z; its level is the survey's own b and nbar (a survey
    # whose numbers were changed after loading keeps them: they used to be overridden)
    b = rep(survey.b)
    if survey.bias_b0 is not None:
        d, _ = growth(cosmo, jnp.asarray(z_mid))
        d_bin, _ = growth(cosmo, 0.5 * (ze[1:] + ze[:-1]))
        level = np.asarray(survey.b) / (survey.bias_b0 / np.asarray(d_bin))
        b = tuple(float(x) for x in survey.bias_b0 / np.asarray(d) * np.repeat(level, n_z))
    nbar = np.asarray(rep(survey.nbar_h3_mpc3))
    if survey.dndz_z_edges is not None:
        try:
            law = nbar_from_dndz(cosmo, edges, survey.dndz_z_edges, survey.dndz_per_deg2)
        except ConfigError as exc:
            raise ConfigError(
                f"{exc} (sub-shells of 'z_nodes' {n_z}: use fewer)", fields=("z_nodes",)
            ) from None
        law_bin = nbar_from_dndz(cosmo, ze, survey.dndz_z_edges, survey.dndz_per_deg2)
        nbar = np.asarray(law) * np.repeat(np.asarray(survey.nbar_h3_mpc3) / law_bin, n_z)
    scale = nbar / np.asarray(rep(survey.nbar_h3_mpc3))
    nbar_k = None
    if survey.nbar_kappa_h3_mpc3 is not None:
        nbar_k = tuple(np.asarray(rep(survey.nbar_kappa_h3_mpc3)) * scale)
    # every other per-bin field holds within a bin: repeated for its sub-shells
    fields = {name: rep(getattr(survey, name)) for name in PER_BIN_FIELDS}
    fields.update(b=b, nbar_h3_mpc3=tuple(nbar), nbar_kappa_h3_mpc3=nbar_k)
    sub = dataclasses.replace(
        survey,
        name=f"{survey.name} ({n_z} sub-shells per bin)",
        z_edges=tuple(edges),
        **fields,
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


def pair_counts(r_edges_mpc_h, d_mpc_h, nbar_kappa) -> np.ndarray:
    """P_jj'(d) / N_j (module docstring): [n_bins, n_z, n_z, n_d] for sub-shell comoving
    edges [n_bins, n_z + 1] and nbar_kappa [n_bins, n_z]. 512 Gauss-Legendre nodes in mu
    for the piecewise-linear overlap (kinks where a sub-shell edge meets another): 1e-6."""
    mu, w_mu = gauss_legendre(512)
    r = np.asarray(r_edges_mpc_h, dtype=float)
    a, b = r[:, :-1], r[:, 1:]
    shift = np.asarray(d_mpc_h, dtype=float)[None, :] * mu[:, None]  # [n_mu, n_d]
    out = []
    for ab, bb, nk in zip(a, b, np.asarray(nbar_kappa, dtype=float)):
        lo = np.maximum(ab[:, None, None, None], ab[None, :, None, None] - shift)
        hi = np.minimum(bb[:, None, None, None], bb[None, :, None, None] - shift)
        frac = np.clip(hi - lo, 0.0, None) / (bb - ab)[:, None, None, None]
        m2 = 1.5 * np.einsum("m,jkmd->jkd", w_mu * mu**2, frac)
        out.append(m2 * nk[None, :, None])
    return np.stack(out)


def edge_weights(prep: Prepared, sub: Prepared, n_z: int):
    """(u, v, m) [n_bins, n_z, n_d] of the module docstring for the depth 'slab'."""
    cosmo = prep.cosmo
    edges = np.asarray(sub.survey.z_edges)
    r = np.asarray(comoving_distance_mpc_h(cosmo, jnp.asarray(edges)))
    n_bins = prep.survey.n_bins
    idx = np.arange(n_bins)[:, None] * n_z + np.arange(n_z + 1)[None, :]
    r_edges = r[idx]
    nbar = np.asarray(sub.numbers.nbar_h3_mpc3).reshape(n_bins, n_z)
    nk = np.asarray(sub.numbers.nbar_kappa_h3_mpc3).reshape(n_bins, n_z)
    vol = np.asarray(sub.integ.vol_per_deg2_mpc3_h3).reshape(n_bins, n_z)
    pairs = (nbar * vol)[..., None, None] * pair_counts(
        r_edges, np.asarray(sub.integ.d_eff_mpc_h), nk
    )
    integ = sub.integ
    amp = doppler_prefactor(integ, sub.numbers) * sub.numbers.f * integ.calH_h_mpc
    z_mid = 0.5 * (edges[1:] + edges[:-1])
    kappa = np.asarray(amp * growth(cosmo, jnp.asarray(z_mid))[0]).reshape(n_bins, n_z)
    rho = kappa[:, None, :] / kappa[:, :, None]  # [b, j, j'] = K_j' / K_j
    total = pairs.sum(axis=(1, 2))[:, None, :]
    u = np.einsum("bjkd,bjk->bjd", pairs, rho) / total
    v = pairs.sum(axis=2) / total
    m = pairs.sum(axis=2) / (nbar * vol * nk)[..., None]
    return u, v, m


def combine_cov_edges(c_sub, v, m):
    """sum_j v_j(d) v_j(d') C_j(d, d') m_j(max(d, d')) / (m_j(d) m_j(d')) per bin."""
    n_bins, n_z, n_d = v.shape
    c = c_sub.reshape((n_bins, n_z, n_d, n_d))
    w = v[..., :, None] * v[..., None, :] * aligned_pair_factor(jnp.asarray(m))
    return jnp.einsum("bjde,bjde->bde", w, c)


def prepare_sub_shells(prep: Prepared, n_z: int) -> tuple[Prepared, np.ndarray]:
    """The prepared sub-shell survey (same cosmology, options, tables) and its weights.

    The sub-shells keep their bin's depth: an estimator over the bin loses the pairs that
    leave the bin, not those that cross from one sub-shell into the next."""
    sub, w = sub_shells(prep.survey, prep.cosmo, n_z)
    # the sub-shells are the bins of this prepare: its checks (the full sky's d / r) already
    # ran on them from the parent's, which knows they are sub-shells
    one = dataclasses.replace(prep.options, z_nodes=1)
    sp = prepare(sub, prep.cosmo, one, tables=prep.tables)
    depth = jnp.repeat(prep.integ.depth_mpc_h, n_z)
    z = jnp.asarray(sub.z_edges)
    integ = with_depth(prep.cosmo, 0.5 * (z[1:] + z[:-1]), sp.integ, depth)
    return dataclasses.replace(sp, integ=integ, options=prep.options), w
