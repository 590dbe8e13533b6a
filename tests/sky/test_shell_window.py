"""The footprint's Xi_2 window from the kept shells (jaxdipole/sky/shell_window.py)."""

import numpy as np
import pytest
from scipy.integrate import simpson
from scipy.interpolate import CubicSpline
from scipy.special import eval_legendre, spherical_jn

import jaxdipole as jd
from jaxdipole.errors import ConfigError
from jaxdipole.power import linear_power_z0
from jaxdipole.sky import shell_window as sw

# the harmonic sum against the same integrand summed directly over the grid's pairs: equal
# but for the harmonics above LMAX, which a spectrum cut at k R ~ 1 (R = 15 Mpc/h, shells
# of 30-60 Mpc/h) leaves below 1e-6 of X
HARMONIC_VS_DIRECT = 1e-5
R_MPC_H = 15.0


def _spectrum(k):
    """A Kaiser-like P_L set with a Gaussian cut-off (smooth xi, fast harmonic decay)."""
    p = np.exp(-((k * R_MPC_H) ** 2)) * 1e4
    return {0: 1.5 * p, 2: 0.8 * p, 4: 0.1 * p}


def _xi_ell(ell, r):
    """xi_L(r) = i^L int k^2 dk / (2 pi^2) P_L(k) j_L(k r): the L-th multipole of xi
    (Simpson's rule on 4001 nodes to k R = 8, not the module's k-grid)."""
    k = np.linspace(0.0, 8.0 / R_MPC_H, 4001)
    integrand = k**2 * _spectrum(k)[ell] * spherical_jn(ell, np.outer(r, k))
    return np.real(1j**ell) * simpson(integrand, x=k, axis=-1) / (2 * np.pi**2)


def test_kept_shell_sums_equal_the_direct_double_integral():
    """X(y) = int int dOmega dOmega' g_b g_c xi(d_b s - d_c s') (kappa at y, a patch
    boundary cutting the shells): the harmonic sum equals the grid's direct pair sum with
    xi = sum_L xi_L(r) L_L(r_hat . n_y), to 1e-5."""
    # 16 (the windows take LMAX = 40): the identity holds at any lmax (one grid on both sides),
    # and the direct sum's cost grows as lmax^4 (8 s at 24, 4 s here)
    lmax = 16
    d = np.array([30.0, 45.0, 60.0])
    y = np.array([[0.0, 0.0, 500.0]])
    # V: half-space above a tilted plane through a point 20 Mpc/h from y
    normal = np.array([0.6, 0.0, 0.8])

    def inside(p):
        return (p - (y[0] - 20.0 * normal)) @ normal > 0

    k = sw.K_GRID
    kern = sw._kernel(lmax, k, _spectrum(k), sw.shell_bessel(lmax, k, d, None))
    x_sum, k_sum = sw.kept_shell_sums(y, inside, d, kern, lmax)
    got = 2 / np.pi * x_sum
    # direct: every pair of grid nodes of the two shells
    x, w, phi = sw.shell_grid(lmax)
    s_hat = sw.local_directions(y, lmax)[0].reshape(-1, 3)
    wt = np.repeat(w, len(phi)) * (2 * np.pi / len(phi))
    mu = np.repeat(x, len(phi))
    g = [inside(y[0] - db * s_hat) * mu * wt for db in d]
    r_tab = np.linspace(0.0, 130.0, 521)
    xi_tab = {ell: CubicSpline(r_tab, _xi_ell(ell, r_tab)) for ell in (0, 2, 4)}
    direct = np.zeros((3, 3))
    for b in range(3):
        for c in range(3):
            sep = d[b] * s_hat[:, None] - d[c] * s_hat[None]
            r = np.linalg.norm(sep, axis=-1)
            mu_r = np.where(r > 0, sep[..., 2] / np.where(r > 0, r, 1), 0.0)
            xi = sum(xi_tab[ell](r) * eval_legendre(ell, mu_r) for ell in xi_tab)
            direct[b, c] = g[b] @ xi @ g[c]
    np.testing.assert_allclose(got, direct, rtol=HARMONIC_VS_DIRECT)
    # and the kept share of sum mu^2
    expect = [np.sum(inside(y[0] - db * s_hat) * mu**2 * wt) / (4 * np.pi / 3) for db in d]
    np.testing.assert_allclose(k_sum, expect, rtol=1e-12)


def test_a_shell_inside_the_volume_is_the_unbounded_one():
    """A kappa object whose shells lie inside V: X(y) = X_inf and k = 1 (g = cos theta is
    the l = 1, m = 0 harmonic alone), to rounding."""
    d = np.array([10.0, 40.0, 80.0])
    k = sw.K_GRID
    p = np.asarray(linear_power_z0(jd.PLANCK18_PAPER, k))
    lmax = 12  # g = cos theta is exact at any lmax >= 1
    kern = sw._kernel(lmax, k, sw.kaiser_multipoles(p, 1.5, 0.6), sw.shell_bessel(lmax, k, d, 10.0))
    y = np.array([[100.0, 200.0, 300.0], [-400.0, 50.0, 10.0]])
    x_sum, k_sum = sw.kept_shell_sums(y, lambda q: np.ones(q.shape[:-1], bool), d, kern, lmax)
    np.testing.assert_allclose(x_sum / 2, sw.unbounded_x(kern), rtol=1e-10)
    np.testing.assert_allclose(k_sum / 2, 1.0, rtol=1e-12)


