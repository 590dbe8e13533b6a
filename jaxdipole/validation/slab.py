"""Slab-shaped boxes: the bin's radial extent (finite depth) and its evolution along the line
of sight (a light-cone-like slab), for the checks of docs/validation.md "Finite depth" and
"Light-cone slabs".

A periodic box of n_side^3 cells (line of sight the last axis) holds a slab of
``depth_cells`` planes; outside it every weight is zero. Plane j carries its own
coefficients, so that with delta_k the Gaussian field at the slab's centre (simulate.py),

    Delta(x) = c_b[j] delta(x) + c_f[j] IFFT[mu^2 delta_k](x)
    kappa(x) = c_k[j] IFFT[i (k_z / k^2) delta_k](x) [+ c_env[j] delta(x)]

(c_b = b D/D_c, c_f = f D/D_c, c_k = (1/(calH r) - 1) f calH D/D_c at the plane's redshift:
linear growth, bias and the dipole prefactor evolve across the bin; constant coefficients
are the bin-centre box of simulate.py cut to the slab; the optional c_env is kappa_hat's
environment term b_kappa D/D_c, docs/physics.md section 10). The estimator weighs each plane's
Delta and kappa by w[j] (zero outside the slab), so a pair counts with w_i w_j, and
normalises by the weighted pairs it counts (estimator.py's 'counted' normalisation):

    xi_hat(d) = sum_{r in d} cos(beta) C_w(r) / sum_{r in d} cos^2(beta) O_w(r_z),
    C_w(r) = sum_x w Delta(x) w kappa(x + r),   O_w(r_z) = n_side^2 sum_j w_j w_{j + r_z}.

With w_j = nbar_j r_j (number density times the distance, whose square is the light cone's
area growth), the pair weight is that of a galaxy-pair count in the cone,
nbar_Delta nbar_kappa dV, which dipole/zbins.py's bin average uses. The box must leave the
slab room: depth + d_max + w/2 <= n_side l_p, so that no pair of the slab is also counted
across the periodic boundary.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole._pytree import pytree_dataclass
from jaxdipole.cosmology import comoving_distance_mpc_h, conformal_hubble_h_mpc, growth
from jaxdipole.errors import ConfigError
from jaxdipole.ranges import is_integer
from jaxdipole.validation.estimator import SeparationBins, _sum_per_bin, lag_sums, lattice_lags
from jaxdipole.validation.simulate import Box, FieldParams, LatticePower, doppler_amplitude


@pytree_dataclass
class SlabProfile:
    """Per-plane coefficients [n_side] (module docstring): c_b, c_f, c_k and the weight w
    (zero outside the slab); noise per cell: shot variance of Delta and kappa variance
    (the cell model, zero for noise-free boxes), in the slab only; ``c_env``: kappa's
    environment coefficient per plane, or None for none."""

    c_b: jax.Array
    c_f: jax.Array
    c_k: jax.Array
    weight: jax.Array
    shot_var: jax.Array
    kappa_var: jax.Array
    c_env: jax.Array | None = None


def _check_slab(box: Box, depth_cells: int):
    if not (is_integer(depth_cells) and 1 <= depth_cells < box.n_side):
        raise ConfigError(
            f"slab depth_cells = {depth_cells!r}: must be an integer in [1, n_side = {box.n_side})"
        )
    return (np.arange(box.n_side) < depth_cells).astype(float)


def constant_profile(
    box: Box, params: FieldParams, depth_cells: int, noise: bool = True
) -> SlabProfile:
    """The bin-centre box of ``params`` cut to a slab of ``depth_cells`` planes (unit
    weights), with the cell model's noise (shot 1/(nbar l_p^3), kappa sigma_kappa^2) or none."""
    mask = _check_slab(box, depth_cells)
    lam = float(params.nbar_h3_mpc3) * box.l_p_mpc_h**3
    on = mask if noise else 0.0 * mask
    return SlabProfile(
        c_b=jnp.asarray(float(params.b) * mask),
        c_f=jnp.asarray(float(params.f) * mask),
        c_k=jnp.asarray(float(doppler_amplitude(params)) * mask),
        weight=jnp.asarray(mask),
        shot_var=jnp.asarray(on / lam),
        kappa_var=jnp.asarray(on * float(params.sigma_kappa) ** 2),
    )


def plane_redshifts(cosmo, box: Box, z_lo: float, z_hi: float) -> tuple[np.ndarray, np.ndarray]:
    """(redshifts of the planes' centres [n], of their edges [n + 1]) for the slab from
    z_lo to z_hi: as many planes of l_p as fit the bin's radial extent, centred in it."""
    r_lo, r_hi = (float(comoving_distance_mpc_h(cosmo, z)) for z in (z_lo, z_hi))
    n = int(round((r_hi - r_lo) / box.l_p_mpc_h))
    r_edges = 0.5 * (r_lo + r_hi) + box.l_p_mpc_h * (np.arange(n + 1) - 0.5 * n)
    z_tab = np.linspace(max(z_lo - 0.1, 0.0), z_hi + 0.1, 4001)
    r_tab = np.asarray(comoving_distance_mpc_h(cosmo, jnp.asarray(z_tab)))
    r_mid = 0.5 * (r_edges[1:] + r_edges[:-1])
    return np.interp(r_mid, r_tab, z_tab), np.interp(r_edges, r_tab, z_tab)


