"""Redshift-integrated bins: the thin-bin limit, convergence in the
number of sub-shells, and the amplitude ratio against an independent quadrature in z."""

import numpy as np
import pytest
from scipy import integrate

import jaxdipole as jd
from jaxdipole.constants import HUBBLE_DISTANCE_MPC_H
from jaxdipole.dipole.zbins import sub_shells
from jaxdipole.errors import ConfigError


@pytest.fixture(scope="module")
def short(preset):
    return preset.replace(separations_mpc_h=tuple(np.arange(10.0, 110.0, 10.0)))


def _fc(survey, cosmo, n, depth="slab", sky="full"):
    return jd.forecast(survey, cosmo, z_nodes=n, depth=depth, sky=sky)


def test_one_node_is_the_bin_centre(preset, cosmo):
    """One sub-shell per bin is the survey itself: the same edges, b0/D(z) and dN/dz give
    the preset's own b and nbar, every other field unchanged, weight 1; and the forecast
    takes the bin-centre path (no amplitude ratio). The preset's default forecast, so the
    compiled code is the one other tests load (tests of n > 1 compile their own)."""
    sub, w = sub_shells(preset, cosmo, 1)
    np.testing.assert_array_equal(w, np.ones((preset.n_bins, 1)))
    np.testing.assert_array_equal(sub.z_edges, preset.z_edges)
    np.testing.assert_allclose(sub.b, preset.b, rtol=1e-13)
    np.testing.assert_allclose(sub.nbar_h3_mpc3, preset.nbar_h3_mpc3, rtol=1e-13)
    assert sub.sigma_kappa == preset.sigma_kappa and sub.area_deg2 == preset.area_deg2
    assert jd.forecast(preset, cosmo, z_nodes=1).amplitude_ratio is None


def test_weights_and_laws(short, cosmo):
    """Pair weights sum to one per bin; b follows b0/D(z) and nbar the DESI dN/dz, so the
    sub-shells' pair-weighted counts add up to the bin's."""
    sub, w = sub_shells(short, cosmo, 4)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, rtol=1e-14)
    d = np.asarray(jd.growth_factor(cosmo, np.asarray(sub.z_mid)))
    np.testing.assert_allclose(np.asarray(sub.b) * d, short.bias_b0, rtol=1e-12)
    vol = np.asarray(jd.shell_volume_mpc3_h3(cosmo, sub.z_edges[:-1], sub.z_edges[1:], 1.0))
    counts = (np.asarray(sub.nbar_h3_mpc3) * vol).reshape(4, 4).sum(axis=1)
    vol_bin = np.asarray(jd.shell_volume_mpc3_h3(cosmo, short.z_edges[:-1], short.z_edges[1:], 1.0))
    np.testing.assert_allclose(counts, np.asarray(short.nbar_h3_mpc3) * vol_bin, rtol=1e-12)


