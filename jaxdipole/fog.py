"""Fingers of god: the damping of the Delta field by small-scale random velocities.

A galaxy's redshift-space position is displaced along the line of sight by u = v_par /
(a H) with a one-dimensional dispersion sigma_v (in Mpc/h, a survey input). Averaged over
that distribution a Fourier mode of Delta is multiplied by its characteristic function
G(x), x = k mu sigma_v (docs/physics.md section 6):

    'gaussian'    G = exp(-x^2 / 2)        (Gaussian displacements)
    'lorentzian'  G = 1 / (1 + x^2 / 2)    (exponential displacements, the pairwise
                                            Lorentzian 1/(1 + x^2/2)^2 in P_DD)

P_DD carries G^2, the Delta-kappa cross power G, the kappa auto power none (kappa is the
Doppler convergence at the galaxy, its estimator is a local size, not a position).
sigma_v = 0 is linear theory exactly.

mu-averages of G^p times polynomials in mu are done on fixed nodes: Gauss-Legendre on
panels of mu in [0, 1] with edges 0, 1e-5, 1e-4, 1e-3, 0.003, 0.01, 0.03, 0.1, 0.3, 1, so that a damping
as narrow as 1/(k sigma_v) ~ 1e-5 in mu is resolved and every polynomial of degree <= 23
is integrated exactly (sigma_v = 0 reproduces the Kaiser averages to rounding).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxdipole.errors import ConfigError

FOG_MODELS = ("gaussian", "lorentzian")

_EDGES = np.array([0.0, 1e-5, 1e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0])
_X, _W = np.polynomial.legendre.leggauss(12)
MU_NODES = np.concatenate(
    [0.5 * (hi - lo) * (_X + 1) + lo for lo, hi in zip(_EDGES[:-1], _EDGES[1:])]
)
MU_WEIGHTS = np.concatenate([0.5 * (hi - lo) * _W for lo, hi in zip(_EDGES[:-1], _EDGES[1:])])


def check_fog(fog: str) -> None:
    if fog not in FOG_MODELS:
        raise ConfigError(f"fingers-of-god model {fog!r}: must be one of {', '.join(FOG_MODELS)}")


def damping(x, fog: str = "gaussian"):
    """G(x), x = k mu sigma_v: the factor on one Delta mode (module docstring)."""
    check_fog(fog)
    if fog == "gaussian":
        return jnp.exp(-0.5 * x * x)
    return 1.0 / (1.0 + 0.5 * x * x)


def mu_weights(k_h_mpc, sigma_v_mpc_h, fog: str, power: int):
    """Weights W[..., n_mu] with <g(mu) G^power(k mu sigma_v)>_mu = sum W g(MU_NODES).

    <.>_mu is the average over mu in [-1, 1]; the integrands here are even in mu, so it is
    the integral over [0, 1]. ``k_h_mpc`` [...], ``sigma_v_mpc_h`` a scalar (traced or not).
    """
    k = jnp.asarray(k_h_mpc, dtype=float)[..., None]
    g = damping(k * MU_NODES * sigma_v_mpc_h, fog) ** power
    return g * MU_WEIGHTS
