"""Light-cone mocks with a footprint (validation/lightcone.py) and the footprint's expected
signal (measure/expectation.py)."""

import numpy as np
import pytest

import jaxdipole as jd
from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.power import linear_power_z0, load_power_emulator
from jaxdipole.sky.footprint import footprint_pixels, pixel_area_deg2
from jaxdipole.sky.geometry import background_table
from jaxdipole.validation.lightcone import (
    LightconeConfig,
    _fields,
    _grid_for_cone,
    _reachable_cells,
    _sample,
    lightcone_mock,
    nbar_at,
)

SURVEY = jd.load_preset("desi-bgs-lsst-y1")


def _power(k):
    return np.asarray(linear_power_z0(PLANCK18_PAPER, np.asarray(k), load_power_emulator()))


def test_fields_with_one_line_of_sight_are_the_local_fields_projected():
    """The plane-parallel pieces (a a T, a . u with one axis a for every cell) against the
    local ones from the same draw, on a 20^3 grid of 25 Mpc/h cells 300 Mpc/h away: over
    the three coordinate axes, sum_a (e_a e_a T) is the trace of T_ij = IFFT[-k_i k_j / k^2
    W delta], i.e. -delta_W (the k = 0 mode is zero), and sum_a n_a (e_a . u) is n . u, to
    rounding; with a = n of one cell, a a T and a . u equal n n T and n . u there."""
    cfg = LightconeConfig(cell_mpc_h=25.0, smoothing_mpc_h=30.0, seed=4)
    origin, shape = np.array([300.0, -250.0, -250.0]), (20, 20, 20)
    power = lambda k: 2e4 * (k / 0.02) / (1 + (k / 0.02) ** 3)  # noqa: E731 (any shape)
    runs = [_fields(cfg, PLANCK18_PAPER, origin, shape, power, axis=a) for a in np.eye(3)]
    delta_w, nnt, nu, r = runs[0][:4]
    for run in runs[1:]:
        assert all(np.array_equal(a, b) for a, b in zip(run[:4], runs[0][:4]))
    scale = np.abs(delta_w).max()
    assert np.abs(sum(run[4] for run in runs) + delta_w).max() < 1e-12 * scale
    centres = [origin[a] + cfg.cell_mpc_h * (np.arange(shape[a]) + 0.5) for a in range(3)]
    x = np.stack(np.meshgrid(*centres, indexing="ij"), axis=-1)
    n = x / r[..., None]
    projected = sum(n[..., a] * run[5] for a, run in enumerate(runs))
    assert np.abs(projected - nu).max() < 1e-12 * np.abs(nu).max()
    cell = (3, 11, 17)
    one = _fields(cfg, PLANCK18_PAPER, origin, shape, power, axis=n[cell])
    assert np.isclose(one[4][cell], nnt[cell], rtol=1e-12, atol=1e-14 * scale)
    assert np.isclose(one[5][cell], nu[cell], rtol=1e-12)


@pytest.mark.parametrize("footprint", ["des-decals", "desi-lsst-proxy"])
def test_the_draw_skips_only_cells_that_cannot_reach_the_cone(footprint):
    """The sampler places objects only in the cells _reachable_cells keeps (a speed-up: the
    light cone's cube is mostly outside the footprint) and must keep exactly the objects a
    draw over every cell keeps: the same positions, cells and order from the same stream, on
    a dense draw (30 objects per cell, millions in all) of a 0.1 < z < 0.12 cone in 14 Mpc/h
    cells, a cube in which the mask drops most cells."""
    cell = 14.0
    cfg = LightconeConfig(footprint=footprint, z_min=0.1, z_max=0.12, cell_mpc_h=cell)
    bg = background_table(PLANCK18_PAPER, 0.2)
    table = (bg["z"], bg["r"])
    r_lo, r_hi = (float(np.interp(z, *table)) for z in (0.1, 0.12))
    origin, shape = _grid_for_cone(cfg, r_lo, r_hi, margin=2 * cell)
    reach = _reachable_cells(origin, shape, cell, footprint, r_lo, r_hi)
    assert 0.02 < reach.mean() < 0.6, reach.mean()
    rate = np.full(shape, 30.0)
    args = (origin, shape, cell, footprint, r_lo, r_hi, table)
    fast = _sample(np.random.default_rng(3), rate, *args, reach)
    every = _sample(np.random.default_rng(3), rate, *args, np.ones_like(reach))
    assert len(fast[3]) > 10_000
    for a, b in zip(fast, every):
        assert np.array_equal(a, b)


