"""A second BGS-like population, built from other published ingredients than the
built-in mock (``data/independent_mock.toml``; docs/sizes.md, "The independent mock"), so
that the kappa estimators and their calibration are tested on galaxies they were not
built from.

Ingredients: the Blanton et al. (2003) 0.1r luminosity function; the GAMA colour moments
with a skew-normal blue cloud (shape ``blue_skew``) and an optionally shifted red sequence;
a morphology drawn given the colour class (early types are not the red galaxies); the Shen
et al. (2003) early- and late-type size relations, evolving as (1 + z)^-e, with a
Student-t scatter in ln R. Variants (``VARIANTS``) change the colour shapes, morphology
mix and scatter tails.

Because the density is written down, its exact score is known:
:func:`true_scores` gives s = d ln p(x | z, kappa) / d kappa at kappa = 0 for the
observables x = (ln R, m_r, colour), the bound no estimator of these observables beats on
this population (docs/physics.md section 5).

    p0(M, c, ln R | z) = phi(M, z) sum_class f_class(M, z) p(c | class, M, z)
                         sum_type P(type | class) t_nu(ln R; ln Rbar_type(M, z), s_type(M)),

with M the 0.1r absolute magnitude and R in kpc; m_r = M + DM(z) + K_r(z, c).
"""

from __future__ import annotations

import math
import tomllib
from functools import partial
from importlib import resources

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import ndtr
from jax.scipy.stats import t as student_t

from jaxdipole.cosmology import PLANCK18_PAPER, Cosmology, comoving_distance_mpc_h
from jaxdipole.errors import ConfigError
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.catalogue import BGS_BRIGHT, Catalogue
from jaxdipole.galaxies.mock import draw_redshifts_and_magnitudes, load_mock_params
from jaxdipole.galaxies.observation import Intrinsic, observe

_ARCSEC_PER_RAD = 180.0 / math.pi * 3600.0


def load_independent() -> dict:
    return tomllib.loads(
        resources.files("jaxdipole").joinpath("data/independent_mock.toml").read_text()
    )


VARIANTS = tuple(load_independent()["variants"])


def _params(variant: str, r_max: float):
    """(the photometric model as a GalaxyModel with Blanton's LF, the variant's numbers,
    the size relations, the merged parameter dict for the draws)."""
    ind = load_independent()
    if variant not in ind["variants"]:
        raise ConfigError(
            f"independent mock variant {variant!r}: must be one of {', '.join(VARIANTS)}"
        )
    base = load_mock_params()
    merged = {
        **base,
        "luminosity_function": {**base["luminosity_function"], **ind["luminosity_function"]},
        "sample": {
            **base["sample"],
            "r_max": float(r_max),
            "area_deg2": ind["sample"]["area_deg2"],
        },
    }
    v = {k: float(x) for k, x in ind["variants"][variant].items()}
    size = {k: float(x) for k, x in ind["sizes"].items()}
    return sel.model_arrays(merged), v, size, merged


def _skew_normal(mean, rms, shape):
    """(location, scale, delta) of the skew-normal with this mean, rms and shape."""
    delta = shape / jnp.sqrt(1.0 + shape**2)
    scale = rms / jnp.sqrt(1.0 - 2.0 * delta**2 / math.pi)
    return mean - scale * delta * math.sqrt(2.0 / math.pi), scale, delta


def _colour_terms(p, v, m_abs, z, colour):
    """ln [f_class p(c | class)] for (red, blue)."""
    mean_r, rms_r = sel.red_sequence(p.colours, m_abs, z)
    mean_b, rms_b = sel.blue_cloud(p.colours, m_abs, z)
    fb = jnp.clip(sel.fraction_blue(p.colours, m_abs, z), 1e-12, 1.0 - 1e-12)
    xr = (colour - mean_r - v["red_shift_mag"]) / rms_r
    red = jnp.log1p(-fb) - 0.5 * xr**2 - jnp.log(rms_r) - 0.5 * math.log(2 * math.pi)
    loc, scale, _ = _skew_normal(mean_b, rms_b, v["blue_skew"])
    xb = (colour - loc) / scale
    blue = (
        jnp.log(fb)
        + math.log(2.0)
        - 0.5 * xb**2
        - jnp.log(scale)
        - 0.5 * math.log(2 * math.pi)
        + jnp.log(jnp.clip(ndtr(v["blue_skew"] * xb), 1e-300, 1.0))
    )
    return red, blue


