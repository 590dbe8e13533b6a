"""Fisher forecasts: multipoles, cross-covariance, autodiff vs finite differences."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import tolerances as tol
from scipy import integrate, interpolate, special

from jaxdipole.dipole.pipeline import forecast
from jaxdipole.dipole.quadrature import make_kgrid, spherical_jl
from jaxdipole.dipole.signal import doppler_prefactor
from jaxdipole.fisher.matrix import (
    FisherError,
    FisherSetup,
    add_priors,
    clustering_integrals,
    fiducial_values,
    fisher_per_bin,
    invert_fisher,
    model,
    parameter_names,
)
from jaxdipole.fisher.multipoles import cross_covariance, multipole_covariance, multipoles
from jaxdipole.validation.estimator import (
    dipole_estimator,
    make_separation_bins,
    multipole_estimator,
)
from jaxdipole.validation.lattice import lattice_covariance, lattice_monopole_cross, lattice_spectra
from jaxdipole.validation.simulate import (
    Box,
    FieldParams,
    cell_noise,
    gaussian_fields,
    make_lattice_power,
    realisation_key,
)


@pytest.fixture(scope="module")
def setup(preset, cosmo):
    """The preset with the paper's shells, its integrals and tables (the preparation
    tests/dipole/test_prepare.py makes too: compiled once, loaded from the store after)."""
    d = tuple(preset.separations_mpc_h)
    sv = preset
    kg = make_kgrid()
    _fc = forecast(sv, cosmo, shells="paper")
    _, numbers, integ = _fc.result, _fc.numbers, _fc.integ
    ci, jl = clustering_integrals(cosmo, sv.z_edges, d, kg)
    return sv, numbers, integ, ci, kg, jl


def _fisher(setup, cosmo, names, **kw):
    sv, numbers, integ, ci, kg, jl = setup
    th = jnp.asarray(fiducial_values(names, cosmo, numbers, np.asarray(sv.z_mid)))
    st = FisherSetup(names=names, **kw)
    return (
        th,
        st,
        np.asarray(
            fisher_per_bin(th, st, cosmo, numbers, jnp.asarray(sv.z_edges), integ, ci, kg, jl)
        ),
    )


@pytest.mark.parametrize("ell", [0, 1, 2, 4])
def test_spherical_bessel(ell):
    x = np.concatenate([np.geomspace(1e-6, 5, 500), np.linspace(5, 3000, 3000)])
    np.testing.assert_allclose(
        np.asarray(spherical_jl(ell, x)), special.spherical_jn(ell, x), rtol=1e-11, atol=1e-15
    )


# quad flags round-off on the j_4 integrals whose value is small; they still agree at 1e-4
@pytest.mark.slow  # 10-30 s of compilation on 2 cores (default run <= 4 min)
@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
def test_kaiser_multipoles(setup, cosmo):
    """The Kaiser coefficients (Hamilton 1992) and I_l against an independent quad."""
    sv, numbers, integ, ci, kg, _ = setup
    b, f = np.asarray(numbers.b), np.asarray(numbers.f)
    xi = np.asarray(multipoles(numbers.b, numbers.f, ci))
    # in linear theory term a of P_DD (b^2, 2bf mu^2, f^2 mu^4) gives <mu^2a L_l> I_l
    i_xi = np.asarray(ci.i_xi[:, 2]) / np.array([1 / 5, 4 / 35, 8 / 315])[None, :, None]
    m2 = np.array([1 / 3, 2 / 15, 0.0])[None, :, None]
    np.testing.assert_allclose(np.asarray(ci.i_xi[:, 1]), m2 * i_xi, rtol=tol.EXACT, atol=1e-14)
    np.testing.assert_allclose(
        xi[:, 0], (b**2 + 2 * b * f / 3 + f**2 / 5)[:, None] * i_xi[:, 0], rtol=tol.EXACT
    )
    np.testing.assert_allclose(
        xi[:, 1], -(4 * b * f / 3 + 4 * f**2 / 7)[:, None] * i_xi[:, 1], rtol=tol.EXACT
    )
    np.testing.assert_allclose(xi[:, 2], (8 * f**2 / 35)[:, None] * i_xi[:, 2], rtol=tol.EXACT)
    # I_l(d) for bin 0 by adaptive quad on a spline of the same P(k), to k = 10 h/Mpc

    # P(k) evaluated on the quadrature nodes, not taken from the kernels' smooth nodes
    from jaxdipole.power import linear_power

    p = linear_power(cosmo, kg.k_h_mpc, float(sv.z_mid[0]))
    lnk, lnp = np.log(np.asarray(kg.k_h_mpc)), np.log(np.asarray(p))
    spl = interpolate.CubicSpline(lnk, lnp)
    for j, d in ((j, sv.separations_mpc_h[j]) for j in (0, 3)):  # 10 and 100 Mpc/h
        for li, ell in enumerate((0, 2, 4)):
            val, _ = integrate.quad(
                lambda k: k**2 * np.exp(spl(np.log(k))) * special.spherical_jn(ell, k * d),
                1e-5,
                10.0,
                limit=2000,
                epsrel=1e-9,
            )
            assert i_xi[0, li, j] == pytest.approx(val / (2 * np.pi**2), rel=tol.SIGNAL_VS_QUAD)


@pytest.mark.slow
def test_monopole_dipole_cross_covariance_on_boxes(cosmo):
    """The cross-covariance does not vanish: simulate it.

    3000 Gaussian 32^3 boxes with little kappa noise (where the cross-correlation is
    largest): the sample Cov[xi_0(d), xi_dip(d')] against the exact lattice formula, each
    element within 5 sigma of its sampling error sqrt((C_aa C_bb + C_ab^2)/n); and the
    formula's correlation coefficient reaches ~0.8 there.
    """
    box = Box(n_side=32, l_p_mpc_h=4.0)
    lp = make_lattice_power(cosmo, box, 0.15)
    pr = FieldParams(
        b=jnp.asarray(1.45),
        f=jnp.asarray(0.61),
        calH_h_mpc=jnp.asarray(3.4e-4),
        r_mpc_h=jnp.asarray(430.0),
        sigma_kappa=jnp.asarray(0.002),
        nbar_h3_mpc3=jnp.asarray(1.9e-2),
    )
    bins = make_separation_bins(box, [10.0, 20.0, 30.0, 40.0])

    def one(key):
        k1, k2 = jax.random.split(key)
        delta, kappa = gaussian_fields(k1, box, lp, pr)
        delta, kappa, _ = cell_noise(k2, box, pr, delta, kappa)
        return jnp.concatenate(
            [multipole_estimator(delta, bins, 0), dipole_estimator(delta, kappa, bins)]
        )

    n = 3000
    keys = jax.vmap(lambda i: realisation_key(21, i))(jnp.arange(n))
    x = np.asarray(jax.jit(lambda k: jax.lax.map(one, k))(keys))
    lam = 1.9e-2 * 64
    s_dd, s_kk, g = lattice_spectra(box, lp, pr, 0.002**2, 1 / lam)
    var0, cross = lattice_monopole_cross(box, bins, s_dd, g)
    c = np.cov(x, rowvar=False)
    err = np.sqrt((np.outer(np.diag(c)[:4], np.diag(c)[4:]) + c[:4, 4:] ** 2) / n)
    assert np.all(np.abs(c[:4, 4:] - cross) < 5 * err)
    np.testing.assert_allclose(np.diag(c)[:4], np.diag(var0), rtol=5 * np.sqrt(2 / n))
    rho = cross / np.sqrt(
        np.outer(np.diag(var0), np.diag(lattice_covariance(box, bins, s_dd, s_kk, g)))
    )
    assert np.max(np.abs(rho)) > 0.7


@pytest.mark.slow
def test_continuum_cross_covariance_matches_lattice(setup, cosmo):
    """The continuum formulas (multipoles.py) against the lattice sums in a 512 Mpc/h box,
    bin 0, d = 20-120 Mpc/h (the lattice formula is the one the box simulations check):
    diagonals agree to 0-7%, the box's discreteness growing with d; a factor 2 or a sign
    would fail."""
    sv, numbers, integ, _, kg, _ = setup
    d = np.arange(20.0, 121.0, 20.0)
    svd = sv.replace(separations_mpc_h=tuple(d))
    _fc = forecast(svd, cosmo, shells="paper")
    _, nums, integ_d = _fc.result, _fc.numbers, _fc.integ
    ci, _ = clustering_integrals(cosmo, svd.z_edges, d, kg)
    box = Box(n_side=128, l_p_mpc_h=4.0)
    lp = make_lattice_power(cosmo, box, float(svd.z_mid[0]))
    pr = FieldParams(
        b=nums.b[0],
        f=nums.f[0],
        calH_h_mpc=integ_d.calH_h_mpc[0],
        r_mpc_h=integ_d.r_mpc_h[0],
        sigma_kappa=nums.sigma_kappa[0],
        nbar_h3_mpc3=nums.nbar_h3_mpc3[0],
    )
    bins = make_separation_bins(box, d)
    s_dd, _, g = lattice_spectra(box, lp, pr, 0.0, 1.0 / (float(pr.nbar_h3_mpc3) * 64))
    var0, cross = lattice_monopole_cross(box, bins, s_dd, g)
    vol = jnp.full(4, box.volume_mpc3_h3)
    amp = doppler_prefactor(integ_d, nums) * nums.f * integ_d.calH_h_mpc
    cx = np.asarray(cross_covariance(nums.b, nums.f, nums.nbar_h3_mpc3, vol, amp, ci))[0, 0]
    cm = np.asarray(
        multipole_covariance(nums.b, nums.f, nums.nbar_h3_mpc3, vol, jnp.asarray(d), 4.0, ci)
    )[0, 0, 0]
    # diagonals to 8%; every element to 8% of the block's largest (small far-off-diagonal
    # elements carry the box's missing large-scale modes, 10-30% of themselves)
    np.testing.assert_allclose(np.diag(cross), np.diag(cx), rtol=0.08)
    np.testing.assert_allclose(np.diag(var0), np.diag(cm), rtol=0.08)
    assert np.max(np.abs(cross - cx)) < 0.08 * np.max(np.abs(cx))
    assert np.max(np.abs(var0 - cm)) < 0.08 * np.max(np.abs(cm))


def _fd_fisher(setup, cosmo, names, st, th, h=1e-4):
    sv, numbers, integ, ci, kg, jl = setup

    def fun(t):
        return model(jnp.asarray(t), st, cosmo, numbers, jnp.asarray(sv.z_edges), integ, ci, kg, jl)  # noqa: E731

    x0, c0 = (np.asarray(a) for a in fun(th))
    jac = []
    for i in range(len(th)):
        step = h * abs(float(th[i]))
        up, dn = np.array(th), np.array(th)
        up[i] += step
        dn[i] -= step
        jac.append((np.asarray(fun(up)[0]) - np.asarray(fun(dn)[0])) / (2 * step))
    jac = np.stack(jac, axis=-1)  # [n_bins, n_data, n_par]
    return np.einsum("bip,bij,bjq->bpq", jac, np.linalg.inv(c0), jac)


@pytest.mark.parametrize("probe", ["dipole", "clustering", "both"])
@pytest.mark.parametrize("growth", ["f", "gamma"])
def test_fisher_matches_finite_differences(setup, cosmo, probe, growth):
    # with the response amplitudes A_i free where the dipole is (once per probe: the f set)
    with_a = probe != "clustering" and growth == "f"
    names = parameter_names(4, growth, response=(0, 1, 2, 3) if with_a else ())
    th, st, f_ad = _fisher(setup, cosmo, names, probe=probe)
    f_fd = _fd_fisher(setup, cosmo, names, st, np.asarray(th))
    scale = np.sqrt(np.einsum("bii->bi", f_fd))
    # relative to sqrt(F_ii F_jj): exact zeros (other bins' parameters) compare as zeros
    np.testing.assert_allclose(
        f_ad / (scale[:, :, None] * scale[:, None, :] + 1e-300),
        f_fd / (scale[:, :, None] * scale[:, None, :] + 1e-300),
        atol=tol.FISHER_VS_FD,
    )


@pytest.mark.slow
def test_fisher_through_cosmology_matches_finite_differences(setup, cosmo):
    names = ("f_0", "b_0", "Omega_c", "h")
    th, st, f_ad = _fisher(setup, cosmo, names, probe="both")
    f_fd = _fd_fisher(setup, cosmo, names, st, np.asarray(th))
    tot_ad, tot_fd = f_ad.sum(0), f_fd.sum(0)
    s = np.sqrt(np.diag(tot_fd))
    np.testing.assert_allclose(
        tot_ad / np.outer(s, s), tot_fd / np.outer(s, s), atol=tol.FISHER_VS_FD
    )


def test_response_amplitude_information_is_the_dipole_snr_squared(setup, cosmo):
    """A_i is a pure amplitude of the dipole: F_{A_i A_i} = x^T C^-1 x of bin i, the squared
    S/N the forecast computes by its own path (dipole/snr.py); and a calibration prior
    much tighter than the data leaves sigma(f_i) as without it, while the measured widths
    can only raise it."""
    sv, numbers, integ, ci, kg, jl = setup
    fc = forecast(sv, cosmo, shells="paper")
    names = parameter_names(4, "f", response=(0, 1, 2, 3))
    _, _, f = _fisher(setup, cosmo, names, probe="dipole")
    for i in range(4):
        a = names.index(f"A_{i}")
        np.testing.assert_allclose(f[i, a, a], float(fc.result.snr_bins[i]) ** 2, rtol=1e-10)
    base_names = parameter_names(4, "f")
    _, _, f0 = _fisher(setup, cosmo, base_names, probe="dipole")
    b_prior = {f"b_{i}": 0.1 * float(numbers.b[i]) for i in range(4)}
    base = invert_fisher(add_priors(f0.sum(0), base_names, b_prior), base_names).marginal[:4]
    for width, compare in ((1e-6, "equal"), (0.03, "larger")):
        priors = {**b_prior, **{f"A_{i}": width for i in range(4)}}
        got = invert_fisher(add_priors(f.sum(0), names, priors), names).marginal[:4]
        if compare == "equal":
            np.testing.assert_allclose(got, base, rtol=1e-6)
        else:
            assert np.all(got > base * (1 + 1e-6))


def test_fisher_symmetric_psd_and_area_law(setup, cosmo):
    names = parameter_names(4, "f")
    th, st, f1 = _fisher(setup, cosmo, names, probe="both")
    for fb in f1:
        np.testing.assert_allclose(fb, fb.T, rtol=1e-12, atol=1e-12 * np.abs(fb).max())
        assert np.linalg.eigvalsh(fb).min() > -1e-10 * np.abs(fb).max()
    sv, numbers, integ, ci, kg, jl = setup
    quarter = dataclasses.replace(numbers, area_deg2=numbers.area_deg2 / 4)
    f4 = np.asarray(
        fisher_per_bin(th, st, cosmo, quarter, jnp.asarray(sv.z_edges), integ, ci, kg, jl)
    )
    e1, e4 = invert_fisher(f1.sum(0), names), invert_fisher(f4.sum(0), names)
    np.testing.assert_allclose(e4.marginal, 2 * e1.marginal, rtol=tol.EXACT)


# slow: a second full-sky forecast and Fisher matrix (15 s cold)
@pytest.mark.slow
def test_full_sky_breaks_the_degeneracy_weakly(setup, cosmo):
    """The full sky's b and f terms have different wide-angle shapes, so the dipole alone no
    longer has an exact f-b degeneracy; but what it breaks is worth nothing: with every f_i
    and b_i free, sigma(f_i) > 10 f_i (measured 14-700)."""
    from jaxdipole.dipole.prepare import Tables

    sv, numbers, _, ci, kg, jl = setup
    integ = forecast(sv, cosmo, shells="paper", depth="infinite", sky="full").integ
    full = (sv, numbers, integ, ci, Tables(kgrid=kg, depth="infinite", sky="full"), jl)
    names = parameter_names(4, "f")
    _, _, f = _fisher(full, cosmo, names, probe="dipole")
    errs = invert_fisher(f.sum(0), names)
    assert np.all(errs.marginal[:4] > 10 * np.asarray(numbers.f))


# slow: builds a second, unwindowed forecast (18 s cold)
@pytest.mark.slow
def test_degenerate_sets_are_reported(setup, cosmo):
    # The exact degeneracies hold without the depth window, whose octupole leakage adds a
    # small f^2 term of its own shape to the dipole, and on the flat sky (the full sky's b and
    # f terms have different wide-angle shapes, test_full_sky_breaks_the_degeneracy_weakly).
    from jaxdipole.dipole.prepare import Tables

    sv, numbers, _, ci, kg, jl = setup
    integ = forecast(sv, cosmo, shells="paper", depth="infinite", sky="flat").integ
    setup = (sv, numbers, integ, ci, Tables(kgrid=kg, depth="infinite"), jl)
    names = parameter_names(4, "f")
    _, _, f = _fisher(setup, cosmo, names, probe="dipole")
    with pytest.raises(FisherError, match=r"degenerate: the combination \[.*f_\d.*b_\d"):
        invert_fisher(f.sum(0), names)
    priors = {f"b_{i}": 0.1 for i in range(4)}
    errs = invert_fisher(add_priors(f.sum(0), names, priors), names)
    assert np.all(np.isfinite(errs.marginal)) and np.all(errs.marginal > errs.conditional)
    # linear theory sees only f sigma8 and b sigma8: with every f_i, b_i and sigma8 free
    names = parameter_names(4, "f", cosmology=("sigma8",))
    _, _, f = _fisher(setup, cosmo, names, probe="both")
    with pytest.raises(FisherError, match="sigma8"):
        invert_fisher(f.sum(0), names)
    with pytest.raises(FisherError, match="gamma and f_i both free"):
        from jaxdipole.fisher.matrix import check_names

        check_names(("gamma", "f_0"), 4)
    with pytest.raises(FisherError, match="prior on 'b_9'"):
        add_priors(f.sum(0), names, {"b_9": 0.1})
    with pytest.raises(FisherError, match="no information on b_0"):
        invert_fisher(np.diag([1.0, 0.0]), ("f_0", "b_0"))


def test_fisher_traces_once(setup, cosmo):
    sv, numbers, integ, ci, kg, jl = setup
    names = parameter_names(4, "f")
    th, st, _ = _fisher(setup, cosmo, names, probe="both")
    size = fisher_per_bin._cache_size()
    other = dataclasses.replace(
        numbers, area_deg2=numbers.area_deg2 * 2, sigma_kappa=numbers.sigma_kappa * 0.5
    )
    fisher_per_bin(th * 1.01, st, cosmo, other, jnp.asarray(sv.z_edges), integ, ci, kg, jl)
    assert fisher_per_bin._cache_size() == size
