"""The full-sky dipole (dipole/wide_angle.py): its tensor algebra against a brute-force
Fourier integral, its small-angle limit against the (d/r)^2 expansion derived in
docs/physics.md section 1, and its flat limit against the octupole leakage of depth.py."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from tolerances import EXACT, GRAD_VS_FD, WIDE_ANGLE_BRUTE_FORCE, WIDE_ANGLE_SERIES

from jaxdipole.cosmology import comoving_distance_mpc_h
from jaxdipole.dipole import wide_angle as wa
from jaxdipole.dipole.depth import octupole_leakage
from jaxdipole.dipole.quadrature import jl_table, make_kgrid
from jaxdipole.power import linear_power

# jitted once for the tests (op by op, the growth scans dominate their time)
sky_coefficients = jax.jit(wa.sky_coefficients, static_argnums=5)


# slow: 5 s; COFFE checks the same algebra in the slow run too, the series stays default
@pytest.mark.slow
def test_pair_terms_match_a_brute_force_fourier_integral(cosmo):
    """b J1 t_b + f (J1 t_f1 + J3 t_f3) against
    int d^3k/(2 pi)^3 (b + f (khat.n1)^2) (khat.n2) P(k)/k sin(k.d), the plane-wave form of
    <Delta(x1) kappa(x2)> / (A f calH) (no series, no Bessel identity), for a wide pair."""
    b, f, z = 1.4, 0.7, 0.2
    n1 = np.array([0.0, 0.0, 1.0])
    n2 = np.array([np.sin(0.5), 0.0, np.cos(0.5)])
    x1, x2 = 300.0 * n1, 420.0 * n2
    sep = x2 - x1
    d = np.linalg.norm(sep)
    dhat = sep / d
    mu1, mu2, ct = n1 @ dhat, n2 @ dhat, n1 @ n2
    kg = make_kgrid()
    k = np.asarray(kg.k_h_mpc)
    # both sides stop at k = 0.3 h/Mpc (k d < 120), where 160 x 160 directions resolve
    # exp(i k.d); the comparison is of the algebra, not of the k range
    keep = k < 0.3
    wk = np.where(keep, np.asarray(kg.w), 0.0)
    p = np.asarray(linear_power(cosmo, kg.k_h_mpc, z))
    j1, j3 = (
        float(((wk * k * p) @ np.asarray(jl_table(ell, kg.k_h_mpc, jnp.array([d]), None)).T)[0])
        for ell in (1, 3)
    )
    tb, tf1, tf3 = wa.pair_terms(mu1, mu2, ct)
    code = (b * j1 * tb + f * (j1 * tf1 + j3 * tf3)) / (2 * np.pi**2)
    # directions: Gauss-Legendre in cos(theta_k) x uniform in phi_k
    xc, wc = np.polynomial.legendre.leggauss(160)
    phi = 2 * np.pi * np.arange(160) / 160
    st = np.sqrt(1 - xc**2)
    khat = np.stack(
        [st[:, None] * np.cos(phi), st[:, None] * np.sin(phi), xc[:, None] * np.ones_like(phi)],
        axis=-1,
    ).reshape(-1, 3)
    wdir = (np.repeat(wc, 160) * (2 * np.pi / 160)) / (4 * np.pi)
    ang = (b + f * (khat @ n1) ** 2) * (khat @ n2)
    kd = khat @ dhat
    ang_k = np.array([np.sum(wdir * ang * np.sin(kk * d * kd)) for kk in k[keep]])
    brute = np.sum(np.asarray(kg.w)[keep] * k[keep] ** 2 * p[keep] / k[keep] * ang_k) / (
        2 * np.pi**2
    )
    assert abs(code / brute - 1) < WIDE_ANGLE_BRUTE_FORCE


def _a1_a2(cosmo, z):
    """a1 = dlnQ/dlnr, a2 = r^2 Q''/(2 Q) of the kappa galaxy's factor Q, by central
    differences in r (independent of the mu quadrature)."""
    r = float(comoving_distance_mpc_h(cosmo, z))
    h = 1e-3 * r

    @jax.jit
    def q_of(rr):
        zz = wa.redshift_at_distance(cosmo, rr, z)
        return wa.kappa_factor(cosmo, zz, rr)

    def q(rr):
        return float(q_of(jnp.asarray(rr)))

    q0, qp, qm = q(r), q(r + h), q(r - h)
    return r, r * (qp - qm) / (2 * h) / q0, r**2 * (qp - 2 * q0 + qm) / h**2 / (2 * q0)


@pytest.mark.parametrize("z", [0.15, pytest.param(0.45, marks=pytest.mark.slow)])
def test_small_angle_limit_is_the_derived_series(cosmo, z):
    r, a1, a2 = _a1_a2(cosmo, z)
    d = jnp.array([1.0, 2.0, 4.0])
    gb, g1, g3 = sky_coefficients(cosmo, jnp.array([z]), jnp.array([r]), d, None, False)
    eps2 = (np.asarray(d) / r) ** 2
    series = (
        (0.6 * (a1 + a2 - 1), np.asarray(gb[0]) - 1),
        (a1 / 3 + 0.6 * a2 - 1 / 3, np.asarray(g1[0]) - 1),
        (-(a1 + 1.2 * a2 - 1) / 7, np.asarray(g3[0])),
    )
    for coefficient, code in series:
        np.testing.assert_allclose(code / eps2, coefficient, rtol=WIDE_ANGLE_SERIES)


def test_flat_geometry_with_the_window_is_the_octupole_leakage():
    """The windowed mu quadrature with plane-parallel geometry (no evolution, mu2 = mu,
    cos theta = 1) gives g_b = g_f1 = 1 and g_f3 = -<mu L3 W>/<mu^2 W> of depth.py, at
    x = d / L below and above 1 (where the window cuts the mu range)."""
    x = jnp.array([0.05, 0.5, 0.99, 1.3, 3.0])[:, None]
    mu, w = wa.window_nodes(x, (5, 1))
    gb, g1, g3 = wa.projected(mu, w, 1.0, mu, 1.0)
    np.testing.assert_allclose(np.asarray(gb), 1.0, atol=EXACT)
    np.testing.assert_allclose(np.asarray(g1), 1.0, atol=EXACT)
    np.testing.assert_allclose(np.asarray(g3), -np.asarray(octupole_leakage(x[:, 0])), atol=EXACT)


@pytest.mark.slow
def test_deep_window_is_no_window(cosmo):
    z = jnp.array([0.15, 0.35])
    r = comoving_distance_mpc_h(cosmo, z)
    d = jnp.array([10.0, 150.0, 300.0])
    deep = sky_coefficients(cosmo, z, r, d, jnp.array([1e12, 1e12]), True)
    none = sky_coefficients(cosmo, z, r, d, None, False)
    for a, b in zip(deep, none):
        # W = 1 - x |mu| with x = 3e-10: the coefficients move by O(x)
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1e-9)


def test_newton_redshift_inverts_the_distance(cosmo):
    r = comoving_distance_mpc_h(cosmo, 0.15) * jnp.array([0.3, 1.0, 1.7])
    z = wa.redshift_at_distance(cosmo, r, 0.15)
    np.testing.assert_allclose(
        np.asarray(comoving_distance_mpc_h(cosmo, z)), np.asarray(r), rtol=EXACT
    )


# slow: 21 s cold; the default run has no gradient through the cosmology (the emulator's own,
# test_power_emulator.py, and the forecast's, test_gradients.py, are slow too)
@pytest.mark.slow
def test_full_sky_signal_gradient_matches_finite_differences(preset, cosmo):
    """d xi / d(Omega_c, h, n_s) through the emulated P(k), the Newton redshift of the kappa
    galaxy and the windowed mu quadrature, against central differences."""
    import dataclasses

    import jaxdipole as jd
    from jaxdipole.dipole.prepare import integrals
    from jaxdipole.dipole.signal import xi_dipole

    tables = jd.Tables(kgrid=make_kgrid(), power_table=jd.load_power_emulator(), sky="full")
    z, d = jnp.asarray(preset.z_edges), jnp.array([10.0, 100.0, 300.0])
    numbers = jd.prepare(preset, cosmo).numbers

    def xi(p):
        c = dataclasses.replace(cosmo, Omega_c=p[0], h=p[1], n_s=p[2])
        return xi_dipole(numbers, integrals(c, z, d, tables)).ravel()

    x = jnp.array([cosmo.Omega_c, cosmo.h, cosmo.n_s])
    jac = np.asarray(jax.jacfwd(xi)(x))
    for i in range(3):
        step = jnp.zeros(3).at[i].set(1e-4 * x[i])
        fd = (np.asarray(xi(x + step)) - np.asarray(xi(x - step))) / (2 * float(step[i]))
        np.testing.assert_allclose(
            jac[:, i], fd, rtol=GRAD_VS_FD, atol=GRAD_VS_FD * np.abs(fd).max()
        )


@pytest.mark.slow
def test_interpolated_kappa_factor_is_the_direct_one(cosmo):
    z = jnp.array([0.15, 0.45])
    r = comoving_distance_mpc_h(cosmo, z)
    d_max = 300.0
    r2 = r[:, None] + d_max * jnp.linspace(-1.0, 1.0, 101)[None, :]
    got = jax.jit(wa.kappa_factor_interpolated)(cosmo, z, r, d_max, r2)

    @jax.jit
    def direct_of(r2):
        return wa.kappa_factor(cosmo, wa.redshift_at_distance(cosmo, r2, z[:, None]), r2)

    direct = direct_of(r2)
    np.testing.assert_allclose(np.asarray(got), np.asarray(direct), rtol=1e-9, atol=1e-12)