def test_footprint_window_option_is_checked():
    """A footprint's windows by flat key (the command line's and the output files') are
    refused without a footprint, and a bad window by its key whichever way it is given."""
    with pytest.raises(ConfigError, match=r"'footprint_window' = 'aligned-pair' without a") as e:
        jd.ForecastOptions.from_flat({"footprint_window": "aligned-pair"})
    assert e.value.fields == ("footprint_window", "footprint")
    with pytest.raises(ConfigError, match=r"'footprint_window' = 'exact'"):
        jd.ForecastOptions.from_flat({"footprint": "des", "footprint_window": "exact"})
    with pytest.raises(ConfigError, match=r"'footprint_window' = 'exact'"):
        jd.Footprint("des", xi2_window="exact")
    with pytest.raises(ConfigError, match=r"'footprint_xi1_window' .* without a 'footprint'"):
        jd.forecast(jd.load_preset("desi-bgs-lsst-y1"), footprint_xi1_window="aligned-pair")
    with pytest.raises(ConfigError, match=r"'footprint_xi1_window' = 'none': must be one of"):
        jd.ForecastOptions(footprint=jd.Footprint("des", xi1_window="none"))
    with pytest.raises(ConfigError, match=r"'footprint' = 'own': each pairing region"):
        jd.ForecastOptions(footprint="own")


# slow: three forecasts of four bins through DES x DECaLS, the kept-shell windows of four
# bins of 30 separations (60 s on 2 cores)
@pytest.mark.slow
def test_forecast_takes_the_kept_shell_window_for_xi2():
    """`--footprint-window shells` (the default) changes Xi_2 alone, by the correction the
    integrals carry in units of the unbounded diagonal (exactly); it lowers the aligned-pair
    Xi_2 where correlations span the cut shells, so the S/N lies between the aligned-pair
    one and the slab's at the footprint's area."""
    cosmo = jd.PLANCK18_PAPER
    preset = jd.load_preset("desi-bgs-lsst-y1", cosmo)
    shells = jd.forecast(preset, cosmo, footprint="des-decals")
    aligned = jd.forecast(preset, cosmo, footprint="des-decals", footprint_window="aligned-pair")
    slab = jd.forecast(preset.replace(area_deg2=shells.prepared.survey.area_deg2), cosmo)
    corr = np.asarray(shells.prepared.integ.xi2_window_correction)
    assert aligned.prepared.integ.xi2_window_correction is None
    ts, ta = shells.result.terms, aligned.result.terms
    for name in ("xi1", "xi3", "xi4"):
        np.testing.assert_array_equal(np.asarray(getattr(ts, name)), np.asarray(getattr(ta, name)))
    # the unbounded diagonal: the aligned-pair Xi_2's over its factor 1 / K
    k = np.asarray(aligned.prepared.integ.pair_window)
    inf = np.einsum("bii->bi", np.asarray(ta.xi2)) * k
    scale = np.sqrt(inf[:, :, None] * inf[:, None, :])
    np.testing.assert_allclose(
        np.asarray(ts.xi2), np.asarray(ta.xi2) + scale * corr, rtol=1e-10, atol=0
    )
    ratio = np.einsum("bii->bi", np.asarray(ts.xi2)) / np.einsum("bii->bi", np.asarray(ta.xi2))
    assert np.all(ratio[k < 0.7] < 1.0) and np.all(ratio > 0.4)
    assert aligned.snr_all < shells.snr_all < slab.snr_all
    assert shells.prepared.options.as_dict()["footprint_window"] == "shells"


def test_windows_are_kept_on_disk_and_remade_when_damaged(monkeypatch, tmp_path):
    """The corrections are read back from the cache folder by a later process (here: with
    the in-memory cache cleared and the computation refused), and a damaged file is made
    again, not trusted."""
    monkeypatch.setattr(sw, "_windows_folder", lambda: tmp_path / "windows")
    monkeypatch.setattr(sw, "N_Y", 32)  # a small window: what is tested is the file
    p = np.asarray(linear_power_z0(jd.PLANCK18_PAPER, sw.K_GRID))
    args = ("des-decals", "digest-for-this-test", (400.0, 430.0), (20.0, 40.0), (21.0, 41.0), 20.0)
    args = (*args, (1.5,), (0.6,), p.tobytes())
    sw._corrections.cache_clear()
    first = sw._corrections(*args)
    path = sw._disk_path(repr((*args[1:8], sw.LMAX, sw.N_Y, sw.N_RADIAL)).encode() + args[8])
    assert path.is_file()
    sw._corrections.cache_clear()

    def refuse(*a, **k):
        raise AssertionError("recomputed")

    xi2_window_correction = sw.xi2_window_correction
    monkeypatch.setattr(sw, "xi2_window_correction", refuse)
    np.testing.assert_array_equal(sw._corrections(*args), first)
    path.write_bytes(b"not an array")
    sw._corrections.cache_clear()
    monkeypatch.setattr(sw, "xi2_window_correction", xi2_window_correction)
    np.testing.assert_array_equal(sw._corrections(*args), first)
    sw._corrections.cache_clear()
