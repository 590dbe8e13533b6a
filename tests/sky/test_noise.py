"""The exact kappa-noise covariance of a catalogue measurement (sky/noise.py)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from jaxdipole.sky.noise import noise_covariance
from jaxdipole.validation.estimator import bin_membership


def test_noise_covariance_is_the_explicit_sum_over_objects():
    """Objects at cell centres: the FFT fields F_b equal explicit sums over every
    (number-count or random, kappa) pair to rounding."""
    rng = np.random.default_rng(4)
    cell, d, width = 4.0, np.array([8.0, 16.0, 24.0]), 8.0
    centre = np.array([300.0, 200.0, 400.0])

    def lattice(n):
        return centre + cell * rng.integers(0, 12, size=(n, 3)).astype(float)

    x = np.concatenate([lattice(200), lattice(400)])
    w = np.concatenate([np.ones(200), -0.5 * np.ones(400)])
    los = x / np.linalg.norm(x, axis=1, keepdims=True)
    y = lattice(150)
    v_sigma2 = rng.uniform(0.1, 0.3, len(y))
    norm = rng.uniform(1.0, 2.0, len(d))
    got = noise_covariance(x, los, w, y, v_sigma2, norm, d, width, cell)
    f = np.zeros((len(d), len(y)))
    for j, yj in enumerate(y):
        r = yj - x
        s = np.linalg.norm(r, axis=1)
        ok = s > 0
        b = bin_membership(s[ok], d, width)
        mu = np.einsum("ia,ia->i", r[ok], los[ok]) / s[ok]
        keep = b < len(d)
        f[:, j] = np.bincount(b[keep], weights=(w[ok] * mu)[keep], minlength=len(d))
    direct = (f * v_sigma2) @ f.T / np.outer(norm, norm)
    np.testing.assert_allclose(got, direct, rtol=1e-10, atol=1e-12 * np.abs(direct).max())


def _example(name):
    """examples/NAME.py as a module (the examples double as the slow tests)."""
    path = Path(__file__).resolve().parents[2] / "examples" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# slow: two Poisson catalogues of 57k galaxies and 172k randoms on DES x DECaLS and two
# forecasts (40 s)
@pytest.mark.slow
def test_footprint_xi3_is_the_catalogue_noise_variance():
    """examples/footprint_noise_check.py: the noise variance's mean over positions (the
    catalogue's mu^2-weighted pair counts) is the forecast's Xi_3 with the footprint to 2%
    (measured 0.2-0.9% with 4 catalogues: the window's lattice, 1%; the pair counts'
    Poisson scatter), and 1.15-2.5x the slab's; the realised variance within 25% (measured
    1-3% over 4 catalogues; one catalogue scatters by up to 23% at d = 160, two by ~15%)."""
    mod = _example("footprint_noise_check")
    runs = [mod.run(seed=s) for s in (1, 2)]
    xi3 = runs[0][3]
    mean_var = np.mean([r[2] for r in runs], axis=0)
    var = np.mean([r[1] for r in runs], axis=0)
    np.testing.assert_allclose(mean_var / xi3["footprint"], 1.0, atol=0.02)
    assert np.all(mean_var / xi3["slab"] > 1.1)
    np.testing.assert_allclose(var / xi3["footprint"], 1.0, atol=0.25)


# slow: four light-cone mocks of DES x DECaLS (35 s each) and six forecasts
@pytest.mark.slow
def test_footprint_noise_covariance_describes_the_mocks():
    """The light-cone covariance check (validation/lightcone_covariance.py) with 4 mocks: the mocks' exact kappa-noise
    variance (Xi_2 + Xi_3 for their positions) against the forecast with the footprint.
    Where the footprint keeps most pairs (d = 20 Mpc/h) it agrees within 3 errors and 10%
    (64 mocks: 1.06 +- 0.03, 0.99 +- 0.02); over d = 20-160 the kept-shell window of Xi_2
    (the default) is within 25% of the mocks on average and closer to them than the
    aligned-pair window, which overstates Xi_2 (64 mocks: 0.82 and 0.82 at d = 160 against
    0.60 and 0.65; four mocks scatter by up to 20% at d = 160; docs/physics.md section 13)."""
    from jaxdipole.validation import lightcone_covariance as lc

    runs = lc.run_mocks(4, lc.LightconeCovarianceConfig())
    ratios = lc.compare(runs, lc.forecast_terms("des-decals", 12.0, 8.0))
    shells, err = ratios["footprint"]["noise"]
    aligned, _ = ratios["aligned-pair"]["noise"]
    assert np.all(np.abs(shells[:, 0] - 1) < 3 * err[:, 0] + 0.1)
    assert np.all(np.abs(shells.mean(axis=1) - 1) < 0.25)
    assert np.all(np.abs(shells.mean(axis=1) - 1) < np.abs(aligned.mean(axis=1) - 1))
    assert np.all(aligned < 1 + 3 * err)
