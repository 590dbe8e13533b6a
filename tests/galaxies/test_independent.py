"""The independent mock family (galaxies/independent.py): seeded draws, a normalised
density, and a sampler that agrees with the density's exact score."""

import numpy as np
import pytest

from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.errors import ConfigError
from jaxdipole.galaxies.independent import (
    VARIANTS,
    _params,
    independent_mock,
    ln_density,
    true_scores,
)
from jaxdipole.sizes.estimators.response import selected_mask

Z_EDGES = np.array([0.1, 0.2, 0.3, 0.4, 0.5])


@pytest.fixture(scope="module")
def draw():
    """The first variant, selected at r < 19.5 over 25 deg^2 (about 6,500 galaxies)."""
    cat = independent_mock(VARIANTS[0], seed=5, r_max=19.5, area_deg2=25.0)
    return cat.take(selected_mask(cat, Z_EDGES))


# slow: the draw fixture (10 s); the variants' densities stay in the default run
@pytest.mark.slow
def test_draws_are_seeded_and_the_variants_differ(draw):
    a = independent_mock(VARIANTS[0], seed=5, r_max=19.5, area_deg2=25.0)
    c = independent_mock(VARIANTS[1], seed=5, r_max=19.5, area_deg2=25.0)
    np.testing.assert_array_equal(
        a.take(selected_mask(a, Z_EDGES)).r_half_arcsec, draw.r_half_arcsec
    )
    assert len(draw) > 1000 and not np.array_equal(a.mag_g - a.mag_r, c.mag_g - c.mag_r)
    assert float(np.max(a.mag_r)) < 19.5


def test_unknown_variant_is_refused():
    with pytest.raises(ConfigError, match="variant 'nope'"):
        independent_mock("nope")


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("m_abs, z", [(-21.5, 0.15), (-19.0, 0.35)])
def test_density_is_normalised_in_colour_and_size(variant, m_abs, z):
    """exp(ln p0) / phi(M) integrates to 1 over (c, ln R) at fixed (M, z): an independent
    trapezoid quadrature on a fine grid (the Student-t tails beyond +-6 in ln R hold
    < 1e-4 for nu >= 3.5)."""
    import jax.numpy as jnp

    from jaxdipole.galaxies import selection as sel

    p, v, size, _ = _params(variant, 19.5)
    c = jnp.linspace(-0.6, 2.0, 801)
    ln_r = jnp.linspace(-6.0, 8.0, 1401)
    cc, rr = jnp.meshgrid(c, ln_r, indexing="ij")
    dens = jnp.exp(
        ln_density(p, v, size, PLANCK18_PAPER, z, m_abs, cc, rr)
        - sel.log_schechter(p.luminosity_function, m_abs, z)
    )
    total = float(jnp.trapezoid(jnp.trapezoid(dens, ln_r, axis=1), c))
    assert total == pytest.approx(1.0, abs=2e-4)


# slow: 8 s (the exact score's compile); the acceptance tests that use it are slow too
@pytest.mark.slow
def test_exact_score_has_zero_mean_on_the_draws(draw):
    """The sampler and the density (with its selection term) describe the same galaxies:
    the exact score's mean over a selected draw is zero within 4 standard errors per bin."""
    cat = draw
    s = true_scores(VARIANTS[0], cat)
    ib = np.digitize(cat.z, Z_EDGES) - 1
    for i in range(4):
        si = s[ib == i]
        assert abs(si.mean()) < 4 * si.std() / np.sqrt(len(si)), (i, si.mean(), si.std(), len(si))
