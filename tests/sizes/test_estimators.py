"""What the size stage hands the forecast: per kappa estimator, the response, its error and
sigma_kappa_effective = total / abs(response) (sizes/estimators/summary.py), read by
``jaxdipole forecast --sigma-kappa FILE [--estimator NAME]``."""

import copy
import dataclasses
import json

import numpy as np
import pytest

from jaxdipole.cli import main
from jaxdipole.errors import ConfigError
from jaxdipole.galaxies.catalogue import Catalogue
from jaxdipole.galaxies.mock import bgs_mock
from jaxdipole.sizes.estimators.sigma_kappa_file import read_sigma_kappa
from jaxdipole.sizes.estimators.summary import estimator_summary

Z = (0.1, 0.2, 0.3, 0.4, 0.5)


# slow: 29 s cold
@pytest.mark.slow
def test_mock_gets_paper_and_optimal_from_the_galaxy_model():
    total = [0.5, 0.47, 0.47, 0.48]
    est = estimator_summary(Z, total, [0.001] * 4, "auto", is_mock=True)
    assert list(est["estimators"]) == ["paper", "optimal", "optimal-sigma-v"]
    assert est["method"] == "model" and est["default_estimator"] == "optimal"
    paper, optimal = est["estimators"]["paper"], est["estimators"]["optimal"]
    for t, row in zip(total, paper):
        assert row["informative"]
        np.testing.assert_allclose(
            row["sigma_kappa_effective"], t / abs(row["response"]), rtol=1e-12
        )
    assert all(r["response"] == 1.0 for r in optimal)
    # the likelihood estimator beats the paper's in every bin on the mock
    assert all(
        o["sigma_kappa_effective"] < p["sigma_kappa_effective"] for o, p in zip(optimal, paper)
    )


def test_injection_for_a_deep_user_catalogue_and_the_none_fallback():
    rng = np.random.default_rng(4)
    n = 20_000
    m = rng.uniform(15.0, 20.0, n)
    deep = Catalogue(
        z=rng.uniform(0.1, 0.5, n),
        mag_g=m + 0.7,
        mag_r=m,
        mag_z=m - 0.4,
        r_half_arcsec=np.full(n, 0.8),
        source="deep",
    )
    est = estimator_summary(
        Z, [0.4] * 4, [0.0] * 4, "injection", is_mock=False, deep_catalogue=deep, n_boot=3
    )
    assert est["method"] == "injection" and list(est["estimators"]) == ["paper", "invariant"]
    assert "sigma_v_km_s" in est["not_measured"]["fundamental-plane"]
    np.testing.assert_allclose([r["response"] for r in est["estimators"]["paper"]], 1.0, rtol=1e-10)
    # the log estimator: (ln 1.02 - ln 0.98) / 0.04 = 1 + kappa^2 / 3
    np.testing.assert_allclose(
        [r["response"] for r in est["estimators"]["invariant"]], 1.0, rtol=2e-4
    )
    shallow = deep.take(deep.mag_r < 19.5)
    est = estimator_summary(Z, [0.4] * 4, [0.0] * 4, "none", is_mock=False, deep_catalogue=shallow)
    assert est["method"] == "none"
    assert [r["sigma_kappa_effective"] for r in est["estimators"]["paper"]] == [0.4] * 4
    # a catalogue's default is the data response, from the observed selection alone: for
    # sizes that do not depend on luminosity R / <R>_cell and ln R respond with 1 (to the
    # extrapolation's O(k^2), 1e-3), exactly as by injection; the learned estimator needs
    # more than 200 galaxies per fit and says so when it cannot (the slow test below fits it)
    est = estimator_summary(
        Z,
        [0.4] * 4,
        [0.0] * 4,
        "auto",
        is_mock=False,
        deep_catalogue=shallow.take(np.arange(150)),
        n_boot=3,
    )
    assert est["method"] == "data" and set(est["estimators"]) == {"paper"}
    assert "needs more than 200" in est["not_measured"]["learned"]
    assert "no redshift cell has 50 galaxies" in est["not_measured"]["invariant"]
    np.testing.assert_allclose([r["response"] for r in est["estimators"]["paper"]], 1.0, atol=1e-3)
    with pytest.raises(ConfigError, match="model.*built-in mock only"):
        estimator_summary(Z, [0.4] * 4, [0.0] * 4, "model", is_mock=False)
    with pytest.raises(ConfigError, match="injection.*must reach past"):
        estimator_summary(
            Z, [0.4] * 4, [0.0] * 4, "injection", is_mock=False, deep_catalogue=shallow
        )