def lightcone_profile(
    cosmo, box: Box, z_planes, b_planes, nbar_planes, z_centre: float
) -> SlabProfile:
    """Coefficients evolving across the planes at ``z_planes`` (b and nbar given per plane),
    relative to the field at ``z_centre``; weights nbar r; noise-free."""
    z = jnp.asarray(z_planes, dtype=float)
    d, f = growth(cosmo, z)
    d_c, _ = growth(cosmo, jnp.asarray(z_centre))
    g = np.asarray(d / d_c)
    r = np.asarray(comoving_distance_mpc_h(cosmo, z))
    f = np.asarray(f)
    planes = FieldParams(
        b=jnp.asarray(b_planes),
        f=jnp.asarray(f),
        calH_h_mpc=conformal_hubble_h_mpc(cosmo, z),
        r_mpc_h=jnp.asarray(r),
        sigma_kappa=jnp.zeros_like(z),
        nbar_h3_mpc3=jnp.asarray(nbar_planes, dtype=float),
    )
    amp = np.asarray(doppler_amplitude(planes))
    n = len(z_planes)
    mask = _check_slab(box, n)
    pad = lambda a: jnp.asarray(np.concatenate([np.asarray(a, float), np.zeros(box.n_side - n)]))  # noqa: E731
    zero = jnp.zeros(box.n_side)
    return SlabProfile(
        c_b=pad(np.asarray(b_planes) * g),
        c_f=pad(f * g),
        c_k=pad(amp * g),
        weight=pad(np.asarray(nbar_planes) * r) * jnp.asarray(mask),
        shot_var=zero,
        kappa_var=zero,
    )


def slab_norm(box: Box, bins: SeparationBins, weight) -> jax.Array:
    """1 / sum_{r in bin} cos^2(beta) O_w(r_z) per separation bin [n_d] (module docstring)."""
    w = np.asarray(weight, dtype=float)
    planes = np.flatnonzero(w)
    extent = (planes[-1] - planes[0] + 1) * box.l_p_mpc_h
    reach = float(np.asarray(bins.d_mpc_h)[-1]) + 0.5 * bins.width_mpc_h
    if extent + reach > box.size_mpc_h:
        raise ConfigError(
            f"slab of {extent:g} Mpc/h with separations to {reach:g} Mpc/h: needs a box of at "
            f"least {extent + reach:g} Mpc/h along the line of sight (n_side l_p = {box.size_mpc_h:g})"
        )
    lags = np.rint(np.broadcast_to(lattice_lags(box)[2], box.shape).ravel() / box.l_p_mpc_h)
    o_of_lag = np.array(
        [np.dot(w, np.roll(w, -int(m))) for m in range(-box.n_side // 2, box.n_side // 2)]
    )
    o = o_of_lag[lags[np.asarray(bins.lag_index)].astype(int) + box.n_side // 2] * box.n_side**2
    return 1.0 / _sum_per_bin(jnp.asarray(np.asarray(bins.lag_cos_beta) ** 2 * o), bins)


def slab_fields(key, box: Box, lp: LatticePower, profile: SlabProfile):
    """(w Delta, w kappa) [n, n, n] of one realisation, noise included (module docstring)."""
    k_field, k_shot, k_kappa = jax.random.split(key, 3)
    white = jax.random.normal(k_field, box.shape)
    delta_k = jnp.fft.rfftn(white) * jnp.sqrt(lp.p_mpc3_h3 / box.l_p_mpc_h**3)
    delta = jnp.fft.irfftn(delta_k, s=box.shape)
    rsd = jnp.fft.irfftn(lp.mu2 * delta_k, s=box.shape)
    vel = jnp.fft.irfftn(1j * lp.kz_over_k2 * delta_k, s=box.shape)
    shot = jnp.sqrt(profile.shot_var) * jax.random.normal(k_shot, box.shape)
    noise = jnp.sqrt(profile.kappa_var) * jax.random.normal(k_kappa, box.shape)
    big_delta = profile.c_b * delta + profile.c_f * rsd + shot
    kappa = profile.c_k * vel + noise
    if profile.c_env is not None:
        kappa = kappa + profile.c_env * delta
    return profile.weight * big_delta, profile.weight * kappa


def slab_estimator(key, box: Box, lp: LatticePower, profiles, bins: SeparationBins, norms):
    """xi_hat [len(profiles), n_d] of one realisation for each profile (same fields: the
    profiles share the key), ``norms`` [len(profiles), n_d] from :func:`slab_norm`."""
    out = []
    for profile, norm in zip(profiles, norms):
        dw, kw = slab_fields(key, box, lp, profile)
        c = lag_sums(dw, kw).ravel()[bins.lag_index]
        out.append(_sum_per_bin(bins.lag_cos_beta * c, bins) * norm)
    return jnp.stack(out)


def run_slabs(seed: int, n_real: int, box: Box, lp, profiles, bins, chunk: int = 50) -> np.ndarray:
    """xi_hat [n_real, len(profiles), n_d]; realisation i from key fold_in(seed, i), so the
    result does not depend on ``chunk``."""
    norms = jnp.stack([slab_norm(box, bins, p.weight) for p in profiles])
    body = jax.jit(
        lambda keys: jax.lax.map(lambda k: slab_estimator(k, box, lp, profiles, bins, norms), keys)
    )
    out = []
    for start in range(0, n_real, chunk):
        idx = jnp.arange(start, min(start + chunk, n_real))
        keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.PRNGKey(seed), i))(idx)
        out.append(np.asarray(body(keys)))
    return np.concatenate(out)
