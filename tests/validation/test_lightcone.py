"""Light-cone mocks with a footprint (validation/lightcone.py) and the footprint's expected
signal (measure/expectation.py)."""

import numpy as np
import pytest

import jaxdipole as jd
from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.measure.catalogues import SkyCatalogue
from jaxdipole.measure.estimator import MeasureConfig
from jaxdipole.measure.expectation import b0_bias, footprint_expectation
from jaxdipole.measure.footprint import footprint_pixels, pixel_area_deg2
from jaxdipole.measure.geometry import background_table
from jaxdipole.power import linear_power_z0, load_power_emulator
from jaxdipole.validation.lightcone import LightconeConfig, lightcone_mock, nbar_at

SURVEY = jd.load_preset("desi-bgs-lsst-y1")


def _power(k):
    return np.asarray(linear_power_z0(PLANCK18_PAPER, np.asarray(k), load_power_emulator()))


def test_small_mock_counts_and_seed():
    """Randoms number randoms_per_galaxy x the integral of nbar(z) dV over the footprint
    (5 sigma of Poisson plus 2% for the cells cut at the footprint's and the range's edges);
    galaxies as many as the randoms / 3 to 30% (a 1,171 deg^2, 0.1 < z < 0.12 cone, some 2e6
    (Mpc/h)^3, has 10-15% of cosmic variance in its mean density); the same seed, the same catalogues."""
    cfg = LightconeConfig(z_min=0.1, z_max=0.12, cell_mpc_h=12.0, smoothing_mpc_h=18.0)
    numbers, randoms, kappa, info = lightcone_mock(SURVEY, PLANCK18_PAPER, cfg, _power)
    bg = background_table(PLANCK18_PAPER, 0.2)
    z = np.linspace(0.1, 0.12, 3001)
    r, calh = np.interp(z, bg["z"], bg["r"]), np.interp(z, bg["z"], bg["calH"])
    dv_dz_deg2 = r**2 / (calh * (1 + z)) * (np.pi / 180) ** 2
    area = footprint_pixels("des-decals").sum() * pixel_area_deg2(512)
    expected = cfg.randoms_per_galaxy * area * np.trapezoid(nbar_at(SURVEY, bg, z) * dv_dz_deg2, z)
    assert abs(len(randoms) / expected - 1) < 0.02 + 5 / np.sqrt(expected)
    assert abs(len(numbers) * cfg.randoms_per_galaxy / len(randoms) - 1) < 0.3
    assert np.array_equal(kappa.ra_deg, numbers.ra_deg) and info["clipped_fraction"][0] < 0.02
    again = lightcone_mock(SURVEY, PLANCK18_PAPER, cfg, _power)
    assert np.array_equal(again[0].z, numbers.z) and np.array_equal(
        again[2].kappa_hat, kappa.kappa_hat
    )


def test_expectation_of_a_full_sky_shell_is_the_bin_averaged_forecast():
    """Randoms over the full sky with the preset's dN/dz in z = 0.1-0.2: the pair average of
    the full-sky correlation equals the forecast's bin average over 16 sub-shells (its
    depth window, its full-sky coefficients) at d = 20 Mpc/h (measured 1.003 with
    these pairs; 0.998 at 40 Mpc/h, and below the forecast beyond: docs/validation.md,
    "Light-cone mocks with a footprint"; 1%: three times the pair sample's noise; both carry the evolution across the bin, +11% over the bin centre,
    docs/physics.md section 7). An independent route: a Monte Carlo over pairs against
    the forecast's analytic window and pair weights."""
    rng = np.random.default_rng(0)
    n = 200_000
    z = rng.uniform(0.1, 0.2, n)  # dN/dz is constant in the 0.1-wide slice
    ra, dec = rng.uniform(0, 360, n), np.degrees(np.arcsin(rng.uniform(-1, 1, n)))
    randoms = SkyCatalogue(ra, dec, z, np.ones(n))
    d = (20.0,)
    mc = MeasureConfig(z_edges=(0.1, 0.2), d_mpc_h=d, width_mpc_h=20.0)
    bias = b0_bias(SURVEY.bias_b0, PLANCK18_PAPER)
    got = footprint_expectation(
        randoms, PLANCK18_PAPER, mc, bias, _power, n_numbers=20000, n_kappa=n
    )
    drop = ("b_kappa_over_b", "db_kappa_over_b_dz", "response_error_frac", "sigma_kappa_measured")
    one_bin = SURVEY.replace(
        z_edges=(0.1, 0.2),
        b=SURVEY.b[:1],
        nbar_h3_mpc3=SURVEY.nbar_h3_mpc3[:1],
        sigma_kappa=SURVEY.sigma_kappa[:1],
        separations_mpc_h=d,
        **{k: None for k in drop},
    )
    opts = jd.ForecastOptions(depth="slab", sky="full", shell_width_mpc_h=20.0, z_nodes=16)
    xi = np.asarray(jd.forecast(one_bin, options=opts).result.xi)[0]
    np.testing.assert_allclose(got[0], xi, rtol=1e-2)


@pytest.mark.slow
def test_lightcone_mocks_recover_the_footprint_expectation(tmp_path):
    """Eight mocks of the DES x DECaLS footprint (z = 0.1-0.3, 4.5 min on 2 cores): the mean
    of the estimator against the expectation for the randoms' pairs, chi^2 (diagonal, the
    errors of the mean) below 40 for 16 points (p = 7e-4 for 16 independent points; the
    separations are correlated, which widens chi^2's spread but not its mean)."""
    import runpy
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "examples" / "lightcone_check.py"
    main = runpy.run_path(str(script))["main"]
    summary = main(["--mocks", "8", "--out", str(tmp_path)])
    assert summary["mocks"] == 8 and summary["points"] == 16
    assert summary["chi2"] < 40.0
    # resumes: a second call reads every mock and the expectation back
    assert main(["--mocks", "8", "--out", str(tmp_path)])["chi2"] == summary["chi2"]