def size_relation(size, m_rest, z):
    """(ln Rbar_early, ln Rbar_late, sigma_lnR) in kpc at rest-frame magnitude ``m_rest``
    (true h) and z: Shen et al. (2003) Eqs. 14-16 with the (1 + z)^-e evolution."""
    early = (-0.4 * size["early_a"] * m_rest + size["early_b"]) * sel.LN10
    late = (
        -0.4 * size["late_alpha"] * m_rest
        + (size["late_beta"] - size["late_alpha"])
        * jnp.log10(1.0 + 10 ** (-0.4 * (m_rest - size["m0"])))
        + size["late_gamma"]
    ) * sel.LN10
    ev = jnp.log((1.0 + z) / 1.1)
    sig = size["sigma2"] + (size["sigma1"] - size["sigma2"]) / (
        1.0 + 10 ** (-0.8 * (m_rest - size["m0"]))
    )
    return early - size["evolution_early"] * ev, late - size["evolution_late"] * ev, sig


def ln_density(p, v, size, cosmo: Cosmology, z, m_abs, colour, ln_r_kpc):
    """ln p0(M, c, ln R | z) of the module docstring (normalised in c and ln R at fixed M)."""
    red, blue = _colour_terms(p, v, m_abs, z, colour)
    early, late, sig = size_relation(size, sel.rest_frame_m0r(p, cosmo, m_abs, colour), z)
    nu = v["t_dof"]
    s = sig * jnp.sqrt((nu - 2.0) / nu)

    def ln_t(mu):
        return student_t.logpdf((ln_r_kpc - mu) / s, nu) - jnp.log(s)

    te, tl = ln_t(early), ln_t(late)
    pe_r, pe_b = v["p_early_given_red"], v["p_early_given_blue"]
    terms = jnp.stack(
        [
            red + jnp.log(pe_r) + te,
            red + jnp.log1p(-pe_r) + tl,
            blue + jnp.log(pe_b) + te,
            blue + jnp.log1p(-pe_b) + tl,
        ]
    )
    return sel.log_schechter(p.luminosity_function, m_abs, z) + jax.nn.logsumexp(terms, axis=0)


def independent_mock_intrinsic(
    variant: str = VARIANTS[0],
    seed: int = 0,
    r_max: float = 19.8,
    cosmo: Cosmology = PLANCK18_PAPER,
    area_deg2: float | None = None,
) -> Intrinsic:
    """The population's galaxies with r < ``r_max`` at rest, as rest-frame properties at
    their redshift; every draw from one seeded generator."""
    p, v, size, merged = _params(variant, r_max)
    area = float(merged["sample"]["area_deg2"] if area_deg2 is None else area_deg2)
    if not area > 0:
        raise ConfigError(f"independent mock area_deg2 = {area!r}: must be > 0")
    rng = np.random.default_rng(seed)
    z, m_abs = draw_redshifts_and_magnitudes(merged, cosmo, area, rng)
    n = len(z)
    blue = rng.uniform(0, 1, n) < np.asarray(sel.fraction_blue(p.colours, m_abs, z))
    mean_r, rms_r = (np.asarray(a) for a in sel.red_sequence(p.colours, m_abs, z))
    mean_b, rms_b = (np.asarray(a) for a in sel.blue_cloud(p.colours, m_abs, z))
    loc, scale, delta = (np.asarray(a) for a in _skew_normal(mean_b, rms_b, v["blue_skew"]))
    u0, u1 = rng.standard_normal(n), rng.standard_normal(n)
    skewed = loc + scale * (delta * np.abs(u0) + math.sqrt(1 - delta**2) * u1)
    colour = np.where(blue, skewed, mean_r + v["red_shift_mag"] + rms_r * u1)
    p_early = np.where(blue, v["p_early_given_blue"], v["p_early_given_red"])
    early = rng.uniform(0, 1, n) < p_early
    m_rest = np.asarray(sel.rest_frame_m0r(p, cosmo, m_abs, colour))
    ln_e, ln_l, sig = (np.asarray(a) for a in size_relation(size, m_rest, z))
    nu = v["t_dof"]
    ln_r = np.where(early, ln_e, ln_l) + sig * np.sqrt((nu - 2) / nu) * rng.standard_t(nu, n)
    k_r = np.asarray(sel.k_correction(p.k_correction["r"], z, colour))
    mag_r = m_abs + np.asarray(sel.distance_modulus(cosmo, z)) + k_r
    keep = mag_r < r_max
    z, m_abs, colour, ln_r = (a[keep] for a in (z, m_abs, colour, ln_r))
    return Intrinsic(
        z=z,
        m_abs=m_abs,
        colour=colour,
        r_kpc=np.exp(ln_r),
        rz_noise=rng.standard_normal(len(z)),
        sigma_v_km_s=np.full(len(z), np.nan),
        source=f"independent mock {variant} (seed {seed}, {area:g} deg^2, r < {r_max:g})",
    )