@pytest.mark.slow
def test_converges_and_matches_an_independent_z_quadrature(short, cosmo):
    """In linear theory xi(d, z) = a(z) s(d) with a = (1 - 1/(calH r)) f calH (b + 3f/5) D^2,
    so the averaged signal is <a>_W s(d) for any covariance: the amplitude ratio is
    int W a dz / (a(z_c) int W dz), W = nbar^2 dV/dz. scipy quad of that against 16
    sub-shells: within 1e-3 (the midpoint rule's error, falling as 1/n^2; largest in the
    lowest bin, where 1 - 1/(calH r) ~ -1/z is most curved: measured 7.3e-4 there; 8 -> 16
    sub-shells moves it by 2.2e-3). Without the depth window, whose pair loss at the bin's
    edges makes the weights depend on d (test_edge_weights), and on the flat sky, where the
    shape s(d) does not depend on z."""
    r16 = _fc(short, cosmo, 16, depth="infinite", sky="flat")  # a(z) s(d): plane parallel
    ze, dn = np.asarray(short.dndz_z_edges), np.asarray(short.dndz_per_deg2)

    def a(z):
        calh = float(jd.conformal_hubble_h_mpc(cosmo, z))
        r = float(jd.comoving_distance_mpc_h(cosmo, z))
        dz, f = (float(x) for x in jd.growth(cosmo, z))
        b = short.bias_b0 / dz
        return (1 - 1 / (calh * r)) * f * calh * (b + 0.6 * f) * dz**2

    def w(z):  # nbar^2 dV/dz per deg^2 = (dN/dz)^2 / (dV/dz)
        dndz = dn[np.searchsorted(ze, z, side="right") - 1]
        r = float(jd.comoving_distance_mpc_h(cosmo, z))
        e = float(jd.conformal_hubble_h_mpc(cosmo, z)) * (1 + z) * HUBBLE_DISTANCE_MPC_H
        dvdz = r**2 * HUBBLE_DISTANCE_MPC_H / e
        return dndz**2 / dvdz

    for i, (lo, hi) in enumerate(zip(short.z_edges[:-1], short.z_edges[1:])):
        num = integrate.quad(lambda z: w(z) * a(z), lo, hi, epsrel=1e-10)[0]
        den = integrate.quad(w, lo, hi, epsrel=1e-10)[0]
        want = num / den / a(0.5 * (lo + hi))
        assert r16.amplitude_ratio[i] == pytest.approx(want, abs=1e-3), i
    assert r16.amplitude_ratio[0] > 1.1  # the prefactor halves across z = 0.1-0.2


def test_fisher_and_optimiser_refuse_z_nodes(preset, cosmo):
    import dataclasses

    from jaxdipole.design.optimise import OptimiseConfig, make_problem

    # the refusal reads the options only: the preset's default preparation (compiled by
    # other tests) with z_nodes = 4 in place of 1
    prep = dataclasses.replace(jd.prepare(preset, cosmo), options=jd.ForecastOptions(z_nodes=4))
    with pytest.raises(ConfigError, match="'z_nodes' = 4.*bin-centre"):
        jd.run_fisher(prep)
    with pytest.raises(ConfigError, match="'z_nodes' = 4.*bin-centre"):
        make_problem(prep, OptimiseConfig())
    with pytest.raises(ConfigError, match="'z_nodes' = 65"):
        jd.ForecastOptions(z_nodes=65)


@pytest.mark.slow  # 15 s of compilation; the sub-shell forecasts use the same weights
def test_edge_weights(short, cosmo):
    """The slab's pair-level weights: one sub-shell keeps wbar(x) of its pairs (depth.py's
    closed form; 512 Gauss-Legendre nodes on a kinked integrand: 1e-6); a sub-shell deep
    inside the bin keeps all of them; the sub-shells keep their bin's depth; v sums to one
    and u differs from it (the kappa amplitude changes across the bin)."""
    from jaxdipole.dipole.depth import pair_window
    from jaxdipole.dipole.zbins import edge_weights, pair_counts, prepare_sub_shells

    d = np.array([10.0, 40.0, 120.0])
    one = pair_counts(np.array([[0.0, 250.0]]), d, np.array([[2.0]]))[0, 0, 0] / 2.0
    np.testing.assert_allclose(one, np.asarray(pair_window(d / 250.0)), rtol=1e-6)
    edges = np.array([np.linspace(0.0, 250.0, 6)])  # sub-shells of 50 Mpc/h
    m = pair_counts(edges, np.array([10.0]), np.ones((1, 5)))[0].sum(axis=1)[:, 0]
    np.testing.assert_allclose(m[1:4], 1.0, rtol=1e-6)
    assert np.all(m[[0, 4]] < 0.99)
    prep = jd.prepare(short, cosmo, jd.ForecastOptions(z_nodes=4))
    sub, _ = prepare_sub_shells(prep, 4)
    np.testing.assert_allclose(
        np.asarray(sub.integ.depth_mpc_h), np.repeat(np.asarray(prep.integ.depth_mpc_h), 4)
    )
    u, v, _ = edge_weights(prep, sub, 4)
    np.testing.assert_allclose(v.sum(axis=1), 1.0, rtol=1e-12)
    assert not np.allclose(u, v)


