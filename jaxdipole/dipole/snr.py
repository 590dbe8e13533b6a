"""Signal-to-noise of the dipole, paper Eq. (sn_def), and its totals."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def snr_per_separation(xi, cov):
    """S/N(d) = |xi(d)| / sqrt(C(d, d)), paper Eq. (sn_def). Shapes [..., n_d] and [..., n_d, n_d]."""
    return jnp.abs(xi) / jnp.sqrt(jnp.diagonal(cov, axis1=-2, axis2=-1))


def snr_total(xi, cov):
    """sqrt(xi^T C^-1 xi) per bin, by a Cholesky solve (C is symmetric positive definite)."""
    chol = jnp.linalg.cholesky(cov)
    y = jax.scipy.linalg.solve_triangular(chol, xi[..., None], lower=True)[..., 0]
    return jnp.sqrt(jnp.sum(y * y, axis=-1))


def snr_combined(snr_bins):
    """All bins together, treating redshift bins as independent volumes."""
    return jnp.sqrt(jnp.sum(snr_bins**2, axis=-1))


def template_amplitude(template, signal, cov):
    """Best-fit A in signal = A template under cov, per bin: (t C^-1 s) / (t C^-1 t)."""
    ct = jnp.linalg.solve(cov, template[..., None])[..., 0]
    return jnp.sum(ct * signal, axis=-1) / jnp.sum(ct * template, axis=-1)
