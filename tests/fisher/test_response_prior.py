"""The kappa response's prior (survey.response_prior_frac): the calibration's error scales
with the survey's area, its verified floor does not, and every command that uses it
(fisher through a footprint or a config, the optimiser at each design) takes it at its
own area and records what it is made of."""

import jax
import numpy as np
import pytest

from jaxdipole.errors import ConfigError
from jaxdipole.survey import response_prior_frac


def test_the_law_and_its_limits():
    """At the area the error was measured over the prior is the error and the floor in
    quadrature; a survey four times larger halves the statistical part; without a floor it
    is the statistical part alone; a huge survey tends to the floor."""
    err, floor = np.array([0.02, 0.05]), np.array([0.01, 0.0])
    np.testing.assert_allclose(response_prior_frac(err, 300.0, floor, 300.0), np.hypot(err, floor))
    np.testing.assert_allclose(
        response_prior_frac(err, 300.0, floor, 1200.0), np.hypot(err / 2, floor), rtol=1e-15
    )
    np.testing.assert_allclose(response_prior_frac(err, 300.0, None, 75.0), 2 * err, rtol=1e-15)
    np.testing.assert_allclose(response_prior_frac(err, 300.0, floor, 3e10), floor, atol=1e-5)


def test_the_laws_area_gradient_matches_finite_differences():
    err, floor = np.array([0.02, 0.05]), np.array([0.01, 0.003])

    def f(a):
        return response_prior_frac(err, 300.0, floor, a)

    g = np.asarray(jax.jacfwd(f)(2000.0))
    h = 1e-3
    fd = (np.asarray(f(2000.0 + h)) - np.asarray(f(2000.0 - h))) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=1e-7)


def test_the_survey_takes_the_prior_at_its_own_area_and_refuses_a_part_alone(preset):
    """The preset's prior is the law at its area; the same survey through a smaller area
    (a footprint's, a config's) has a wider one; an area or floor with no error is refused."""
    p = preset
    assert p.response_error_frac is not None
    ref = p.area_deg2 if p.response_area_deg2 is None else p.response_area_deg2
    floor = None if p.response_floor_frac is None else np.asarray(p.response_floor_frac)
    np.testing.assert_allclose(
        p.response_prior,
        response_prior_frac(np.asarray(p.response_error_frac), ref, floor, p.area_deg2),
    )
    small = p.replace(area_deg2=p.area_deg2 / 4)
    assert np.all(small.response_prior > p.response_prior)
    rec = small.response_prior_record()
    assert (
        rec["area_deg2"] == p.area_deg2 / 4 and rec["prior_frac"] == small.response_prior.tolist()
    )
    none = p.replace(response_error_frac=None, response_area_deg2=None, response_floor_frac=None)
    assert none.response_prior is None and none.response_prior_record() is None
    # the bins that free an amplitude: an error or a floor there
    assert p.response_prior_bins == (0, 1, 2, 3) and none.response_prior_bins == ()
    some = p.replace(
        response_error_frac=(0.0, 0.0, 0.1, 0.1), response_floor_frac=(0.0, 0.01, 0.0, 0.0)
    )
    assert some.response_prior_bins == (1, 2, 3)
    assert list(np.flatnonzero(some.response_prior > 0)) == [1, 2, 3]
    with pytest.raises(ConfigError, match="'response_floor_frac'.*give response_error_frac too"):
        none.replace(response_floor_frac=(0.01,) * 4)
    with pytest.raises(ConfigError, match="'response_area_deg2' = 0.0"):
        p.replace(response_area_deg2=0.0)


def test_fisher_takes_the_prior_at_the_surveys_area_and_records_it(preset, cosmo):
    """run_fisher's A_i priors are the survey's prior at its area (here a quarter of the
    preset's, as a footprint or a config gives it), and the output records the law's parts."""
    from jaxdipole.dipole.prepare import prepare
    from jaxdipole.fisher.run import run_fisher

    small = preset.replace(area_deg2=preset.area_deg2 / 4)
    res = run_fisher(prepare(small, cosmo), probes=("dipole",), growths=("f",))
    priors = res["sets"]["f_dipole"]["priors"]
    np.testing.assert_allclose(
        [priors[f"A_{i}"] for i in range(4)], small.response_prior, rtol=1e-15
    )
    rc = res["response_calibration"]
    assert rc["included"] and rc["response_prior"] == small.response_prior_record()
    assert rc["response_error_frac"] == small.response_prior.tolist()


def test_the_optimiser_widens_the_prior_with_a_smaller_design(preset, cosmo):
    """At each design the optimiser's A_i prior is the law at the design's area; a brighter
    limit (a larger area at the same number of spectra) narrows it."""
    from jaxdipole.design.optimise import (
        OptimiseConfig,
        make_problem,
        numbers_for_design,
        response_prior_at_design,
    )
    from jaxdipole.dipole.prepare import prepare

    prob = make_problem(prepare(preset, cosmo), OptimiseConfig(objective="sigma_f"))
    fid = numbers_for_design(19.5, preset.l_p_mpc_h, prob)
    bins, widths = response_prior_at_design(prob, fid)
    assert bins == (0, 1, 2, 3)
    np.testing.assert_allclose(np.asarray(widths), preset.response_prior, rtol=1e-10)
    faint = numbers_for_design(20.0, preset.l_p_mpc_h, prob)
    assert float(faint.area_deg2) < preset.area_deg2
    _, wider = response_prior_at_design(prob, faint)
    ref = preset.area_deg2 if preset.response_area_deg2 is None else preset.response_area_deg2
    floor = None if preset.response_floor_frac is None else np.asarray(preset.response_floor_frac)
    np.testing.assert_allclose(
        np.asarray(wider),
        response_prior_frac(
            np.asarray(preset.response_error_frac), ref, floor, float(faint.area_deg2)
        ),
        rtol=1e-10,
    )
    assert np.all(np.asarray(wider) > np.asarray(widths))
