"""Same-sample clustering: the Kaiser multipoles of the Delta auto-correlation, their
Gaussian covariance, and their cross-covariance with the dipole.

Flat sky, linear theory, P_DD(k, mu) = (b + f mu^2)^2 P_m(k) + 1/nbar. With <.>_mu the
average over mu in [-1, 1], L_l the Legendre polynomials and l, l' in {0, 2, 4}:

    xi_l(d) = i^l (2l + 1) <(b + f mu^2)^2 L_l> I_l(d),     I_l = (1/(2 pi^2)) int dk k^2 P_m j_l(kd)

(the Kaiser 1987 / Hamilton 1992 multipoles: xi_0 = (b^2 + 2bf/3 + f^2/5) I_0,
xi_2 = -(4bf/3 + 4f^2/7) I_2, xi_4 = (8 f^2/35) I_4). Writing every estimator as a
weighted sum over Fourier modes (xi_hat_l: weight (2l+1) i^l j_l(kd) L_l(mu) on |Delta_k|^2/V;
the dipole: 3 i j1(kd) mu on Delta_k^* kappa_k/V) and taking Gaussian 4-point functions:

    Cov[xi_l, xi_l'] = (i^(l+l') (2l+1)(2l'+1) / (pi^2 V)) int dk k^2 j_l j_l'
                        [<L_l L_l' (b+f mu^2)^4> P^2 + (2/nbar) <L_l L_l' (b+f mu^2)^2> P]
                       + delta_ll' (2l + 1) / (2 pi V nbar^2 d^2 w) delta_dd'
    Cov[xi_l, xi_dip] = (3 (2l+1) i^l A / (pi^2 V)) int dk k j_l(kd) j1(kd')
                        [<L_l mu^2 (b+f mu^2)^3> P^2 + (1/nbar) <L_l mu^2 (b+f mu^2)> P]

with A = (1 - 1/(calH r)) f calH (signal.py) and w the separation-shell width (l_p, as for
Xi_3). The cross-covariance does NOT vanish: it pairs one Delta-Delta and one Delta-kappa
power, P_DD P_Dk, and both the odd weight of the dipole and P_Dk ~ i mu are odd in mu, so
their product is even. It is small when kappa noise dominates (its size relative to the
blocks is the Delta-kappa correlation coefficient per mode); fisher/matrix.py keeps it.
The mu averages are polynomials in b and f, done exactly by Gauss-Legendre in mu.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole._pytree import pytree_dataclass, static_field
from jaxdipole.dipole.kernels import ForecastKernels
from jaxdipole.dipole.quadrature import spherical_jl

ELLS = (0, 2, 4)
_MU, _MU_W = np.polynomial.legendre.leggauss(16)  # exact for polynomials of degree <= 31
_MU_W = _MU_W / 2.0  # <.>_mu = (1/2) int_{-1}^{1}


def _legendre(ell: int, mu):
    if ell == 0:
        return np.ones_like(mu)
    if ell == 2:
        return 0.5 * (3 * mu**2 - 1)
    if ell == 4:
        return (35 * mu**4 - 30 * mu**2 + 3) / 8.0
    raise ValueError(f"multipole {ell}: only 0, 2, 4")


_L = np.stack([_legendre(ell, _MU) for ell in ELLS])  # [3, n_mu]
_PHASE = np.array([(-1) ** (ell // 2) for ell in ELLS], dtype=float)  # i^l for even l


@pytree_dataclass
class ClusteringIntegrals:
    """The k-integrals of the multipoles per bin (cosmology only, no survey number).

    i_xi [n_bins, 3, n_d]              (1/(2 pi^2)) int dk k^2 P j_l(kd)
    i_pp [n_bins, 3, 3, n_d, n_d]      int dk k^2 P^2 j_l j_l'
    i_p  [n_bins, 3, 3, n_d, n_d]      int dk k^2 P j_l j_l'  (with its UV tail on the diagonal)
    x_pp [n_bins, 3, n_d, n_d]         int dk k P^2 j_l(kd) j1(kd')
    x_p  [n_bins, 3, n_d, n_d]         int dk k P j_l(kd) j1(kd')
    """

    i_xi: jax.Array
    i_pp: jax.Array
    i_p: jax.Array
    x_pp: jax.Array
    x_p: jax.Array
    shell_width_mpc_h: float | None = static_field(default=None)


def jl_tables(k_h_mpc, d_mpc_h):
    """j_l(k d) for l = 0, 2, 4: [3, n_d, n_k] (an explicit input, cosmology-free)."""
    x = jnp.asarray(d_mpc_h, dtype=float)[:, None] * jnp.asarray(k_h_mpc, dtype=float)[None, :]
    return jnp.stack([spherical_jl(ell, x) for ell in ELLS])


def integrate_clustering(kern: ForecastKernels, jl) -> ClusteringIntegrals:
    """The multipole integrals for the kernels' P_m and k-grid; ``jl`` from :func:`jl_tables`.

    Past k_max the diagonal of j_l j_l' averages to (-1)^((l - l')/2) / (2 k^2 d^2) (as j1 j1
    in kernels.py); that tail is added to i_p and i_pp. j_l j1 has no such diagonal part.
    """
    k, w, p = kern.kgrid.k_h_mpc, kern.kgrid.w, kern.p_mpc3_h3
    wt, pt = kern.kgrid.w_tail, kern.p_tail_mpc3_h3
    d = kern.d_mpc_h
    i_xi = jnp.einsum("k,bk,ldk->bld", w * k**2, p, jl) / (2 * np.pi**2)
    sign = jnp.asarray(np.outer(_PHASE, _PHASE))  # (-1)^((l - l')/2) = i^l i^l' for even l

    def ll(g, g_tail):
        body = jnp.einsum("ldk,bk,mek->blmde", jl, w * k**2 * g, jl)
        tail = jnp.sum(wt * g_tail, axis=-1)  # int dk k^2 g / (2 k^2 d^2) -> sum w g / (2 d^2)
        return body + tail[:, None, None, None, None] * sign[None, :, :, None, None] * jnp.diag(
            0.5 / d**2
        )

    j1 = kern.j1
    return ClusteringIntegrals(
        i_xi=i_xi,
        i_pp=ll(p**2, pt**2),
        i_p=ll(p, pt),
        x_pp=jnp.einsum("ldk,bk,ek->blde", jl, w * k * p**2, j1),
        x_p=jnp.einsum("ldk,bk,ek->blde", jl, w * k * p, j1),
        shell_width_mpc_h=kern.shell_width_mpc_h,
    )


def _mu_avg(poly):
    """<poly(mu)>_mu by Gauss-Legendre; ``poly`` evaluated on the nodes, last axis."""
    return jnp.sum(poly * _MU_W, axis=-1)


def multipoles(b, f, ci: ClusteringIntegrals):
    """xi_0, xi_2, xi_4 per bin: [n_bins, 3, n_d]; b and f [n_bins]."""
    kaiser2 = (b[:, None] + f[:, None] * _MU**2) ** 2  # [n_bins, n_mu]
    coef = jnp.asarray((2 * np.array(ELLS) + 1) * _PHASE) * _mu_avg(
        kaiser2[:, None, :] * _L[None]
    )  # [n_bins, 3]
    return coef[:, :, None] * ci.i_xi


def multipole_covariance(b, f, nbar, vol, d, width, ci: ClusteringIntegrals):
    """Cov[xi_l(d), xi_l'(d')]: [n_bins, 3, 3, n_d, n_d] (module docstring)."""
    kai = b[:, None] + f[:, None] * _MU**2  # [n_bins, n_mu]
    ll = _L[:, None, :] * _L[None, :, :]  # [3, 3, n_mu]
    m4 = _mu_avg(ll[None] * kai[:, None, None, :] ** 4)
    m2 = _mu_avg(ll[None] * kai[:, None, None, :] ** 2)
    ells = np.array(ELLS)
    pref = np.outer(_PHASE, _PHASE) * np.outer(2 * ells + 1, 2 * ells + 1) / np.pi**2  # [3, 3]
    cont = (pref[None] / vol[:, None, None])[..., None, None] * (
        m4[..., None, None] * ci.i_pp
        + (2.0 / nbar)[:, None, None, None, None] * m2[..., None, None] * ci.i_p
    )
    shot = (2 * ells + 1)[None, :, None] / (
        2 * np.pi * vol[:, None, None] * nbar[:, None, None] ** 2 * d**2 * width
    )
    eye3 = jnp.eye(3)[None, :, :, None, None]
    return cont + eye3 * (shot[:, :, None, :, None] * jnp.eye(d.shape[0])[None, None, None])


def cross_covariance(b, f, nbar, vol, amp, ci: ClusteringIntegrals):
    """Cov[xi_l(d), xi_dip(d')]: [n_bins, 3, n_d, n_d]; ``amp`` = (1 - 1/(calH r)) f calH."""
    kai = b[:, None] + f[:, None] * _MU**2
    c3 = _mu_avg(_L[None] * (_MU**2 * kai**3)[:, None, :])  # [n_bins, 3]
    c1 = _mu_avg(_L[None] * (_MU**2 * kai)[:, None, :])
    ells = np.array(ELLS)
    pref = 3 * (2 * ells + 1) * _PHASE / np.pi**2  # [3]
    scale = pref[None] * (amp / vol)[:, None]  # [n_bins, 3]
    return scale[..., None, None] * (
        c3[..., None, None] * ci.x_pp
        + (1.0 / nbar)[:, None, None, None] * c1[..., None, None] * ci.x_p
    )
