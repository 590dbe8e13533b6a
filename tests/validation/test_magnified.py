"""The magnified-galaxy simulation check (validation/magnified.py): the mean dipole of boxes
whose galaxies are magnified by the box's own kappa and reselected is eta xi_dip."""

import json

import pytest

from jaxdipole.errors import ConfigError
from jaxdipole.validation.magnified import MagnifiedConfig, run_magnified


@pytest.mark.parametrize(
    "kw,match",
    [
        ({"estimators": ("paper", "fp")}, "estimators"),
        ({"estimators": ()}, "estimators"),
        ({"pool_seed": -1}, "pool_seed"),
        ({"seed": 2**40}, "seed"),
        ({"n_side": 31}, "n_side"),
        ({"bins": ()}, "bins"),
    ],
)
def test_bad_configs_name_the_field(kw, match):
    with pytest.raises(ConfigError, match=match):
        MagnifiedConfig(**kw)


@pytest.mark.slow
def test_mean_dipole_is_the_response_times_xi_and_resumes(tmp_path):
    """100 boxes of 32^3 cells at z = 0.1-0.2: the paper estimator's amplitude agrees with its
    injected response (~0.31) and the likelihood estimator's with 1, each within 3 sigma of
    the two errors combined, while the paper's is far from 1 (the check can tell them
    apart); the noise-free fields give 1. A second call on the same folder reads the boxes
    back and gives the same numbers."""
    cfg = MagnifiedConfig(n_side=32, d_max_mpc_h=60.0, n_realisations=100, chunk=30, shells="paper")
    first = run_magnified(cfg, tmp_path)
    fits = first["cases"][0]["fits"]
    assert all(f["agrees"] for f in fits.values()), fits
    paper = fits["paper"]
    assert 0.2 < paper["response"] < 0.4
    assert (1.0 - paper["amplitude"]) > 5 * paper["amplitude_err"]
    again = run_magnified(cfg, tmp_path)
    assert again == json.loads((tmp_path / "magnified.json").read_text()) == first