def independent_mock(
    variant: str = VARIANTS[0],
    seed: int = 0,
    r_max: float = 19.8,
    cosmo: Cosmology = PLANCK18_PAPER,
    area_deg2: float | None = None,
    v_over_c=None,
) -> Catalogue:
    """Draw the population to r < ``r_max`` (default past the BGS limit, so that an
    injected magnification can let galaxies in) and observe it (``galaxies/observation.py``):
    at rest, or with line-of-sight velocities ``v_over_c`` (v_par / c)."""
    p, _, _, merged = _params(variant, r_max)
    intr = independent_mock_intrinsic(variant, seed, r_max, cosmo, area_deg2)
    return observe(p, merged["r_z"], intr, cosmo, v_over_c)


# ------------------------------------------------------------------ the exact score


def _observables(p, cosmo, z, mag_r, g_r, r_arcsec):
    from jaxdipole.galaxies.selection import rest_colour

    c = rest_colour(p, z, g_r)
    m_abs = mag_r - sel.distance_modulus(cosmo, z) - sel.k_correction(p.k_correction["r"], z, c)
    d_a_kpc = comoving_distance_mpc_h(cosmo, z) / (1 + z) / cosmo.h * 1e3
    return m_abs, c, jnp.log(r_arcsec * d_a_kpc / _ARCSEC_PER_RAD)


@jax.jit
def _score_shapes(p, v, size, cosmo, z, mag_r, g_r, r_arcsec):
    """-d ln p0 / d ln R + (5 / ln 10) d ln p0 / d M at fixed colour, per galaxy."""
    m_abs, c, ln_r = _observables(p, cosmo, z, mag_r, g_r, r_arcsec)

    def one(zz, mm, cc, rr):
        g = jax.grad(lambda a, b: ln_density(p, v, size, cosmo, zz, a, cc, b), argnums=(0, 1))
        d_m, d_r = g(mm, rr)
        return -d_r + 5.0 / math.log(10.0) * d_m

    return jax.vmap(one)(z, m_abs, c, ln_r)


@partial(jax.jit, static_argnames=("n_c", "n_m"))
def normalisation_slope(p, v, size, cosmo, z, m_lim, n_c: int = 600, n_m: int = 1500):
    """d ln N(kappa; z) / d kappa at kappa = 0: (5 / ln 10) int dc p(M_lim(c), c | z) /
    int dc int^{M_lim(c)} dM p(M, c | z), sizes integrated out (they integrate to 1), by
    the trapezoid rule on a colour x magnitude grid, for each z of ``z``."""
    c = jnp.linspace(-0.4, 1.8, n_c)

    def at_z(zz):
        m_lim_abs = (
            m_lim - sel.distance_modulus(cosmo, zz) - sel.k_correction(p.k_correction["r"], zz, c)
        )
        # M nodes from the bright end to each colour's limit
        t = jnp.linspace(0.0, 1.0, n_m)[:, None]
        m = -25.0 + (m_lim_abs[None, :] + 25.0) * t

        def dens(mm):
            red, blue = _colour_terms(p, v, mm, zz, c[None, :] if mm.ndim == 2 else c)
            return jnp.exp(
                sel.log_schechter(p.luminosity_function, mm, zz) + jnp.logaddexp(red, blue)
            )

        inner = jnp.trapezoid(dens(m), m, axis=0)
        edge = dens(m_lim_abs)
        return 5.0 / math.log(10.0) * jnp.trapezoid(edge, c) / jnp.trapezoid(inner, c)

    return jax.lax.map(at_z, jnp.asarray(z, dtype=float))


def true_scores(
    variant: str,
    cat: Catalogue,
    m_lim: float = BGS_BRIGHT["r_max"],
    cosmo: Cosmology = PLANCK18_PAPER,
    z_range=(0.09, 0.51),
    n_z: int = 43,
) -> np.ndarray:
    """The exact score of every galaxy of ``cat`` under the ``variant`` population with
    the flux limit ``m_lim`` (the normalisation term interpolated from ``n_z`` redshifts)."""
    p, v, size, _ = _params(variant, m_lim)
    zt = np.linspace(z_range[0], z_range[1], n_z)
    slope = np.asarray(normalisation_slope(p, v, size, cosmo, zt, m_lim))
    shapes = _score_shapes(
        p, v, size, cosmo, cat.z, cat.mag_r, cat.mag_g - cat.mag_r, cat.r_half_arcsec
    )
    return np.asarray(shapes) - np.interp(cat.z, zt, slope)
