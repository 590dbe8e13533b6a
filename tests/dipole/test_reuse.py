"""A new survey is an input, not a recompile: the Bessel tables as an explicit input
(Separations), the value-keyed memo of the preparation (_memo.py) and the compiled calls
of jd.forecast reused across surveys of the same shapes, with the numbers of fresh calls."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxdipole as jd
from jaxdipole._memo import Memo, Traced, digest
from jaxdipole.dipole import pipeline
from jaxdipole.dipole import prepare as prep_mod
from jaxdipole.dipole.quadrature import make_separations
from jaxdipole.errors import ConfigError


def _surveys(preset, n=10, seed=3):
    """Surveys that differ from the preset in area, nbar, b and sigma_kappa (same shapes)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        scale = rng.uniform(0.6, 1.4, size=(4, preset.n_bins))
        out.append(
            preset.replace(
                area_deg2=float(preset.area_deg2 * rng.uniform(0.3, 2.0)),
                nbar_h3_mpc3=tuple(np.asarray(preset.nbar_h3_mpc3) * scale[0]),
                b=tuple(np.asarray(preset.b) * scale[1]),
                sigma_kappa=tuple(np.asarray(preset.sigma_kappa) * scale[2]),
            )
        )
    return out


def test_ten_surveys_reuse_the_compiled_forecast_and_match_fresh_calls(preset):
    surveys = _surveys(preset)
    first = jd.forecast(surveys[0])
    first.environment  # noqa: B018  (compiled once too)
    compiled = (
        pipeline._centre._cache_size(),
        pipeline._environment_terms._cache_size(),
        prep_mod._integrals_of._cache_size(),
    )
    hits = prep_mod._INTEGRALS.hits
    later = [jd.forecast(s) for s in surveys[1:]]
    envs = [fc.environment["snr"] for fc in later]
    assert (
        pipeline._centre._cache_size(),
        pipeline._environment_terms._cache_size(),
        prep_mod._integrals_of._cache_size(),
    ) == compiled
    assert prep_mod._INTEGRALS.hits - hits == len(later)  # the integrals were not rebuilt
    assert len({round(fc.snr_all, 9) for fc in later}) == len(later)  # the surveys differ
    prep_mod.clear_caches()
    for s, fc, env in list(zip(surveys[1:], later, envs))[:3]:
        fresh = jd.forecast(s)
        np.testing.assert_allclose(fresh.snr_bins, fc.snr_bins, rtol=1e-13)
        np.testing.assert_allclose(fresh.environment["snr"], env, rtol=1e-13)
        np.testing.assert_allclose(
            np.asarray(fresh.result.cov), np.asarray(fc.result.cov), rtol=1e-13
        )


def test_separations_equal_the_tables_built_inside_the_kernels(preset):
    fc = jd.forecast(preset)  # the default options: compiled by the test above
    tables, z = fc.prepared.tables, jnp.asarray(preset.z_edges)
    d = jnp.asarray(preset.separations_mpc_h)
    seps = prep_mod.separations(tables, preset.separations_mpc_h)
    # the public jitted integrals, once with bare separations, once with their tables
    built = prep_mod.integrals(jd.PLANCK18_PAPER, z, d, tables)
    given = prep_mod.integrals(jd.PLANCK18_PAPER, z, seps, tables)
    for name in ("i_nu", "i_pp", "i_k2p", "i_oct", "sky_b"):
        np.testing.assert_allclose(getattr(given, name), getattr(built, name), rtol=1e-13)
    np.testing.assert_allclose(given.i_pp, fc.integ.i_pp, rtol=1e-13)
    other = make_separations(tables.kgrid, d, 5.0, orders=(1, 3))
    with pytest.raises(ConfigError, match="shell width 5.0"):
        prep_mod.kernels(jd.PLANCK18_PAPER, z, other, tables)
    with pytest.raises(ConfigError, match="j0 table was not built"):
        other.table(0)


def test_memo_is_keyed_by_value_and_never_keeps_a_tracer():
    calls = []

    def build(x, name):
        calls.append(1)
        return 2 * x

    memo = Memo(build, size=2)
    assert float(memo(jnp.asarray(1.5), "a")) == 3.0
    assert float(memo(np.asarray(1.5), "a")) == 3.0  # same value, same key
    assert len(calls) == 1 and memo.hits == 1
    memo(jnp.asarray(2.0), "a"), memo(jnp.asarray(3.0), "a")  # evicts the oldest
    memo(jnp.asarray(1.5), "a")
    assert len(calls) == 4
    out = jax.jit(lambda x: memo(x, "a"))(jnp.asarray(7.0))
    assert float(out) == 14.0 and len(memo._table) == 2  # built, not stored
    with pytest.raises(Traced):
        jax.jit(lambda x: digest(x))(1.0)
