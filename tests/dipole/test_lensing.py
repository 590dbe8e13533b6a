"""The lensing contamination of the dipole: the two identities its
derivation rests on, the k-integral against scipy quad, and its size."""

import numpy as np
import pytest
from scipy import integrate, interpolate, special

import jaxdipole as jd
from jaxdipole.dipole.lensing import lensing_amplitude
from jaxdipole.dipole.quadrature import make_kgrid
from jaxdipole.power import linear_power


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
@pytest.mark.parametrize("x", [0.1, 1.0, 5.0, 20.0])
def test_mu_average_of_j0_is_j1_over_x(x):
    """int_0^1 mu^2 J0(x sqrt(1 - mu^2)) dmu = j1(x)/x, which turns the dipole of
    mu w_p(d sqrt(1 - mu^2)) into int dk P j1(kd)."""
    val = integrate.quad(lambda m: m**2 * special.j0(x * np.sqrt(1 - m * m)), 0, 1, limit=400)[0]
    assert val == pytest.approx(special.spherical_jn(1, x) / x, rel=1e-10)


def test_odd_part_of_the_lensing_integral_is_s_wp():
    """F(s) = int_{-P}^{s} (s - pi) xi(sqrt(r^2 + pi^2)) dpi: F(s) - F(-s) = s w_p(r) for a
    Gaussian xi (w_p = sqrt(2 pi) sigma exp(-r^2 / 2 sigma^2)), however far P reaches."""
    sig, r = 7.0, 5.0

    def xi(p):
        return np.exp(-(r * r + p * p) / (2 * sig**2))

    for s in (3.0, 12.0, 40.0):
        f = [
            integrate.quad(lambda p, t=t: (t - p) * xi(p), -400.0, t, limit=400)[0] for t in (s, -s)
        ]
        wp = np.sqrt(2 * np.pi) * sig * np.exp(-r * r / (2 * sig**2))
        assert f[0] - f[1] == pytest.approx(s * wp, rel=1e-8)


# slow: scipy quad of oscillatory integrals (14 s); the default run keeps the mu-average identity
# and the odd part s w_p (the option's forecast and its size are slow too, below)
@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
def test_lensing_integral_against_quad(preset, cosmo):
    kg = make_kgrid()
    d = np.array([10.0, 150.0])
    integ = jd.prepare(
        preset.replace(separations_mpc_h=tuple(d)),
        cosmo,
        jd.ForecastOptions(shells="paper", power="eh"),  # the P(k) of make_kernels below
    ).integ
    # P(k) evaluated on the quadrature nodes, not taken from the kernels' smooth nodes
    p = linear_power(cosmo, kg.k_h_mpc, float(preset.z_mid[0]))
    spl = interpolate.CubicSpline(np.log(kg.k_h_mpc), np.log(np.asarray(p)))
    amp = 3 / (4 * np.pi) * float(lensing_amplitude(cosmo, preset.z_mid[0]))
    for j, dj in enumerate(d):
        val = integrate.quad(
            lambda k, dj=dj: np.exp(spl(np.log(k))) * special.spherical_jn(1, k * dj),
            1e-5,
            10.0,
            limit=4000,
            epsrel=1e-10,
        )[0]
        assert float(integ.i_lens[0, j]) == pytest.approx(amp * val, rel=1e-4)


@pytest.mark.slow  # 12 s of compilation; the lensing integral against quad is the slow test above
def test_lensing_option_and_size(preset, cosmo):
    """--lensing adds b i_lens to the signal; the lensing dipole has the Doppler dipole's
    opposite sign at z < 0.5 and grows with z (0.3% to 2.5% of it on the preset)."""
    sv = preset.replace(separations_mpc_h=tuple(np.arange(10.0, 110.0, 10.0)))
    base, lens = jd.forecast(sv, cosmo), jd.forecast(sv, cosmo, lensing=True)
    b = np.asarray(base.numbers.b)[:, None]
    np.testing.assert_allclose(
        np.asarray(lens.result.xi - base.result.xi), b * np.asarray(base.integ.i_lens), rtol=1e-12
    )
    r = base.lensing_ratio
    assert np.all(r < 0) and np.all(np.diff(np.abs(r)) > 0) and np.abs(r).max() < 0.05
    with pytest.raises(jd.ConfigError, match="option .lensing.: the Fisher"):
        jd.run_fisher(jd.prepare(sv, cosmo, jd.ForecastOptions(lensing=True)))
