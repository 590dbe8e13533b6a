"""The footprint's pair-count window (sky/window.py): its slab limit, a direct count,
and the forecast option that carries it into the covariance."""

import numpy as np
import pytest

import jaxdipole as jd
from jaxdipole.dipole.depth import aligned_pair_factor, pair_window
from jaxdipole.errors import ConfigError
from jaxdipole.sky.footprint import pixel_index
from jaxdipole.sky.window import footprint_mask_area_deg2, volume_cells, window_profile

# The full sky's shell against the slab: the lattice mask resolves the depth to a cell
# (20 Mpc/h here, 8% of L): measured 0.2-0.6% off (0.6-1.3% at 25 Mpc/h)
SLAB_LIMIT = 0.01


def test_full_sky_shell_is_the_slab_window_far_from_the_observer():
    n_dec = 32
    s, k, _ = window_profile(np.ones(2 * n_dec**2, bool), n_dec, 1500.0, 1750.0, 160.0, 20.0)
    np.testing.assert_allclose(k, pair_window(s / 250.0), rtol=SLAB_LIMIT)
    assert k[0] == 1.0 and np.all(np.diff(k) < 0)


def _patch(n_dec):
    band, col = np.divmod(np.arange(2 * n_dec**2), 2 * n_dec)
    dec = np.degrees(np.arcsin((band + 0.5) / n_dec * 2 - 1))
    ra = (col + 0.5) / (2 * n_dec) * 360
    return (ra < 12) & (dec > 0) & (dec < 12)


def test_window_equals_a_direct_count_on_a_small_volume():
    """Every pair of cells (numerator) and every cell with every lattice lag of each shell
    (denominator), by explicit loops: the FFT sums to rounding."""
    n_dec, cell = 128, 4.0
    pixels = _patch(n_dec)
    s, k, _ = window_profile(pixels, n_dec, 200.0, 230.0, 24.0, cell)
    x = volume_cells(pixels, n_dec, 200.0, 230.0, cell)
    assert 500 < len(x) < 3000
    n = x / np.linalg.norm(x, axis=1, keepdims=True)
    edges = np.arange(0, 24.0 + 2 * cell, cell)
    num = np.zeros(len(edges) - 1)
    for i in range(len(x)):
        r = x - x[i]
        d = np.linalg.norm(r, axis=1)
        ok = d > 0
        b = np.searchsorted(edges, d[ok], side="right") - 1
        mu2 = (r[ok] @ n[i] / d[ok]) ** 2
        keep = b < len(num)
        num += np.bincount(b[keep], weights=mu2[keep], minlength=len(num))
    m = int(edges[-1] / cell) + 1
    g = np.arange(-m, m + 1) * cell
    lag = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    dl = np.linalg.norm(lag, axis=1)
    lag, dl = lag[dl > 0], dl[dl > 0]
    bl = np.searchsorted(edges, dl, side="right") - 1
    u = lag / dl[:, None]
    den = np.array([np.sum((u[bl == j] @ n.T) ** 2) for j in range(len(num))])
    ok = den > 0
    direct = num[ok] / den[ok]
    np.testing.assert_allclose(k[1:], direct[: len(k) - 1], rtol=1e-10)
    # the cells are those whose centres fall in the patch and the radial range
    r = np.linalg.norm(x, axis=1)
    ra = np.degrees(np.arctan2(x[:, 1], x[:, 0])) % 360
    dec = np.degrees(np.arcsin(x[:, 2] / r))
    assert np.all((r >= 200) & (r < 230)) and np.all(pixels[pixel_index(ra, dec, n_dec)])


def test_footprint_refusals(tmp_path):
    with pytest.raises(ConfigError, match=r"'footprint' = 'moon'.*des-decals"):
        jd.ForecastOptions(footprint="moon")
    with pytest.raises(ConfigError, match="depth 'infinite'.*use 'depth' 'slab'"):
        jd.ForecastOptions(footprint="des", depth="infinite")
    with pytest.raises(ConfigError, match="z_nodes 4"):
        jd.ForecastOptions(footprint="des", z_nodes=4)
    bad = tmp_path / "bad.txt"
    bad.write_text("# RA Dec\n10 20\n10 north\n")
    with pytest.raises(ConfigError, match=r"bad.txt, line 3: '10 north'"):
        footprint_mask_area_deg2(str(bad))
    few = tmp_path / "few.txt"
    few.write_text("10 20\n11 21\n")
    with pytest.raises(ConfigError, match="fewer than 3 vertices"):
        footprint_mask_area_deg2(str(few))


def test_polygon_file_area(tmp_path):
    """A square RA 0-20, Dec 0-20 deg: (pi/180) * 20 * (sin 20 deg) sr, to the pixels' edge."""
    f = tmp_path / "square.txt"
    f.write_text("0 0\n20 0\n20 20\n0 20\n")
    exact = np.degrees(1) ** 2 * np.radians(20) * np.sin(np.radians(20))
    assert abs(footprint_mask_area_deg2(str(f)) / exact - 1) < 0.01
    # the same path edited: read afresh, not the cached mask (a 20 x 10 deg rectangle)
    f.write_text("0 0\n20 0\n20 10\n0 10\n")
    half = np.degrees(1) ** 2 * np.radians(20) * np.sin(np.radians(10))
    assert abs(footprint_mask_area_deg2(str(f)) / half - 1) < 0.01


