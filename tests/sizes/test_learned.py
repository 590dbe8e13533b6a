"""The learned likelihood estimator's refusals (sizes/estimators/learned.py). Its fit and score are
checked on a `jaxdipole kappa` run's own population in tests/sizes/test_kappa.py (default
run): the score's zero mean on the fitted sample and its finite differences."""

import numpy as np
import pytest

from jaxdipole.errors import ConfigError
from jaxdipole.galaxies.catalogue import Catalogue
from jaxdipole.sizes.estimators import learned


@pytest.fixture(scope="module")
def selected():
    """A flux-limited sample stand-in (the refusals come before any fit)."""
    rng = np.random.default_rng(0)
    n = 600
    r = rng.uniform(16.0, 19.5, n)
    return Catalogue(
        z=rng.uniform(0.1, 0.5, n),
        mag_g=r + rng.uniform(0.3, 1.2, n),
        mag_r=r,
        mag_z=np.full(n, np.nan),
        r_half_arcsec=rng.lognormal(0.0, 0.4, n),
        source="stand-in",
    )


def test_too_few_galaxies_are_refused(selected):
    with pytest.raises(ConfigError, match="learned population: 100 galaxies"):
        learned.fit_population(selected.take(np.arange(100)))


def test_a_catalogue_without_g_is_refused_naming_the_band(selected):
    """The mixture models g - r: a catalogue that does not carry g is told so, not that a
    value is non-finite."""
    no_g = dataclasses_replace(selected, mag_g=np.full(len(selected), np.nan))
    with pytest.raises(ConfigError, match=r"no g-band magnitude \(mag_g"):
        learned.fit_population(no_g)


def test_a_non_finite_feature_is_named_with_its_rows(selected):
    z = selected.z.copy()
    r = selected.r_half_arcsec.copy()
    r[[3, 7]] = 0.0  # ln R = -inf
    with pytest.raises(
        ConfigError, match=r"2 of \d+ galaxies have a non-finite ln R_kpc .*\[3, 7\]"
    ):
        learned.fit_population(dataclasses_replace(selected, z=z, r_half_arcsec=r))


def dataclasses_replace(cat, **columns):
    import dataclasses

    return dataclasses.replace(cat, **columns)