@pytest.mark.slow
def test_edge_weighted_average_converges(short, cosmo):
    """The averaged signal converges in the sub-shells (8 -> 16 moves the amplitude by
    2.1e-4, 16 -> 32 by 9e-5; tolerance 1e-3) and falls with d towards the centre value up
    to d = 60 (edge sub-shells lose pairs; beyond, the octupole leakage turns it)."""
    r8, r16 = _fc(short, cosmo, 8), _fc(short, cosmo, 16)
    np.testing.assert_allclose(r8.amplitude_ratio, r16.amplitude_ratio, atol=1e-3)
    ratio = np.asarray(r16.result.xi / r16.centre.xi)
    assert np.all(np.diff(ratio[0, :6]) < 0) and ratio[0, 0] > 1.1


def test_replaced_numbers_are_not_overridden_by_the_laws(preset, cosmo):
    """A survey whose nbar or b was changed after loading (Survey.replace) keeps them as each
    bin's level, the laws giving only the shape within the bin: the sub-shells' counts add
    up to the new nbar's and b D(z) is the new b's constant (they used to follow the
    preset's dN/dz and b0/D and ignore the new values: S/N 12.9 for nbar / 100). For the
    preset itself, whose numbers came from the laws, nothing changes."""
    assert preset.dndz_z_edges is not None and preset.bias_b0 is not None
    nbar = tuple(x / 100 for x in preset.nbar_h3_mpc3)
    b = tuple(x + 0.5 for x in preset.b)
    sub, _ = sub_shells(preset.replace(nbar_h3_mpc3=nbar, b=b), cosmo, 4)
    law, _ = sub_shells(preset, cosmo, 4)
    assert np.ptp(np.asarray(law.nbar_h3_mpc3)[:4]) > 0  # the law varies within a bin
    np.testing.assert_allclose(sub.nbar_h3_mpc3, np.asarray(law.nbar_h3_mpc3) / 100, rtol=1e-13)
    vol = np.asarray(jd.shell_volume_mpc3_h3(cosmo, sub.z_edges[:-1], sub.z_edges[1:], 1.0))
    edges = np.asarray(preset.z_edges)
    vol_bin = np.asarray(jd.shell_volume_mpc3_h3(cosmo, edges[:-1], edges[1:], 1.0))
    counts = (np.asarray(sub.nbar_h3_mpc3) * vol).reshape(4, 4).sum(axis=1)
    np.testing.assert_allclose(counts, np.asarray(nbar) * vol_bin, rtol=1e-12)
    ratio = np.asarray(sub.b) / np.asarray(law.b)
    np.testing.assert_allclose(ratio, np.repeat(np.divide(b, preset.b), 4), rtol=1e-13)


def test_the_full_sky_distance_check_names_the_sub_shell_it_fails_at(preset, cosmo):
    """With --z-nodes the nearest centre the forecast evaluates is the first bin's lowest
    sub-shell's: separations that pass at the bin's centre (0.9 r = 394 Mpc/h at z = 0.15)
    but not at the sub-shell's (298 Mpc/h at z = 0.1125, four nodes) are refused naming
    --z-nodes and the sub-shell's redshift, before any integral."""
    from jaxdipole.dipole.options import ForecastOptions
    from jaxdipole.dipole.prepare import prepare

    s = preset.replace(separations_mpc_h=tuple(np.arange(20.0, 361.0, 20.0)))
    prepare(s, cosmo, ForecastOptions(z_nodes=1))
    with pytest.raises(
        ConfigError, match=r"first bin's lowest sub-shell \('z_nodes' 4: z = 0\.1125\)"
    ):
        prepare(s, cosmo, ForecastOptions(z_nodes=4))
