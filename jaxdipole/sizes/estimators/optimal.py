"""The likelihood ('optimal') kappa estimator after Alsing et al. (2015, arXiv:1410.7839):
the per-galaxy Fisher information on kappa of the joint distribution of size, magnitude
and colour given z, from the JAX galaxy model by autodiff (docs/physics.md section 5).

A galaxy's observables x = (ln R, m_r, c) at its redshift z (c the rest-frame 0.1(g - r),
which lensing does not change) are drawn, for a convergence kappa, from

    p(x | z, kappa) = p0(ln R - ln(1 + kappa), m_r + delta(kappa), c | z) S(m_r) / N(kappa; z),
    delta(kappa) = 2.5 log10(1 + 2 kappa),

with p0 the unlensed galaxy model (red/blue mixture of luminosity function, colour
Gaussians and log-normal sizes; ``galaxies/selection.py``), S the flux limit and N the
normalisation of the selected sample. The score at kappa = 0,

    s = d ln p / d kappa = -d ln p0 / d ln R + (5 / ln 10) d ln p0 / d m_r - d ln N / d kappa,

has mean zero and variance F(z), the information per galaxy. Per redshift bin,
sigma_kappa,eff = 1 / sqrt(<F>), and kappa_hat = s / <F> has unit response and that scatter
(checked by injection in the tests). It knows the population model exactly: a measurement
would fit that model to the data, so this is the best a DESI x LSST analysis could do with
these observables, not what a simpler estimator delivers.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole._stored import stored_jit
from jaxdipole.cosmology import Cosmology, comoving_distance_mpc_h
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.catalogue import BGS_BRIGHT, Catalogue
from jaxdipole.galaxies.selection import GalaxyModel, rest_colour

_POPS = ((sel.red_sequence, "bulge", False), (sel.blue_cloud, "disk", True))
_ARCSEC_PER_RAD = 180.0 / math.pi * 3600.0
DELTA_PRIME = 5.0 / math.log(10.0)  # d delta / d kappa at kappa = 0


def _ln_r_kpc(cosmo: Cosmology, z, r_arcsec):
    d_a_kpc = comoving_distance_mpc_h(cosmo, z) / (1 + z) / cosmo.h * 1e3
    return jnp.log(r_arcsec) + jnp.log(d_a_kpc) - math.log(_ARCSEC_PER_RAD)


MIXTURE, EARLY, LATE = 0, 1, 2  # what a galaxy's spectrum says of its class
NO_SIZE = 3  # the mixture of (m_r, c) alone: the size is not used (its Gaussian integrates to 1)


def ln_density(p: GalaxyModel, cosmo: Cosmology, z, m_r, colour, ln_r_kpc, log10_sv=0.0, kind=0):
    """ln p0(ln R, m_r, c [, class, log10 sigma_v] | z) up to a function of z.

    ``kind``: MIXTURE (class unknown: the red/blue mixture, as for a catalogue without
    velocity dispersions); EARLY (a measured sigma_v: the red population times the
    fundamental plane's Gaussian in log10 sigma_v given R and the rest-frame surface
    brightness, [velocity_dispersion] of the data file); LATE (no sigma_v: the blue one);
    NO_SIZE (the mixture's marginal density of (m_r, c), for an estimator without sizes)."""
    m_abs = m_r - sel.distance_modulus(cosmo, z) - sel.k_correction(p.k_correction["r"], z, colour)
    log_phi = sel.log_schechter(p.luminosity_function, m_abs, z)
    fb = sel.fraction_blue(p.colours, m_abs, z)
    terms, no_size = [], []
    for pop, name, blue in _POPS:
        size = p.sizes[name]
        mean, rms = pop(p.colours, m_abs, z)
        s = size["scatter_dex"] * sel.LN10
        med = sel.median_size_kpc(size, sel.rest_frame_m0r(p, cosmo, m_abs, colour), z)
        frac = fb if blue else 1.0 - fb
        mc = (
            log_phi
            + jnp.log(jnp.clip(frac, 1e-12, 1.0))  # a fraction clipped at 0 or 1: no 0 x inf
            - 0.5 * ((colour - mean) / rms) ** 2
            - jnp.log(rms)
        )
        no_size.append(mc)
        terms.append(mc - 0.5 * ((ln_r_kpc - jnp.log(med)) / s) ** 2 - jnp.log(s))
    vd = p.velocity_dispersion
    r_kpc = jnp.exp(ln_r_kpc)
    mu = sel.surface_brightness_rest(sel.rest_frame_m0r(p, cosmo, m_abs, colour), r_kpc)
    w = vd["scatter_dex"] / vd["a"]
    plane = -0.5 * ((log10_sv - sel.log10_sigma_v_mean(vd, r_kpc, mu)) / w) ** 2 - jnp.log(w)
    mixture = jax.nn.logsumexp(jnp.stack(terms), axis=0)
    marginal = jax.nn.logsumexp(jnp.stack(no_size), axis=0)
    return jnp.where(
        kind == EARLY,
        terms[0] + plane,
        jnp.where(kind == LATE, terms[1], jnp.where(kind == NO_SIZE, marginal, mixture)),
    )


# Fisher information of the plane's Gaussian in log10 sigma_v: lensing moves ln R at fixed
# surface brightness, so the plane's mean moves by 1 / (a ln 10) per unit kappa against a
# width scatter_dex / a; the information adds, (1 / (ln 10 scatter_dex))^2, to every early
# type's (its mean over sigma_v is zero: the selection does not look at sigma_v).
def plane_information(p: GalaxyModel):
    return 1.0 / (sel.LN10 * p.velocity_dispersion["scatter_dex"]) ** 2


def _score_shape(p, cosmo, z, m_r, colour, ln_r_kpc, log10_sv=0.0, kind=MIXTURE):
    """-d ln p0/d ln R + delta' d ln p0/d m_r (the score without the normalisation term)."""
    g_m, g_r = jax.grad(ln_density, argnums=(3, 5))(
        p, cosmo, z, m_r, colour, ln_r_kpc, log10_sv, kind
    )
    return -g_r + DELTA_PRIME * g_m


def _points(p: GalaxyModel, cosmo: Cosmology, z, n_m: int, n_u: int, n_v: int):
    """Quadrature points of the unlensed population at z: (m_r, c, ln R_kpc, weight), the
    (M, colour) nodes of each population times ``n_v`` Gauss-Hermite nodes in ln R."""
    v, wv = sel._hermite(n_v)
    out = []
    for kind, (m_r, c, med, s, w) in zip(
        (EARLY, LATE), sel.population_nodes(p, cosmo, z, n_m, n_u), strict=True
    ):
        ln_r = jnp.log(med)[..., None] + s * v  # [n_m, n_u, n_v]
        out.append(
            (
                jnp.broadcast_to(m_r[..., None], ln_r.shape),
                jnp.broadcast_to(c[..., None], ln_r.shape),
                ln_r,
                w[..., None] * wv,
                jnp.full(ln_r.shape, kind),
            )
        )
    return tuple(jnp.concatenate([o[i].ravel() for o in out]) for i in range(5))


def _at_z(
    p,
    cosmo,
    z,
    m_lim,
    n_m,
    n_u,
    n_v,
    with_sigma_v=False,
    step_mag=sel.STEP_MAG,
    with_sizes=True,
):
    """(selected count density, sum of s^2, sum of s, d ln N / d kappa) at z; with
    ``with_sigma_v`` the class is known and early types carry sigma_v; without
    ``with_sizes`` the score is that of (m_r, c) alone."""
    m_r, c, ln_r, w, kind = _points(p, cosmo, z, n_m, n_u, n_v)
    if not with_sizes:
        kind = jnp.full(kind.shape, NO_SIZE)
    elif not with_sigma_v:
        kind = jnp.full(kind.shape, MIXTURE)
    sel_w = w * jax.nn.sigmoid((m_lim - m_r) / step_mag)
    dsel = -w * jax.grad(lambda m: jnp.sum(jax.nn.sigmoid((m_lim - m) / step_mag)))(m_r)  # -S'(m) w
    n = jnp.sum(sel_w)
    dlnn = DELTA_PRIME * jnp.sum(dsel) / n  # -delta' int p0 S' / int p0 S

    # sigma_v at its plane mean: the score's sigma_v term has zero mean there, and its
    # variance is added below as plane_information
    # (without sigma_v every kind is MIXTURE and the plane term is not selected: skip its mean)
    def sigma_v(a, b, d):
        return _plane_mean(p, cosmo, z, a, b, d) if with_sigma_v else 0.0

    shape = jax.vmap(lambda a, b, d, k: _score_shape(p, cosmo, z, a, b, d, sigma_v(a, b, d), k))(
        m_r, c, ln_r, kind
    )
    score = shape - dlnn
    extra = jnp.where(kind == EARLY, plane_information(p), 0.0)
    return n, jnp.sum(sel_w * (score**2 + extra)), jnp.sum(sel_w * score), dlnn


def _plane_mean(p, cosmo, z, m_r, colour, ln_r_kpc):
    m_abs = m_r - sel.distance_modulus(cosmo, z) - sel.k_correction(p.k_correction["r"], z, colour)
    r_kpc = jnp.exp(ln_r_kpc)
    mu = sel.surface_brightness_rest(sel.rest_frame_m0r(p, cosmo, m_abs, colour), r_kpc)
    return sel.log10_sigma_v_mean(p.velocity_dispersion, r_kpc, mu)


@stored_jit(static_argnames=("n_per_bin", "n_m", "n_u", "n_v", "with_sigma_v", "with_sizes"))
def information_per_bin(
    p: GalaxyModel,
    cosmo: Cosmology,
    z_edges,
    m_lim,
    n_per_bin: int = 6,
    n_m: int = 400,
    n_u: int = 10,
    n_v: int = 10,
    with_sigma_v: bool = False,
    step_mag: float = sel.STEP_MAG,
    with_sizes: bool = True,
):
    """Per redshift bin: the mean information on kappa per selected galaxy <F>, the mean
    score (zero to quadrature precision, a check) and the selected counts per deg^2.
    ``with_sigma_v``: early types' velocity dispersions and every galaxy's class are
    observed too (the estimator ``optimal-sigma-v``); False: (ln R, m_r, c) only
    (``optimal``); ``with_sizes`` False: (m_r, c) alone, what the magnitudes and colours
    say without a size. ``step_mag``: the width of the smoothed flux limit; a coarse
    magnitude grid needs it no narrower than the grid's spacing, or <F> is a staircase in
    m_lim."""
    counts, s2, s1 = sel.redshift_integrals(
        cosmo,
        z_edges,
        n_per_bin,
        lambda z: _at_z(p, cosmo, z, m_lim, n_m, n_u, n_v, with_sigma_v, step_mag, with_sizes)[:3],
    )
    return s2 / counts, s1 / counts, counts


def effective_sigma_kappa(
    p: GalaxyModel, cosmo: Cosmology, z_edges, m_lim, measured, with_sigma_v=False, **quadrature
):
    """sigma_kappa,effective per bin of the likelihood estimator for r < m_lim:
    sqrt(1 / <F> + measured^2) (its response is 1; ``measured`` the image pipeline's noise
    per bin). Differentiable in m_lim and z_edges (the optimiser follows it)."""
    f = information_per_bin(p, cosmo, z_edges, m_lim, with_sigma_v=with_sigma_v, **quadrature)[0]
    return jnp.sqrt(1.0 / f + jnp.asarray(measured) ** 2)


def normalisation_slope(
    p: GalaxyModel, cosmo: Cosmology, z, m_lim, n_m: int = 400, n_u: int = 10, n_v: int = 10
):
    """d ln N(kappa; z) / d kappa at the redshifts ``z`` (the score's normalisation term)."""
    return jax.lax.map(
        lambda zz: _at_z(p, cosmo, zz, m_lim, n_m, n_u, n_v)[3], jnp.asarray(z, dtype=float)
    )


def galaxy_kinds(cat: Catalogue, use_sigma_v: bool = False, use_sizes: bool = True) -> np.ndarray:
    """EARLY where sigma_v is measured and LATE elsewhere, for a catalogue that carries
    velocity dispersions (and ``use_sigma_v``); NO_SIZE for every galaxy without
    ``use_sizes``; MIXTURE for every galaxy otherwise."""
    if not use_sizes:
        return np.full(len(cat), NO_SIZE)
    if use_sigma_v and cat.has("sigma_v_km_s"):
        return np.where(np.isfinite(cat.sigma_v_km_s), EARLY, LATE)
    return np.full(len(cat), MIXTURE)


def galaxy_scores(
    p: GalaxyModel,
    cosmo: Cosmology,
    cat: Catalogue,
    m_lim: float = BGS_BRIGHT["r_max"],
    z_range=(0.1, 0.5),
    n_z: int = 41,
    use_sigma_v: bool = False,
    use_sizes: bool = True,
) -> np.ndarray:
    """The score s of every galaxy of ``cat`` (observables z, m_r, g - r, R and, where
    measured and ``use_sigma_v``, sigma_v; without ``use_sizes``, z, m_r and g - r only),
    with the normalisation term interpolated from ``n_z`` redshifts over ``z_range``."""
    zt = np.linspace(z_range[0], z_range[1], n_z)
    slope = np.asarray(_normalisation_slope_jit(p, cosmo, zt, m_lim))
    kind = galaxy_kinds(cat, use_sigma_v, use_sizes)
    log_sv = np.where(kind == EARLY, np.log10(np.where(kind == EARLY, cat.sigma_v_km_s, 1.0)), 0.0)
    shapes = _score_shapes_jit(
        p, cosmo, cat.z, cat.mag_r, cat.mag_g - cat.mag_r, cat.r_half_arcsec, log_sv, kind
    )
    return np.asarray(shapes) - np.interp(cat.z, zt, slope)


def _score_shapes(p, cosmo, z, m_r, g_minus_r, r_arcsec, log10_sv, kind):
    z = jnp.asarray(z)
    c = rest_colour(p, z, g_minus_r)
    ln_r = _ln_r_kpc(cosmo, z, jnp.asarray(r_arcsec))
    return jax.vmap(_score_shape, in_axes=(None, None, 0, 0, 0, 0, 0, 0))(
        p, cosmo, z, jnp.asarray(m_r), c, ln_r, jnp.asarray(log10_sv), jnp.asarray(kind)
    )


# compiled once, not per call: the model, cosmology and galaxies are traced arguments
_normalisation_slope_jit = jax.jit(normalisation_slope)
_score_shapes_jit = jax.jit(_score_shapes)


def injection_check(
    p: GalaxyModel,
    cosmo: Cosmology,
    cat: Catalogue,
    z_edges,
    kappa: float = 0.02,
    n_boot: int = 30,
    seed: int = 0,
    m_lim: float = BGS_BRIGHT["r_max"],
    use_sigma_v: bool = False,
    use_sizes: bool = True,
):
    """The score estimator on a catalogue drawn past the flux limit: per bin its response
    (<s>(+kappa) - <s>(-kappa)) / (2 kappa) (to be divided by <F>) and Var(s) of the unlensed
    selection, each with its error from ``n_boot`` bootstrap resamplings of ``cat``.
    Returns (response, response_error, variance, variance_error), each [n_bins]."""
    from jaxdipole.sizes.estimators.response import magnify, selected_mask

    z_edges = np.asarray(z_edges, dtype=float)
    s, keep = {}, {}
    for k in (0.0, kappa, -kappa):
        lensed = magnify(cat, k)
        keep[k] = selected_mask(lensed, z_edges, m_lim)
        s[k] = np.where(
            keep[k],
            galaxy_scores(p, cosmo, lensed, m_lim, use_sigma_v=use_sigma_v, use_sizes=use_sizes),
            0.0,
        )
    ib = np.digitize(cat.z, z_edges) - 1

    def stats(idx):
        resp, var = [], []
        for i in range(len(z_edges) - 1):
            m = {k: keep[k][idx] & (ib[idx] == i) for k in s}
            resp.append(
                (s[kappa][idx][m[kappa]].mean() - s[-kappa][idx][m[-kappa]].mean()) / (2 * kappa)
            )
            var.append(s[0.0][idx][m[0.0]].var())
        return np.array(resp), np.array(var)

    rng = np.random.default_rng(seed)
    boot = [stats(rng.integers(0, len(cat), len(cat))) for _ in range(n_boot)]
    resp, var = stats(np.arange(len(cat)))
    return (
        resp,
        np.std([b[0] for b in boot], axis=0, ddof=1),
        var,
        np.std([b[1] for b in boot], axis=0, ddof=1),
    )