def _file(tmp_path, estimators=True):
    rows = lambda eta, err: [  # noqa: E731
        {
            "response": e,
            "response_error": de,
            "sigma_kappa_total": 0.5,
            "sigma_kappa_effective": None if abs(e) <= 3 * de else 0.5 / abs(e),
            "informative": abs(e) > 3 * de,
            "response_from": "test",
        }
        for e, de in zip(eta, err)
    ]
    data = {"z_edges": list(Z), "bins": [{"sigma_kappa_total": 0.5} for _ in range(4)]}
    if estimators:
        data.update(
            default_estimator="paper",
            estimators={
                "paper": rows([0.3, 0.01, -0.2, 0.5], [0.01, 0.01, 0.01, 0.01]),
                "optimal": rows([1.0] * 4, [0.003] * 4),
            },
        )
    path = tmp_path / "sigma_kappa.json"
    path.write_text(json.dumps(data))
    return path


def test_forecast_reads_the_effective_values_and_flags_bins_without_information(tmp_path, capsys):
    path = _file(tmp_path)
    sig, what, dead, _ = read_sigma_kappa(path, Z)
    assert dead == [1] and "paper" in what
    np.testing.assert_allclose(sig[[0, 2, 3]], [0.5 / 0.3, 0.5 / 0.2, 1.0])
    sig, _, dead, _ = read_sigma_kappa(path, Z, "optimal")
    assert dead == [] and np.allclose(sig, 0.5)
    (tmp_path / "old").mkdir()
    old = _file(tmp_path / "old", estimators=False)
    sig, what, _, _ = read_sigma_kappa(old, Z)
    assert np.allclose(sig, 0.5) and "eta = 1" in what
    with pytest.raises(ConfigError, match="drop 'estimator'"):
        read_sigma_kappa(old, Z, "paper")
    out = tmp_path / "f"
    assert main(["forecast", "--sigma-kappa", str(path), "--no-figures", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "z bin 1: the estimator's response is below 3 times its error" in err
    meta = json.loads((out / "forecast.json").read_text())
    assert meta["bins"][1]["total_snr"] < 1e-3 < meta["bins"][0]["total_snr"]
    assert "estimator 'paper'" in meta["survey_description"]
    assert (
        main(["forecast", "--sigma-kappa", str(path), "--estimator", "best", "--out", str(out)])
        == 2
    )
    assert "'estimator' (--estimator) = 'best'" in capsys.readouterr().err


@pytest.mark.slow
def test_data_response_summary_fits_the_learned_estimator():
    """`jaxdipole sizes --response data` on a deep mock catalogue (r < 19.8, cut to 19.5 by
    the stage): the learned estimator is fitted to its selection and its response measured
    from it, informative in the two lowest bins, and it is the default (the most kappa
    information of the estimators every galaxy allows). The response is the one its own
    calibration has: against two-sided injection of +-0.02 into the same deep galaxies with
    that calibration (sizes/calibration.paired_response), within RESPONSE_VS_INJECTION_SIGMA
    errors of the paired bootstrap of their difference (measured: errors 0.053 and 0.075,
    pulls 0.28 and 1.50 in the two lowest bins at 60 deg^2),
    and equal to the paired design's data response (the plumbing, 1e-8)."""
    from jaxdipole.data.make_response_prior import deep_draw
    from jaxdipole.sizes.estimators.calibration import paired_response
    from jaxdipole.sizes.estimators.learned import learned_estimator
    from jaxdipole.sizes.estimators.response import selected_mask
    from tests.tolerances import RESPONSE_VS_INJECTION_SIGMA

    deep = deep_draw("bgs-mock", 5, 60.0)
    est = estimator_summary(
        Z, [1.0] * 4, [0.0] * 4, "data", is_mock=True, deep_catalogue=deep, n_boot=5
    )
    rows = est["estimators"]["learned"]
    assert est["default_estimator"] == "learned"
    assert all(r["informative"] for r in rows[:2]), rows
    base = deep.take(selected_mask(deep, np.asarray(Z), 19.5))
    learned = learned_estimator(m_lim=19.5, seed=0)
    res = paired_response(deep, Z, learned, learned.calibrate(base, np.asarray(Z)))
    reported = np.array([r["response"] for r in rows])
    np.testing.assert_allclose(reported, res.data, rtol=1e-8)
    pull = (res.data - res.truth)[:2] / res.difference_error[:2]
    assert np.all(np.abs(pull) < RESPONSE_VS_INJECTION_SIGMA), (pull, res.difference_error)


# slow: 45 s cold (two compiles of the information quadrature and one of the scores)
@pytest.mark.slow
def test_magnitudes_and_colours_alone_carry_less_information():
    """The (m_r, colour) marginal's information is below the full likelihood's in every bin
    (Cramer-Rao: fewer observables) and most of it (the score's magnitude term; coarse
    quadrature, the same for both), and its score ignores the sizes."""
    import jaxdipole as jd
    from jaxdipole.galaxies import selection as sel
    from jaxdipole.galaxies.mock import load_mock_params
    from jaxdipole.sizes.estimators.optimal import galaxy_scores, information_per_bin

    p = sel.model_arrays(load_mock_params())
    z = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    q = dict(n_per_bin=2, n_m=200, n_u=6, n_v=6)
    f = np.asarray(information_per_bin(p, jd.PLANCK18_PAPER, z, 19.5, **q)[0])
    f_mc = np.asarray(information_per_bin(p, jd.PLANCK18_PAPER, z, 19.5, with_sizes=False, **q)[0])
    assert np.all(f_mc < f) and np.all(f_mc > 0.6 * f), f_mc / f
    cat = bgs_mock(seed=3, area_deg2=0.5)
    cat = cat.take(np.flatnonzero((cat.z > 0.1) & (cat.z < 0.5))[:50])
    twice = dataclasses.replace(cat, r_half_arcsec=2 * cat.r_half_arcsec)
    a = galaxy_scores(p, jd.PLANCK18_PAPER, cat, use_sizes=False)
    np.testing.assert_array_equal(a, galaxy_scores(p, jd.PLANCK18_PAPER, twice, use_sizes=False))
    assert not np.allclose(
        galaxy_scores(p, jd.PLANCK18_PAPER, cat), galaxy_scores(p, jd.PLANCK18_PAPER, twice)
    )


@pytest.mark.parametrize(
    "change, match",
    [
        ({"response": float("nan")}, r"bin 0: response nan must be finite"),
        ({"response_error": -0.01}, r"bin 0: response error -0.01 must be finite and >= 0"),
        ({"response": 0.0}, r"bin 0: 'informative' = true but \|response\| / error = 0 "),
        (
            {"response": 0.0, "response_error": 0.0},
            r"'informative' = true but response 0.0 \+- 0 \(\|response\| / error is undefined\)",
        ),
        ({"informative": False}, r"bin 0: 'informative' = false but \|response\| / error = 30"),
        ({"informative": "yes"}, r"bin 0: 'informative' = 'yes' must be true or false"),
        ({"response_error": None}, r"bin 0: 'informative' = true with response 0.3 but no error"),
        ({"sigma_kappa_effective": 0.5}, r"bin 0: sigma_kappa_effective 0.5 is not"),
        ({"response": "0.3"}, r"bin 0: 'response' = '0.3' must be a number or null"),
        ({"sigma_kappa_effective": "1.7"}, r"'sigma_kappa_effective' = '1.7' must be a number"),
        ({"response_from": "other"}, r"estimator 'paper': its bins' 'response_from' differ"),
    ],
)
def test_inconsistent_response_rows_are_refused_naming_the_bin(tmp_path, change, match):
    """NaN, zero or negative responses and errors, and 'informative'
    flags or effective values that disagree with them, are refused (the files' writers
    make none of these); a negative response with a consistent row is read (the paper
    estimator's response changes sign)."""
    path = _file(tmp_path)
    data = json.loads(path.read_text())
    data["estimators"]["paper"][0].update(change)
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError, match=match):
        read_sigma_kappa(path, Z)
    sig, _, dead, _ = read_sigma_kappa(_file(tmp_path), Z)  # the unchanged file: bin 2 < 0
    assert dead == [1] and sig[2] == pytest.approx(0.5 / 0.2)


def test_an_estimator_the_file_did_not_measure_is_named_with_why(tmp_path):
    path = _file(tmp_path)
    data = json.loads(path.read_text())
    data["not_measured"] = {"fundamental-plane": "the catalogue has no sigma_v_km_s column"}
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError, match=r"did not measure it \(the catalogue has no sigma_v"):
        read_sigma_kappa(path, Z, "fundamental-plane")