@pytest.mark.slow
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


@pytest.mark.slow
def test_lightcone_mocks_recover_the_footprint_expectation(tmp_path):
    """Sixteen mocks of the DES x DECaLS footprint (z = 0.1-0.3, 30 min on 2 cores): per bin,
    the mocks' mean amplitude relative to the expectation for the randoms' pairs
    (A = sum xi E / sum E^2 per mock, its error from the mocks' scatter, which holds the
    separations' correlations) is 1 within 3 errors, and chi^2 (diagonal, errors of the
    mean) is below 40 for the 16 points. Measured: A = 1.038 +- 0.062 and 0.948 +- 0.073,
    chi^2 9.4 (docs/validation.md). Eight mocks are too few: on 1,171 deg^2 the field's
    sample variance makes the per-mock amplitude scatter by 0.25-0.3, and eight draws
    underestimate it (on the earlier, thin grid the first eight gave 0.85 +- 0.06, the next
    eight 1.13 +- 0.11)."""
    summary = jd.lightcone_signal_check(16, out=tmp_path)
    assert summary["mocks"] == 16 and summary["points"] == 16
    amplitude, error = np.asarray(summary["amplitude"]), np.asarray(summary["amplitude_error"])
    assert np.all(np.abs(amplitude - 1) < 3 * error), (amplitude, error)
    assert summary["chi2"] < 40.0
    # resumes: a second call reads every mock and the expectation back
    assert jd.lightcone_signal_check(16, out=tmp_path)["chi2"] == summary["chi2"]


# slow: 64 light-cone lattices of DES x DECaLS (8 min on 2 cores) and five forecasts
@pytest.mark.slow
def test_lattice_cosmic_variance(tmp_path):
    """The lattice's cosmic-variance check (validation/lightcone_cosmic_variance.py) on 64
    realisations, each variance ratio tested
    against the window a right model leaves with probability 1e-3 (tests/tolerances.py,
    variance_ratio_window: 0.52-1.69 for 64): on the periodic cube the forecast's unbounded
    Xi_1 is the estimator's variance (measured 0.82-1.17 at every d); through the
    footprint, in the second bin, no window on Xi_1 (the default 'volume') is right
    (0.96-1.06) and closer than the aligned-pair factor, which the window excludes at
    d = 160 (0.30) and in the lowest bin at d >= 120 (0.11-0.17); the bin's evolution
    raises the lowest bin's Xi_1 beyond the window of a uniform bin (mock / uniform
    1.67-2.14)."""
    from jaxdipole.validation.lightcone_cosmic_variance import VARIANTS
    from tests.tolerances import variance_ratio_window

    n = 64
    lo, hi = variance_ratio_window(n)
    res = jd.lightcone_cosmic_variance_check(n, out=tmp_path)
    xi = res["xi"]
    assert xi.shape == (n, len(VARIANTS), 2, 8)
    var = dict(zip(VARIANTS, res["variance"]))
    models = res["models"]
    periodic = var["periodic"] / models["unbounded at the cube's volume"]
    assert lo < periodic.mean() < hi, periodic
    volume_ratio = var["plane-parallel"] / models["footprint"]
    aligned = var["plane-parallel"] / models["footprint, aligned-pair Xi_1"]
    assert lo < volume_ratio[1].mean() < hi, volume_ratio
    assert abs(volume_ratio[1].mean() - 1) < abs(aligned[1].mean() - 1)
    assert aligned[1, -1] < lo and np.all(aligned[0, -3:] < lo), aligned
    assert (var["mock"][0] / var["uniform"][0]).mean() > hi
    # resumable: a second call reads the realisations back
    again = jd.lightcone_cosmic_variance_check(n, out=tmp_path)["xi"]
    np.testing.assert_array_equal(again, xi)