# slow: a forecast compiled with the window and four bins' windows (25 s on 2 cores)
@pytest.mark.slow
def test_forecast_with_a_footprint(preset, cosmo):
    """The footprint's area becomes the survey's; Xi_3 grows by exactly 1/K (it is the
    inverse of the mu^2-weighted pair count); Xi_1 is the unbounded one at the footprint's
    volume, or that times the aligned-pair factor with footprint_xi1_window 'aligned-pair'
    (the other terms unchanged by it, the S/N lower); the options are recorded."""
    fc = jd.forecast(preset, cosmo, footprint="des-decals")
    prep = fc.prepared
    assert prep.survey.area_deg2 == pytest.approx(footprint_mask_area_deg2("des-decals"))
    assert abs(prep.survey.area_deg2 - 1171) < 5  # data/make_overlaps.py's polygon area
    k = np.asarray(prep.integ.pair_window)
    assert k.shape == (preset.n_bins, len(preset.separations_mpc_h))
    assert np.all((k > 0) & (k < 1)) and np.all(np.diff(k, axis=1) < 0)
    slab = jd.forecast(preset.replace(area_deg2=prep.survey.area_deg2), cosmo)
    wbar = np.asarray(
        pair_window(prep.integ.d_eff_mpc_h[None, :] / prep.integ.depth_mpc_h[:, None])
    )
    xi3 = np.einsum("bii->bi", np.asarray(fc.result.terms.xi3))
    xi3_slab = np.einsum("bii->bi", np.asarray(slab.result.terms.xi3))
    np.testing.assert_allclose(xi3 / xi3_slab, wbar / k, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(fc.result.xi), np.asarray(slab.result.xi), rtol=1e-13)
    # Xi_1 has no window by default (footprint_xi1_window 'volume'): the unbounded term at
    # the footprint's volume; 'aligned-pair' puts the pair-count factor on it
    unbounded = jd.forecast(
        preset.replace(area_deg2=prep.survey.area_deg2), cosmo, depth="infinite"
    )
    xi1 = np.asarray(fc.result.terms.xi1)
    np.testing.assert_allclose(xi1, np.asarray(unbounded.result.terms.xi1), rtol=1e-12)
    aligned = jd.forecast(
        preset, cosmo, footprint="des-decals", footprint_xi1_window="aligned-pair"
    )
    factor = np.asarray(aligned_pair_factor(prep.integ.pair_window))
    np.testing.assert_allclose(np.asarray(aligned.result.terms.xi1), factor * xi1, rtol=1e-12)
    for name in ("xi2", "xi3", "xi4"):
        np.testing.assert_array_equal(
            np.asarray(getattr(aligned.result.terms, name)),
            np.asarray(getattr(fc.result.terms, name)),
        )
    assert aligned.snr_all < fc.snr_all
    assert prep.options.as_dict()["footprint_xi1_window"] == "volume"
    assert prep.options.as_dict()["footprint"] == "des-decals"
    assert prep.survey.description.count("through footprint des-decals (1,172 deg^2)") == 1
    again = prep.with_survey(prep.survey)
    assert again.survey == prep.survey


# slow: two forecasts through DES x DECaLS and the Fisher model's eager rebuild (60 s)
@pytest.mark.slow
def test_fisher_rebuild_keeps_the_footprint_windows(preset, cosmo):
    """With a cosmological parameter free the Fisher model rebuilds the k-integrals from the
    cosmology; the footprint's windows are geometry and stay (K, Xi_2's correction and
    Xi_1's window choice): at the fiducial point its covariance is the forecast's, for
    either Xi_1 window."""
    import jax.numpy as jnp

    from jaxdipole.fisher.matrix import FisherSetup, fiducial_values, model

    covs = {}
    for xi1 in ("volume", "aligned-pair"):
        fc = jd.forecast(preset, cosmo, footprint="des-decals", footprint_xi1_window=xi1)
        prep = fc.prepared
        names = ("Omega_c", "b_0")
        th = fiducial_values(names, cosmo, prep.numbers, np.asarray(preset.z_mid))
        setup = FisherSetup(names=names, probe="dipole", noise=prep.options.noise)
        z = jnp.asarray(preset.z_edges)
        _, cov = model(
            jnp.asarray(th), setup, cosmo, prep.numbers, z, prep.integ, None, prep.tables, None
        )
        np.testing.assert_allclose(np.asarray(cov), np.asarray(fc.result.cov), rtol=1e-8)
        covs[xi1] = np.asarray(cov)
    assert np.all(np.einsum("bii->bi", covs["aligned-pair"] - covs["volume"]) > 0)