def test_a_file_that_contradicts_itself_is_refused_naming_what(tmp_path):
    """Another estimator's table a bin short, an estimator both given and listed as not
    measured, and a number written as a string in a file of the old format: each refused
    whichever estimator is asked for (the writers make none of these)."""
    path = _file(tmp_path)
    good = json.loads(path.read_text())
    short = copy.deepcopy(good)
    short["estimators"]["optimal"] = short["estimators"]["optimal"][:3]
    both = copy.deepcopy(good)
    both["not_measured"] = {"optimal": "no reason"}
    for data, match in [
        (short, r"estimator 'optimal': 3 bins for the file's 4 redshift bins"),
        (both, r"estimator 'optimal' is listed as not measured \(no reason\) and given values"),
    ]:
        path.write_text(json.dumps(data))
        with pytest.raises(ConfigError, match=match):
            read_sigma_kappa(path, Z, "paper")
    old = {
        "z_edges": list(Z),
        "bins": [{"sigma_kappa_total": "0.5"}] + [{"sigma_kappa_total": 0.5}] * 3,
    }
    path.write_text(json.dumps(old))
    with pytest.raises(ConfigError, match=r"bin 0: 'sigma_kappa_total' = '0.5' must be a number"):
        read_sigma_kappa(path, Z)
