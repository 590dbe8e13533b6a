"""Finite depth: the pairs a redshift bin of radial extent L loses (docs/physics.md section 9).

A bin is a shell between r(z_lo) and r(z_hi), L = r(z_hi) - r(z_lo) deep (230-280 Mpc/h for
the default bins). Over a slab of that depth and a wide footprint, a separation s with
radial component s mu fits inside the bin for a fraction

    W(s mu) = (1 - |s mu| / L)_+        (the pair-count window of the bin's radial extent)

of the positions, so an estimator counts fewer pairs along the line of sight, where the
dipole lives. The estimator normalised by the pairs it counts (the 'counted' estimator,
sum Delta kappa mu / sum mu^2) then measures, for xi(d, mu) = xi_1 L1(mu) + xi_3 L3(mu),

    E[xi_hat] = xi_1 + xi_3 <mu L3 W> / <mu^2 W>                        (octupole leakage)

and its shot-noise term (each pair independent, Xi_3) grows by exactly 1 / wbar(x),
wbar(x) = 3 <mu^2 W>, x = d / L. The other covariance terms are scaled in the aligned-pair
approximation, in which the two pairs of a covariance element point the same way, so the
window of the pair of pairs is that of the longer separation:

    C(d, d') -> C(d, d') wbar(max(x, x')) / (wbar(x) wbar(x')).

That is exact for Xi_3, and measured against slab-shaped simulation boxes for the others
(docs/validation.md "Finite depth": it overstates the variance excess where the
correlations span the shell, so the S/N it gives is a lower bound there).

With contiguous shells x is the shell's pair-weighted <s^3> / (<s^2> L), which makes wbar
exact over the shell (it is linear in s); the leakage uses the same x.
"""

from __future__ import annotations

import jax.numpy as jnp

DEPTHS = ("slab", "infinite")


def _u(x):
    """The largest |mu| a separation of x = d / L still fits at: min(1, 1 / x)."""
    return jnp.minimum(1.0, 1.0 / jnp.maximum(x, 1e-300))


def pair_window(x):
    """wbar(x) = 3 int_0^1 mu^2 (1 - x mu)_+ dmu: the counted pairs' sum of mu^2 relative to
    an unbounded volume (1 at x = 0; 1 - 3x/4 for x <= 1; 1/(4 x^3) beyond)."""
    u = _u(x)
    return 3.0 * (u**3 / 3.0 - x * u**4 / 4.0)


def octupole_leakage(x):
    """<mu L3(mu) W> / <mu^2 W>: the share of the octupole xi_3 in the counted estimator
    (-x / (8 - 6x) for x <= 1)."""
    u = _u(x)
    num = 0.5 * (u**5 - u**3 - x * (5.0 * u**6 / 6.0 - 3.0 * u**4 / 4.0))
    return num / (u**3 / 3.0 - x * u**4 / 4.0)


def effective_separation(d_mpc_h, width_mpc_h, contiguous: bool):
    """<s^3> / <s^2> over each separation shell [d - w/2, d + w/2] (weight s^2) for
    contiguous shells, d itself in the paper's convention (Mpc/h)."""
    d = jnp.asarray(d_mpc_h, dtype=float)
    if not contiguous:
        return d
    lo, hi = d - 0.5 * width_mpc_h, d + 0.5 * width_mpc_h
    return 0.75 * (hi**4 - lo**4) / (hi**3 - lo**3)


def aligned_pair_factor(kept):
    """kept_max(i, j) / (kept_i kept_j) for ``kept`` [..., n_d], the share of pairs kept at
    increasing separations: [..., n_d, n_d], the aligned-pair window of a covariance
    element (module docstring; dipole/zbins.py per sub-shell)."""
    i = jnp.arange(kept.shape[-1])
    k_max = kept[..., jnp.maximum(i[:, None], i[None, :])]
    return k_max / (kept[..., :, None] * kept[..., None, :])


def covariance_factor(x):
    """wbar(max(x_i, x_j)) / (wbar(x_i) wbar(x_j)) for x [..., n_d] increasing along the
    last axis (the separations are): [..., n_d, n_d]."""
    return aligned_pair_factor(pair_window(x))


def covariance_window(integ):
    """The window factor [n_bins, n_d, n_d] every covariance term is multiplied by, or None:
    the aligned-pair factor of the footprint's measured pair-count window where the
    integrals carry one (``integ.pair_window``, option footprint: sky/window.py), else
    the slab's for depth 'slab'; None for depth 'infinite'."""
    if integ.pair_window is not None:
        return aligned_pair_factor(integ.pair_window)
    if integ.depth == "slab":
        return covariance_factor(integ.d_eff_mpc_h[None, :] / integ.depth_mpc_h[:, None])
    return None
