"""Same-sample clustering: the Kaiser multipoles of the Delta auto-correlation, their
Gaussian covariance, and their cross-covariance with the dipole.

Flat sky. In linear theory P_DD(k, mu) = (b + f mu^2)^2 P_m(k) + 1/nbar; with the spectra
and fingers of god of spectra.py and fog.py, P_DD = G^2 (b^2 P_dd + 2 b f mu^2 P_dt +
f^2 mu^4 P_tt) + 1/nbar and P_Dk ~ G (b P_dt + f mu^2 P_tt), and every (b + f mu^2)^n P^m
below becomes a sum over those terms, each with its own k-dependent mu-average (the
integrals below carry them; docs/physics.md section 6). With <.>_mu the average over mu in
[-1, 1], L_l the Legendre polynomials and l, l' in {0, 2, 4}, in linear theory:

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
Xi_3, in the paper's convention; else the contiguous shells' width, over which j_l is then
averaged too). The cross-covariance does NOT vanish: it pairs one Delta-Delta and one Delta-kappa
power, P_DD P_Dk, and both the odd weight of the dipole and P_Dk ~ i mu are odd in mu, so
their product is even. It is small when kappa noise dominates (its size relative to the
blocks is the Delta-kappa correlation coefficient per mode); fisher/matrix.py keeps it.
The mu averages are done on the nodes of fog.py (exact for the polynomials of linear theory).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole._pytree import pytree_dataclass, static_field
from jaxdipole._stored import stored_jit
from jaxdipole.dipole.kernels import ForecastKernels
from jaxdipole.dipole.quadrature import jl_table, on_grid, shell_measure
from jaxdipole.fog import MU_NODES, mu_weights

ELLS = (0, 2, 4)
_MU = MU_NODES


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
# P_DD / G^2 = sum_a c_a mu^(2 j_a) S_a: (b^2, P_dd), (2 b f mu^2, P_dt), (f^2 mu^4, P_tt);
# P_Dk / (G A mu / k) = sum_c e_c mu^(2 j_c) T_c: (b, P_dt), (f mu^2, P_tt).
_DD_J, _DD_S = (0, 1, 2), (0, 1, 2)
_DK_J, _DK_S = (0, 1), (1, 2)
_PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))  # P_DD^2 terms a <= a'


@pytree_dataclass
class ClusteringIntegrals:
    """The k-integrals of the multipoles per bin (cosmology only, no survey number), one
    per term of P_DD and P_Dk (module docstring), the mu-average inside:

    i_xi [n_bins, 3(a), 3(l), n_d]          (1/(2 pi^2)) int dk k^2 S_a <G^2 mu^2j_a L_l> j_l
    i_pp [n_bins, 6(aa'), 3, 3, n_d, n_d]   int dk k^2 S_a S_a' <G^4 mu^2(j_a+j_a') L_l L_l'> j_l j_l'
    i_p  [n_bins, 3(a), 3, 3, n_d, n_d]     int dk k^2 S_a <G^2 mu^2j_a L_l L_l'> j_l j_l'
                                            (the UV tail on the diagonal, paper shells only)
    x_pp [n_bins, 3(a), 2(c), 3, n_d, n_d]  int dk k S_a T_c <G^3 mu^(2(j_a+j_c)+2) L_l> j_l j1
    x_p  [n_bins, 2(c), 3, n_d, n_d]        int dk k T_c <G mu^(2 j_c + 2) L_l> j_l j1
    """

    i_xi: jax.Array
    i_pp: jax.Array
    i_p: jax.Array
    x_pp: jax.Array
    x_p: jax.Array
    shell_width_mpc_h: float | None = static_field(default=None)


@stored_jit(static_argnames=("shell_width_mpc_h",))
def jl_tables(k_h_mpc, d_mpc_h, shell_width_mpc_h=None):
    """j_l(k d) for l = 0, 2, 4: [3, n_d, n_k] (an explicit input, cosmology-free); with
    ``shell_width_mpc_h``, averaged over the separation shells as j1 is (quadrature.py)."""
    return jnp.stack([jl_table(ell, k_h_mpc, d_mpc_h, shell_width_mpc_h) for ell in ELLS])


def _poly(w, js_plus, ll):
    """sum_mu w[..., mu] mu^(2 j) ll[..., mu] for each j in ``js_plus``: [len, ..., n_k]."""
    return jnp.stack([jnp.einsum("km,...m->...k", w, ll * _MU ** (2 * j)) for j in js_plus])


def _clustering_integrands(kern: ForecastKernels, k, s):
    """The integrands of :class:`ClusteringIntegrals` (without the k powers) on nodes k."""
    sig = kern.fog_sigma_v_mpc_h
    w1, w2, w3, w4 = (mu_weights(k, sig, kern.fog, p) for p in (1, 2, 3, 4))
    ll = _L[:, None, :] * _L[None, :, :]  # [3, 3, n_mu]
    xi = jnp.stack(
        [s[:, _DD_S[a], None, :] * _poly(w2, (_DD_J[a],), _L)[0][None] for a in range(3)], axis=1
    )  # [n_bins, 3, 3, n_k]
    pp = jnp.stack(
        [
            (s[:, _DD_S[a]] * s[:, _DD_S[c]])[:, None, None, :]
            * _poly(w4, (_DD_J[a] + _DD_J[c],), ll)[0][None]
            for a, c in _PAIRS
        ],
        axis=1,
    )  # [n_bins, 6, 3, 3, n_k]
    p = jnp.stack(
        [s[:, _DD_S[a], None, None, :] * _poly(w2, (_DD_J[a],), ll)[0][None] for a in range(3)],
        axis=1,
    )
    xpp = jnp.stack(
        [
            jnp.stack(
                [
                    (s[:, _DD_S[a]] * s[:, _DK_S[c]])[:, None, :]
                    * _poly(w3, (_DD_J[a] + _DK_J[c] + 1,), _L)[0][None]
                    for c in range(2)
                ],
                axis=1,
            )
            for a in range(3)
        ],
        axis=1,
    )  # [n_bins, 3, 2, 3, n_k]
    xp = jnp.stack(
        [s[:, _DK_S[c], None, :] * _poly(w1, (_DK_J[c] + 1,), _L)[0][None] for c in range(2)],
        axis=1,
    )  # [n_bins, 2, 3, n_k]
    return xi, pp, p, xpp, xp


def integrate_clustering(kern: ForecastKernels, jl) -> ClusteringIntegrals:
    """The multipole integrals for the kernels' spectra and k-grid; ``jl`` from :func:`jl_tables`
    with the kernels' shell width.

    Past k_max the diagonal of j_l j_l' averages to (-1)^((l - l')/2) / (2 k^2 d^2) (as j1 j1
    in kernels.py); that tail is added to i_p and i_pp in the paper's convention (with
    shell-averaged kernels it falls faster and is dropped). j_l j1 has no diagonal part.
    """
    k, w = kern.kgrid.k_h_mpc, kern.kgrid.w
    d = kern.d_mpc_h
    xi, pp, p, xpp, xp = _clustering_integrands(kern, k, on_grid(kern.kgrid, kern.spectra_mpc3_h3))
    i_xi = jnp.einsum("k,...lk,ldk->...ld", w * k**2, xi, jl) / (2 * np.pi**2)
    sign = jnp.asarray(np.outer(_PHASE, _PHASE))  # (-1)^((l - l')/2) = i^l i^l' for even l

    def ll(g, g_tail):
        body = jnp.einsum("ldk,...lmk,mek->...lmde", jl, w * k**2 * g, jl)
        if kern.shell_width_mpc_h is not None:
            return body
        tail = jnp.sum(kern.kgrid.w_tail * g_tail, axis=-1)  # int dk k^2 g / (2 k^2 d^2)
        return body + (tail * sign)[..., None, None] * jnp.diag(0.5 / d**2)

    if kern.shell_width_mpc_h is None:
        _, pp_t, p_t, _, _ = _clustering_integrands(
            kern, kern.kgrid.k_tail_h_mpc, kern.spectra_tail_mpc3_h3
        )
    else:
        pp_t = p_t = None
    j1 = kern.j1
    return ClusteringIntegrals(
        i_xi=i_xi,
        i_pp=ll(pp, pp_t),
        i_p=ll(p, p_t),
        x_pp=jnp.einsum("ldk,...lk,ek->...lde", jl, w * k * xpp, j1),
        x_p=jnp.einsum("ldk,...lk,ek->...lde", jl, w * k * xp, j1),
        shell_width_mpc_h=kern.shell_width_mpc_h,
    )


def _dd_coefs(b, f):
    """c_a of P_DD: [n_bins, 3] = (b^2, 2 b f, f^2)."""
    return jnp.stack([b**2, 2 * b * f, f**2], axis=-1)


def multipoles(b, f, ci: ClusteringIntegrals):
    """xi_0, xi_2, xi_4 per bin: [n_bins, 3, n_d]; b and f [n_bins]."""
    pref = jnp.asarray((2 * np.array(ELLS) + 1) * _PHASE)[None, :, None]
    return pref * jnp.einsum("ba,bald->bld", _dd_coefs(b, f), ci.i_xi)


def multipole_covariance(b, f, nbar, vol, d, width, ci: ClusteringIntegrals):
    """Cov[xi_l(d), xi_l'(d')]: [n_bins, 3, 3, n_d, n_d] (module docstring). ``width`` is the
    shell width of the shot-noise term (l_p in the paper's convention, where d^2 w is its
    measure; the exact shell measure for contiguous shells, quadrature.shell_measure)."""
    c = _dd_coefs(b, f)
    c4 = jnp.stack([c[:, a] * c[:, a2] * (1.0 if a == a2 else 2.0) for a, a2 in _PAIRS], axis=-1)
    m4 = jnp.einsum("bp,bplmde->blmde", c4, ci.i_pp)
    m2 = jnp.einsum("ba,balmde->blmde", c, ci.i_p)
    ells = np.array(ELLS)
    pref = np.outer(_PHASE, _PHASE) * np.outer(2 * ells + 1, 2 * ells + 1) / np.pi**2  # [3, 3]
    cont = (pref[None] / vol[:, None, None])[..., None, None] * (
        m4 + (2.0 / nbar)[:, None, None, None, None] * m2
    )
    measure = shell_measure(d, width, ci.shell_width_mpc_h is not None)
    shot = (2 * ells + 1)[None, :, None] / (
        2 * np.pi * vol[:, None, None] * nbar[:, None, None] ** 2 * measure
    )
    eye3 = jnp.eye(3)[None, :, :, None, None]
    return cont + eye3 * (shot[:, :, None, :, None] * jnp.eye(d.shape[0])[None, None, None])


def cross_covariance(b, f, nbar, vol, amp, ci: ClusteringIntegrals):
    """Cov[xi_l(d), xi_dip(d')]: [n_bins, 3, n_d, n_d]; ``amp`` = (1 - 1/(calH r)) f calH."""
    c = _dd_coefs(b, f)
    e = jnp.stack([b, f], axis=-1)
    c3 = jnp.einsum("ba,bc,baclde->blde", c, e, ci.x_pp)
    c1 = jnp.einsum("bc,bclde->blde", e, ci.x_p)
    ells = np.array(ELLS)
    pref = 3 * (2 * ells + 1) * _PHASE / np.pi**2  # [3]
    scale = pref[None] * (amp / vol)[:, None]  # [n_bins, 3]
    return scale[..., None, None] * (c3 + (1.0 / nbar)[:, None, None, None] * c1)
