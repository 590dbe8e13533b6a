"""The BGS-like galaxy model in JAX: counts, bias and intrinsic size scatter as
differentiable functions of the spectroscopic magnitude limit.

One model, two users: ``galaxies/mock.py`` draws the built-in catalogue from it (NumPy sampling),
and ``optimise.py`` follows nbar(z), b(z) and sigma_kappa(z) through it as the magnitude
limit changes. Every number is in ``data/bgs_mock.toml`` with its source:
- the 0.1r-band luminosity function (Loveday et al. 2012 form, evolution P, Q);
- the GAMA colour-magnitude model of Smith et al. (2017): a red sequence and a blue cloud
  in 0.1(g - r), Gaussian at each (M, z), with a blue fraction f_blue(M, z);
- the Smith et al. (2017) colour-dependent K-corrections (r and g), interpolated linearly
  in rest colour between the tabulated colour bins, as their own code does;
- sizes: red galaxies follow the cosmoDC2 bulge size relation, blue ones the disk
  relation (Zhang & Yang 2017 form), each log-normal;
- b/b* = 0.85 + 0.15 L/L* (Norberg et al. 2001).

Magnitudes: absolute M are 0.1r, M - 5 log10 h; apparent r = M + DM(z) + K_r(z, colour).
The selection r < m_lim is a logistic step of width ``STEP_MAG`` so that counts are smooth
in m_lim. The bias this adds is second order in the width, (pi^2/6) STEP_MAG^2 N''/N:
3e-4 of the counts where they grow like 10^(0.6 m), 4e-3 in the steep last bin at a bright
limit (tests/galaxies/test_selection.py checks it against a hard-step quadrature).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole._pytree import pytree_dataclass
from jaxdipole._stored import stored_jit
from jaxdipole.constants import HUBBLE_DISTANCE_MPC_H
from jaxdipole.cosmology import Cosmology, comoving_distance_mpc_h, efunc, shell_volume_mpc3_h3
from jaxdipole.errors import ConfigError

STEP_MAG = 0.01  # width of the smoothed r < m_lim step, mag
LN10 = math.log(10.0)


@pytree_dataclass
class GalaxyModel:
    """The galaxy model's parameters (data/bgs_mock.toml) as float64 arrays, one field per
    section of the file; each section maps the file's parameter names to arrays (every leaf
    differentiable)."""

    luminosity_function: dict
    k_correction: dict
    colours: dict
    sizes: dict
    velocity_dispersion: dict
    bias: dict
    r_z: dict
    sample: dict


@pytree_dataclass
class BinStatistics:
    """The galaxy model per redshift bin for r < m_lim, each [n_bins]: counts per deg^2,
    number density (h/Mpc)^3, mean Norberg bias factor b/b*, intrinsic size scatter
    sigma_kappa,intrinsic and the red fraction (all count-weighted)."""

    counts_per_deg2: jax.Array
    nbar_h3_mpc3: jax.Array
    bias_factor: jax.Array
    sigma_kappa_intrinsic: jax.Array
    red_fraction: jax.Array


def model_arrays(params: dict) -> GalaxyModel:
    """The TOML parameters as a :class:`GalaxyModel` of float64 arrays."""
    fields = {f.name for f in dataclasses.fields(GalaxyModel)}
    if set(params) != fields:
        raise ConfigError(
            f"galaxy model parameters: sections {sorted(params)}, expected {sorted(fields)}"
        )
    arrays = jax.tree_util.tree_map(
        lambda v: jnp.asarray(v, dtype=jnp.float64),
        dict(params),
        is_leaf=lambda v: isinstance(v, list),
    )
    return GalaxyModel(**arrays)


# ------------------------------------------------------------------ magnitudes


def k_correction(table, z, colour):
    """Smith et al. (2017) K-correction to the 0.1 band at rest colour 0.1(g - r).

    ``table`` rows: (A, B, C, D, E, median colour) per colour bin; K = A x^4 + B x^3 +
    C x^2 + D x + E, x = z - 0.1, coefficients linear in colour between the bins' medians
    (clipped outside), and continued linearly above z = 0.5 from its slope over 0.48-0.5,
    as desihub/LSS smith_kcorr.py does.
    """
    med = table[:, 5]
    c = jnp.clip(colour, med[0], med[-1])
    coef = [jnp.interp(c, med, table[:, i]) for i in range(5)]

    def poly(zz):
        x = zz - 0.1
        return coef[0] * x**4 + coef[1] * x**3 + coef[2] * x**2 + coef[3] * x + coef[4]

    slope = (poly(0.5) - poly(0.48)) / 0.02
    return jnp.where(z <= 0.5, poly(jnp.minimum(z, 0.5)), poly(0.48) + slope * (z - 0.48))


def rest_colour(p: GalaxyModel, z, g_minus_r, n_grid: int = 400):
    """Rest-frame 0.1(g - r) from observed g - r at z, inverting c + K_g(z, c) - K_r(z, c)
    (monotonic in c over the model's colours) on a grid."""
    c = jnp.linspace(-0.3, 1.5, n_grid)
    z = jnp.asarray(z)[:, None]
    obs = c + k_correction(p.k_correction["g"], z, c) - k_correction(p.k_correction["r"], z, c)
    return jax.vmap(jnp.interp)(jnp.asarray(g_minus_r), obs, jnp.broadcast_to(c, obs.shape))


def distance_modulus(cosmo: Cosmology, z):
    """5 log10(D_L / (Mpc/h)) + 25, so that m - DM = M - 5 log10 h."""
    chi = comoving_distance_mpc_h(cosmo, z)
    return 5.0 * jnp.log10(chi * (1.0 + z)) + 25.0


def dv_dz_deg2(cosmo: Cosmology, z):
    """Comoving volume per unit z per deg^2, (Mpc/h)^3."""
    chi = comoving_distance_mpc_h(cosmo, z)
    return chi**2 * HUBBLE_DISTANCE_MPC_H / efunc(cosmo, z) * (math.pi / 180.0) ** 2


def schechter(lf, m_abs, z):
    """phi(M, z) in h^3 Mpc^-3 mag^-1, with M*(z) = M* - Q (z - z_ref) and
    phi*(z) = phi* 10^(0.4 P (z - z_ref)) (Loveday et al. 2012)."""
    m_star = lf["m_star"] - lf["Q"] * (z - lf["z_ref"])
    phi_star = 10 ** lf["log10_phi_star_h3_mpc3"] * 10 ** (0.4 * lf["P"] * (z - lf["z_ref"]))
    x = 10 ** (0.4 * (m_star - m_abs))
    return 0.4 * LN10 * phi_star * x ** (lf["alpha"] + 1) * jnp.exp(-x)


def log_schechter(lf, m_abs, z):
    """ln phi(M, z), computed in logs: phi underflows in the LF's bright tail, and a log of
    a clipped phi has second derivatives of 0 x inf there (the likelihood's score is
    differentiated again in z by the optimiser)."""
    log_phi_star = (lf["log10_phi_star_h3_mpc3"] + 0.4 * lf["P"] * (z - lf["z_ref"])) * LN10
    log_x = 0.4 * LN10 * (lf["m_star"] - lf["Q"] * (z - lf["z_ref"]) - m_abs)
    return math.log(0.4 * LN10) + log_phi_star + (lf["alpha"] + 1) * log_x - jnp.exp(log_x)


def l_over_lstar(lf, m_abs, z):
    return 10 ** (0.4 * (lf["m_star"] - lf["Q"] * (z - lf["z_ref"]) - m_abs))


# ------------------------------------------------------------------ colours (Smith et al. 2017)


def _dz(z):
    return jnp.clip(z, 0.0, 0.4) - 0.1


def red_sequence(col, m_abs, z):
    """(mean, rms) of 0.1(g - r) on the red sequence."""
    up = z > 0.1
    mean = (
        col["red_mean"][0]
        + col["red_mean"][1] * (m_abs + 20)
        + jnp.where(up, col["red_mean"][2] * _dz(z), 0.0)
    )
    x = z - 0.1
    rms = (
        col["red_rms"][0]
        + col["red_rms"][1] * (m_abs + 20)
        + jnp.where(up, (col["red_rms"][2] + col["red_rms"][3] * x) * x, 0.0)
    )
    return mean, rms


def blue_cloud(col, m_abs, z):
    """(mean, rms) of 0.1(g - r) in the blue cloud (a smooth maximum of two lines in M)."""
    up = z > 0.1
    bright = col["blue_mean_bright"][0] + col["blue_mean_bright"][1] * (m_abs + 20)
    faint = col["blue_mean_faint"][0] + col["blue_mean_faint"][1] * (m_abs + 16)
    mean = jnp.logaddexp(9 * LN10 * bright, 9 * LN10 * faint) / (9 * LN10)
    mean = mean + jnp.where(up, col["blue_mean_z"] * _dz(z), 0.0)
    rms = jnp.clip(col["blue_rms"][0] + col["blue_rms"][1] * (m_abs + 20), 0.0, col["blue_rms"][2])
    rms = rms + jnp.where(up, col["blue_rms"][3] * (z - 0.1), 0.0)
    return mean, rms


def fraction_blue(col, m_abs, z):
    fb = col["f_blue"][0] * m_abs + jnp.clip(
        col["f_blue"][1] + (col["f_blue"][2] + col["f_blue"][3] * (z - 0.1)) * (z - 0.1),
        col["f_blue"][4],
        col["f_blue"][5],
    )
    skibba = col["f_blue_skibba"][0] + col["f_blue_skibba"][1] * (m_abs + 20)
    return jnp.clip(jnp.maximum(fb, skibba), 0.0, 1.0)


# ------------------------------------------------------------------ selected population on a grid


def _hermite(n_u):
    u, w = np.polynomial.hermite_e.hermegauss(n_u)
    return jnp.asarray(u), jnp.asarray(w / w.sum())


def selected_density(p, cosmo: Cosmology, z, m_abs, m_lim, n_u: int = 24):
    """n(M, z, population) of galaxies with r < m_lim, h^3 Mpc^-3 mag^-1.

    z: [n_z]; m_abs: [n_m]; returns (red, blue) each [n_z, n_m]: phi(M, z) times the
    population's fraction times the probability over its colour Gaussian (Gauss-Hermite,
    ``n_u`` nodes) that K_r(z, colour) keeps r below the limit.
    """
    u, w = _hermite(n_u)
    zz, mm = z[:, None, None], m_abs[None, :, None]
    dm = distance_modulus(cosmo, z)[:, None, None]
    phi = schechter(p.luminosity_function, m_abs[None, :], z[:, None])
    fb = fraction_blue(p.colours, m_abs[None, :], z[:, None])
    out = []
    for pop, frac in ((red_sequence, 1.0 - fb), (blue_cloud, fb)):
        mean, rms = pop(p.colours, mm, zz)
        colour = mean + rms * u
        r = mm + dm + k_correction(p.k_correction["r"], zz, colour)
        keep = jnp.sum(w * jax.nn.sigmoid((m_lim - r) / STEP_MAG), axis=-1)
        out.append(phi * frac * keep)
    return tuple(out)


def redshift_integrals(cosmo: Cosmology, z_edges, n_per_bin: int, at_z):
    """Per redshift bin, int dz dV/dz(per deg^2) of each output of ``at_z(z)`` (a tuple of
    scalars), by Gauss-Legendre with ``n_per_bin`` nodes per bin; ``at_z`` is mapped with
    lax.map, so one redshift's intermediates are in memory at a time."""
    zn, wz = _gl(jnp.asarray(z_edges, dtype=jnp.float64), n_per_bin)
    flat = zn.reshape(-1)
    values = jax.lax.map(at_z, flat)
    w = wz.reshape(-1) * dv_dz_deg2(cosmo, flat)
    return tuple(jnp.sum((w * v).reshape(zn.shape), axis=1) for v in values)


def magnitude_grid(p, n_m: int = 1600):
    s = p.sample
    return jnp.linspace(s["m_bright"], s["m_faint"], n_m)


def magnitude_nodes(p, n_m: int = 1600):
    """The absolute-magnitude grid [n_m] and its trapezoid weights [n_m]."""
    m_abs = magnitude_grid(p, n_m)
    dmag = m_abs[1] - m_abs[0]
    return m_abs, jnp.full(n_m, dmag).at[0].set(0.5 * dmag).at[-1].set(0.5 * dmag)


def population_nodes(p, cosmo: Cosmology, z, n_m: int, n_u: int):
    """The unlensed population at one redshift on the (M, colour node) grid, per population
    (red sequence with the bulge sizes, then blue cloud with the disk sizes): a tuple of
    (observed r, rest colour 0.1(g - r), median half-light radius [kpc], log-normal width
    in ln R, weight = phi x fraction x dM x Gauss-Hermite weight), arrays [n_m, n_u]."""
    u, wu = _hermite(n_u)
    m_abs, wm = magnitude_nodes(p, n_m)
    mm = m_abs[:, None]
    phi = schechter(p.luminosity_function, m_abs, z)
    fb = fraction_blue(p.colours, m_abs, z)
    dm = distance_modulus(cosmo, z)
    out = []
    for pop, frac, size in (
        (red_sequence, 1.0 - fb, p.sizes["bulge"]),
        (blue_cloud, fb, p.sizes["disk"]),
    ):
        mean, rms = pop(p.colours, mm, z)
        colour = mean + rms * u[None, :]
        r_obs = mm + dm + k_correction(p.k_correction["r"], z, colour)
        median = median_size_kpc(size, rest_frame_m0r(p, cosmo, mm, colour), z)
        weight = (phi * frac * wm)[:, None] * wu[None, :]
        out.append((r_obs, colour, median, size["scatter_dex"] * LN10, weight))
    return tuple(out)


def _gl(z_edges, n_per_bin):
    x, w = np.polynomial.legendre.leggauss(n_per_bin)
    lo, hi = z_edges[:-1, None], z_edges[1:, None]
    return 0.5 * (hi - lo) * x + 0.5 * (hi + lo), 0.5 * (hi - lo) * w  # [n_bins, n_per_bin]


@stored_jit(static_argnames=("n_per_bin", "n_m", "n_u"))
def bin_statistics(
    p, cosmo: Cosmology, z_edges, m_lim, n_per_bin: int = 8, n_m: int = 1600, n_u: int = 24
):
    """Per redshift bin, for galaxies with r < m_lim: counts per deg^2, number density
    (h/Mpc)^3, mean Norberg bias factor b/b*, and the intrinsic size scatter.

    The bias factor and the size scatter are count-weighted over (M, z, population).
    sigma_kappa,intrinsic follows the paper's cells: at each (M, z) the red/blue mixture
    of two log-normals has mean sum_i f_i R_i e^(s_i^2/2) and second moment
    sum_i f_i R_i^2 e^(2 s_i^2); its (std/mean)^2 is averaged with the counts as weights
    and square-rooted (sizes/estimators/scatter.py does the same over a catalogue's (m_r, z) cells).
    Returns a :class:`BinStatistics`.
    """
    z_edges = jnp.asarray(z_edges, dtype=jnp.float64)
    zn, wz = _gl(z_edges, n_per_bin)
    m_abs, wm = magnitude_nodes(p, n_m)
    flat = zn.reshape(-1)
    red, blue = selected_density(p, cosmo, flat, m_abs, m_lim, n_u)
    dens = red + blue
    dv = dv_dz_deg2(cosmo, flat)[:, None]
    w = (wz.reshape(-1)[:, None] * dv * wm[None, :]).reshape(zn.shape + (n_m,))
    dens_b = dens.reshape(zn.shape + (n_m,))
    counts = jnp.sum(w * dens_b, axis=(1, 2))
    vol = shell_volume_mpc3_h3(cosmo, z_edges[:-1], z_edges[1:], 1.0)
    lf = p.luminosity_function
    bias_pt = p.bias["a"] + p.bias["b"] * l_over_lstar(lf, m_abs[None, :], flat[:, None])
    # densities far out in the LF's tails underflow; 1e-100 keeps 1/dens^2 finite for autodiff
    ok = dens > 1e-100
    f_red = jnp.where(ok, red / jnp.where(ok, dens, 1.0), 0.0)
    s2 = _mixture_ratio2(p, cosmo, flat, m_abs, f_red)

    def mean_of(q):
        return jnp.sum(w * dens_b * q.reshape(dens_b.shape), axis=(1, 2)) / counts

    return BinStatistics(
        counts_per_deg2=counts,
        nbar_h3_mpc3=counts / vol,
        bias_factor=mean_of(bias_pt),
        sigma_kappa_intrinsic=jnp.sqrt(mean_of(s2)),
        red_fraction=mean_of(f_red),
    )


def median_size_kpc(size, m_rest_true_h, z):
    """Zhang & Yang (2017) median half-light radius (cosmoDC2 form), physical kpc."""
    lum = 10 ** (-0.4 * (m_rest_true_h - size["m0"]))
    r = size["gamma_kpc"] * lum ** size["alpha"] * (1 + lum) ** (size["beta"] - size["alpha"])
    return r / (1 + 1 / (1 + jnp.exp(-4 * (z - 1))))


# 2.5 log10(2 pi) + 5 log10(kpc / 10 pc in arcsec at 10 pc): mu_e = M + 5 log10 R_kpc + MU_ZERO
MU_ZERO = 2.5 * math.log10(2.0 * math.pi) + 5.0 * math.log10(100.0 * 180.0 / math.pi * 3600.0)


def surface_brightness_rest(m_rest_true_h, r_kpc):
    """Rest-frame mean surface brightness within the half-light radius, mag/arcsec^2:
    mu_e = M + 2.5 log10(2 pi R_kpc^2) + 36.57 (the luminosity L/2 spread over pi R^2)."""
    return m_rest_true_h + 5.0 * jnp.log10(r_kpc) + MU_ZERO


def log10_sigma_v_mean(vd, r_kpc, mu_e):
    """Mean log10 sigma_v [km/s] of an early-type galaxy of size R_e [kpc] and surface
    brightness mu_e on the fundamental plane (data file, [velocity_dispersion]); the
    scatter about it is vd['scatter_dex'] / vd['a']."""
    return (jnp.log10(r_kpc) - vd["b"] * mu_e - vd["c"]) / vd["a"]


def rest_frame_m0r(p, cosmo: Cosmology, m_abs, colour):
    """0.1r, h = 1 absolute magnitude -> rest-frame 0.0r in true-h units (the size model's)."""
    return m_abs + 5 * jnp.log10(cosmo.h) + k_correction(p.k_correction["r"], 0.0, colour)


def _mixture_ratio2(p, cosmo, z, m_abs, f_red):
    """(std R / mean R)^2 of the red (bulge) / blue (disk) log-normal mixture at (M, z)."""
    zz, mm = z[:, None], m_abs[None, :]
    moments = []
    for pop, size in ((red_sequence, p.sizes["bulge"]), (blue_cloud, p.sizes["disk"])):
        mean_c, _ = pop(p.colours, mm, zz)
        r_med = median_size_kpc(size, rest_frame_m0r(p, cosmo, mm, mean_c), zz)
        s = size["scatter_dex"] * LN10
        moments.append((r_med * jnp.exp(0.5 * s**2), r_med**2 * jnp.exp(2 * s**2)))
    m1 = f_red * moments[0][0] + (1 - f_red) * moments[1][0]
    m2 = f_red * moments[0][1] + (1 - f_red) * moments[1][1]
    return m2 / m1**2 - 1.0
