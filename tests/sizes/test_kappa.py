"""``jaxdipole kappa`` (sizes/kappa_run.py): per-galaxy kappa_hat of a catalogue, its estimator
calibrated and its response measured from the catalogue alone.

Default run: the learned estimator (the headline's) end to end on a few thousand galaxies
of a deep draw of the package mock (r < 19.8, 10 deg^2): every row written, the selection
it reports, its data response against two-sided injection into the same galaxies (the
paired design of sizes/calibration.paired_response), a refusal and a resumed run. Slow: the same paired check
on 12 times the galaxies; hidden halves seen through kappa = +-0.02 (known-model estimator);
the acceptance test on a population the package has not seen."""

import contextlib
import importlib.util
import io
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxdipole.cli import main
from jaxdipole.errors import RunStateError
from jaxdipole.galaxies.catalogue import read_catalogue
from jaxdipole.sizes.estimators import learned
from jaxdipole.sizes.estimators.calibration import DEFAULT_STEPS, paired_response
from jaxdipole.sizes.estimators.learned import learned_estimator, load_population
from jaxdipole.sizes.estimators.response import magnify, selected_mask
from jaxdipole.sizes.estimators.velocity import DEFAULT_Z_STEPS
from jaxdipole.sizes.kappa_run import KappaConfig, run_kappa
from tests.tolerances import RESPONSE_VS_INJECTION_SIGMA

_path = Path(__file__).resolve().parents[2] / "examples" / "kappa_measurement.py"
_spec = importlib.util.spec_from_file_location("kappa_measurement", _path)
example = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(example)
KAPPA = example.KAPPA
Z_EDGES = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
BAD_ROWS = (5, 17)
# ~9,700 rows, ~5,700 selected: the two lowest bins informative (|response| > 3 errors) with
# a margin (at 6 deg^2 the second is at the edge); the run's cost is its compilations
SMALL_AREA_DEG2 = 10.0


def deep_mock(area_deg2, seed=2):
    """The package mock drawn to r < 19.8 (past the limit by more than a +-0.04
    magnification moves it, 0.085 mag) over ``area_deg2``: the planted checks' own draw."""
    from jaxdipole.data.make_response_prior import deep_draw

    return deep_draw("bgs-mock", seed, area_deg2)


def run_quietly(argv):
    """(exit status, what it printed) of one CLI call."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(argv + ["--no-progress"])
    return code, out.getvalue()


def learned_run(tmp_path_factory, area_deg2):
    """A learned `jaxdipole kappa` run on the deep mock as written to a CSV with two bad rows:
    (the catalogue as read back, its path, the output folder, what the run printed)."""
    folder = tmp_path_factory.mktemp("kappa_learned")
    path = folder / "deep.csv"
    example.write_catalogue(deep_mock(area_deg2), path, bad_rows=BAD_ROWS)
    out = folder / "out"
    code, printed = run_quietly(["kappa", "--catalogue", str(path), "--out", str(out)])
    assert code == 0
    return read_catalogue(path), path, out, printed


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    return learned_run(tmp_path_factory, SMALL_AREA_DEG2)


def test_learned_run_writes_every_row_and_its_selection(small_run):
    """Every input row is in kappa.csv, in order; the bad rows are named; the selected rows
    are the catalogue's r < 19.5 and z range; kappa.json says so and names the estimator."""
    cat, _, out, printed = small_run
    assert "r_half_arcsec <= 0 (first, 0-based: [5, 17])" in printed
    d, s = example.read_output(out)
    assert len(d) == len(cat) and 5000 < s["catalogue"]["selected"] < 6500
    assert s["catalogue"]["bad_rows"] == {"r_half_arcsec <= 0": {"count": 2, "first_rows": [5, 17]}}
    expect = (cat.mag_r < 19.5) & (cat.z >= 0.1) & (cat.z < 0.5)
    expect[list(BAD_ROWS)] = False
    np.testing.assert_array_equal(d["selected"] == 1, expect)
    np.testing.assert_array_equal(d["bin"][expect], np.digitize(cat.z[expect], Z_EDGES) - 1)
    assert np.all(d["bin"][~expect] == -1) and np.all(np.isnan(d["kappa_hat"][~expect]))
    assert s["catalogue"]["selection"][0] == "r < 19.5"
    assert s["estimator"] == "learned" and s["response_method"]["method"] == "data"
    assert s["population_model"]["n_components"] in (4, 8)
    # kappa_hat is the raw estimator over its bin's reported response: unit response
    informative = [b["informative"] for b in s["bins"]]
    assert informative[:2] == [True, True]
    for i, b in enumerate(s["bins"]):
        m = d["bin"] == i
        assert np.all(np.isfinite(d["kappa_hat"][m]) == b["informative"])


def fitted_population(run):
    """(the run's fitted population, read back; the selected sample it was fitted to)."""
    cat, _, out, _ = run
    good = np.ones(len(cat), dtype=bool)
    good[list(BAD_ROWS)] = False
    deep = cat.take(good)
    return (
        load_population(out / "work" / "population.npz"),
        deep,
        deep.take(selected_mask(deep, Z_EDGES)),
    )


def test_learned_score_has_zero_mean_on_the_fitted_sample(small_run):
    """A magnification shifts every component's mean along one direction with the flux
    limit fixed: a direction of the mixture's own parameters, so the score's mean over the
    fitted galaxies vanishes at the likelihood's maximum (within 2% of its rms: the fit's
    convergence after its 600 Adam steps; measured 0.2%)."""
    pop, _, base = fitted_population(small_run)
    s = learned.learned_scores(pop, base)
    assert np.all(np.isfinite(s))
    assert abs(s.mean()) < 0.02 * s.std()
    assert set(pop.held_out) == {4, 8}


def test_learned_score_matches_finite_differences_of_the_likelihood(small_run):
    """d/d kappa of ln p(x | z, sel, kappa) by central differences of the likelihood of the
    magnified galaxies (the catalogue magnified, the truncation held at the limit) against
    the autodiff score, on 200 galaxies."""
    pop, _, base = fitted_population(small_run)
    cat = base.take(np.arange(200))
    s = learned.learned_scores(pop, cat)
    h = 1e-4

    def ln_like(kappa):
        # the galaxies' unlensed features are the observed ones de-magnified by kappa; the
        # density of the observed ones is the unlensed density there, truncation moved
        y = learned.features(magnify(cat, -kappa), pop.cosmo)
        t = learned._truncation(cat.z, pop.m_lim, pop.cosmo) + 2.5 * np.log10(1 + 2 * kappa)
        y_std = (y - pop.shift) / pop.scale
        t_std = (t - pop.shift[learned.I_M]) / pop.scale[learned.I_M]
        params = {k: jnp.asarray(v) for k, v in pop.params.items()}
        a, b, c = jax.jit(learned._log_terms)(
            params,
            jnp.asarray(learned.WIDTH_FLOOR / pop.scale),
            jnp.asarray(y_std),
            jnp.asarray(t_std),
        )
        # the Jacobian of the de-magnification, ln(1 / (1 + kappa)) in ln R: a constant per
        # galaxy that the score's ln p0 does not carry either
        return np.asarray(a - b - c)

    fd = (ln_like(h) - ln_like(-h)) / (2 * h)
    np.testing.assert_allclose(s, fd, rtol=1e-5, atol=1e-5)


def check_paired_response(run, bins):
    """The run's data response against two-sided injection (kappa = +-0.02) into the same
    deep galaxies with the run's own calibration (its fitted population read back), within
    RESPONSE_VS_INJECTION_SIGMA paired-bootstrap errors of the difference; the response
    kappa.json reports is the data response recomputed here (the plumbing, to 1e-10)."""
    s = json.loads((run[2] / "kappa.json").read_text())
    pop, deep, base = fitted_population(run)
    est = learned_estimator()
    calib = est.calibrate(base, Z_EDGES, model=pop)
    res = paired_response(deep, Z_EDGES, est, calib)
    data, truth, err = res.data, res.truth, res.difference_error
    reported = np.array([b["response"] for b in s["bins"]])
    np.testing.assert_allclose(reported, data, rtol=1e-10)
    for i in bins:
        assert abs(data[i] - truth[i]) < RESPONSE_VS_INJECTION_SIGMA * err[i], (
            i,
            data[i],
            truth[i],
            err[i],
        )
    return data, truth, err, res.truth_error


def test_learned_data_response_against_paired_injection(small_run):
    """On ~5,700 selected galaxies the paired error of the difference is 0.15 and 0.20 in
    the two lowest bins (measured): the check catches a response off by a factor of two,
    e.g. a score without its selection term (response ~0)."""
    _, _, err, _ = check_paired_response(small_run, bins=(0, 1))
    assert np.all(err[:2] < 0.5), err


@pytest.mark.slow  # about 1 min: the population fit and 5 x 120,000 scores
def test_learned_data_response_against_paired_injection_large(tmp_path_factory):
    """The same on 12 times the galaxies (120 deg^2): the paired error falls as 1/sqrt(N)
    (asserted below 0.1 in the two lowest bins), and three bins are checked."""
    run = learned_run(tmp_path_factory, 120.0)
    _, _, err, _ = check_paired_response(run, bins=(0, 1, 2))
    assert np.all(err[:2] < 0.1), err


def test_a_refused_rerun_and_a_killed_run_resumed(small_run, tmp_path):
    """Other settings in the same folder are refused, naming the setting; a folder with the
    population and some blocks, as a kill mid-run leaves it (a half-written block among
    them), is completed to the uninterrupted run's result, byte for byte."""
    _, path, out, _ = small_run
    argv = ["kappa", "--catalogue", str(path)]
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert run_quietly(argv + ["--n-boot", "10", "--out", str(out)])[0] == 2
    assert "n_boot: 40 on disk, 10 now" in err.getvalue()
    b = tmp_path / "b"
    (b / "work").mkdir(parents=True)
    (b / "kappa_run.json").write_text((out / "kappa_run.json").read_text())
    (b / "work" / "population.npz").write_bytes((out / "work" / "population.npz").read_bytes())
    blocks = sorted((out / "work").glob("step*.npz"))
    assert len(blocks) == len(DEFAULT_STEPS) + len(DEFAULT_Z_STEPS) + 1
    for p in blocks[::2]:
        (b / "work" / p.name).write_bytes(p.read_bytes())
    (b / "work" / ".partial_step1_rows000000000.npz").write_bytes(b"half-written")
    assert run_quietly(argv + ["--out", str(b)])[0] == 0
    assert (out / "kappa.csv").read_bytes() == (b / "kappa.csv").read_bytes()
    assert (out / "kappa.json").read_text() == (b / "kappa.json").read_text()


def test_a_refused_run_binds_nothing_and_results_without_settings_are_refused(small_run, tmp_path):
    """A run refused at its selection leaves no settings that refuse the corrected command;
    a finished folder whose kappa_run.json was deleted is refused, not resumed with
    whatever settings come next (its blocks may come from others)."""
    _, path, out, _ = small_run
    argv = ["kappa", "--catalogue", str(path), "--estimator", "paper", "--n-boot", "2"]
    c = tmp_path / "c"
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert run_quietly(argv + ["--r-max", "11", "--out", str(c)])[0] == 2
    assert "no galaxy passes the selection (r < 11" in err.getvalue()
    assert run_quietly(argv + ["--out", str(c)])[0] == 0
    (c / "kappa_run.json").unlink()
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert run_quietly(argv + ["--n-boot", "3", "--out", str(c)])[0] == 2
    assert "but no kappa_run.json" in err.getvalue() and "Traceback" not in err.getvalue()


def test_a_learned_kappa_json_carries_its_error_and_the_verified_floor(small_run):
    """`--sigma-kappa kappa.json` of the learned estimator: the survey's response error is the
    file's own (its catalogue's, so not rescaled) and its floor the one the planted checks
    verify in these bins (data/response_prior.json); the prior is the two in quadrature."""
    from jaxdipole.data.make_response_prior import stored_table
    from jaxdipole.resolve import resolve_survey

    _, _, out, _ = small_run
    s = json.loads((out / "kappa.json").read_text())
    survey = resolve_survey(sigma_kappa=str(out / "kappa.json")).survey
    # a bin without kappa information carries no calibration (sizes/estimators/sigma_kappa_file.py)
    frac = [
        abs(b["response_error"] / b["response"]) if b["informative"] else 0.0 for b in s["bins"]
    ]
    np.testing.assert_allclose(survey.response_error_frac, frac, rtol=1e-12)
    assert survey.response_area_deg2 is None
    assert list(survey.response_floor_frac) == stored_table()["response_floor_frac"]
    np.testing.assert_allclose(
        survey.response_prior, np.hypot(frac, survey.response_floor_frac), rtol=1e-12
    )
    # the redshift response (sizes/estimators/velocity.py): eta_z / response from the same
    # bootstrap, 0 where a bin carries no kappa information, carried into the survey
    eps = [b["eta_z"] / b["response"] if b["informative"] else 0.0 for b in s["bins"]]
    np.testing.assert_allclose(survey.redshift_response, eps, rtol=1e-12)
    assert s["redshift_response_method"]["k_corrections"] == "smith2017"
    assert all(b["redshift_response_error"] > 0 for b in s["bins"] if b["informative"])


def test_the_flux_limit_given_is_the_selection_applied_and_recorded(small_run, tmp_path):
    """--r-max 19.2: the selected rows are r < 19.2 and kappa.json's selection says so."""
    cat, path, _, _ = small_run
    out = tmp_path / "r192"
    argv = ["kappa", "--catalogue", str(path), "--estimator", "paper", "--r-max", "19.2"]
    assert run_quietly(argv + ["--out", str(out)])[0] == 0
    d, s = example.read_output(out)
    expect = (cat.mag_r < 19.2) & (cat.z >= 0.1) & (cat.z < 0.5)
    expect[list(BAD_ROWS)] = False
    np.testing.assert_array_equal(d["selected"] == 1, expect)
    assert s["catalogue"]["selection"][0] == "r < 19.2"


def test_a_catalogue_in_memory_is_keyed_on_its_values(small_run, tmp_path):
    """run_kappa given a catalogue in memory resumes only for the same values: another
    catalogue under the same name is refused, naming the data digest."""
    cat, _, _, _ = small_run
    config = KappaConfig(catalogue="in memory", estimator="paper", n_boot=2)
    run_kappa(config, tmp_path, catalogue=cat)
    run_kappa(config, tmp_path, catalogue=cat)  # the same values: resumed
    other = cat.take(np.arange(len(cat) - 1))
    with pytest.raises(RunStateError, match="catalogue_data_sha256"):
        run_kappa(config, tmp_path, catalogue=other)


@pytest.fixture(scope="module")
def mock_halves(tmp_path_factory):
    deep = deep_mock(60.0)
    path = tmp_path_factory.mktemp("kappa") / "halves.csv"
    plus = example.halves_catalogue(deep, path, seed=102, bad_rows=BAD_ROWS)
    return path, plus, len(deep)


# slow: 18 s (a full kappa run and its checks, 60 deg^2); the default run's kappa CLI tests
# are the learned run above
@pytest.mark.slow
def test_kappa_separates_hidden_halves(mock_halves, tmp_path, capsys):
    """The known-model estimator on the package mock (fast; the learned one on a population
    the package has not seen is the slow test below). The two halves' mean kappa_hat, over
    the three informative bins, differ by 0.04 within 3 sigma, and by more than 5 sigma from
    0; every input row is in kappa.csv, in order, the bad ones named by row."""
    path, plus, n_rows = mock_halves
    out = tmp_path / "out"
    argv = ["kappa", "--catalogue", str(path), "--estimator", "optimal", "--out", str(out)]
    assert main(argv + ["--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "r_half_arcsec <= 0 (first, 0-based: [5, 17])" in printed
    d, s = example.read_output(out)
    assert len(d) == n_rows
    assert s["catalogue"]["bad_rows"] == {"r_half_arcsec <= 0": {"count": 2, "first_rows": [5, 17]}}
    assert d["selected"][[5, 17]].tolist() == [0, 0] and d["bin"][5] == -1
    assert s["response_method"]["method"] == "data" and s["estimator"] == "optimal"
    # the selection is the lensed catalogue's own r < 19.5 and z range
    cat = np.genfromtxt(path, delimiter=",", names=True)
    expect = (cat["mag_r"] < 19.5) & (cat["z"] >= 0.1) & (cat["z"] < 0.5)
    expect[[5, 17]] = False
    np.testing.assert_array_equal(d["selected"] == 1, expect)
    np.testing.assert_array_equal(
        d["bin"][expect], np.digitize(cat["z"][expect], [0.1, 0.2, 0.3, 0.4, 0.5]) - 1
    )
    m = np.isin(d["bin"], [0, 1, 2]) & np.isfinite(d["kappa_hat"])
    kp, km = d["kappa_hat"][m & plus], d["kappa_hat"][m & ~plus]
    diff, err = kp.mean() - km.mean(), np.sqrt(kp.var() / len(kp) + km.var() / len(km))
    assert diff > 5 * err
    assert abs(diff - 2 * KAPPA) < RESPONSE_VS_INJECTION_SIGMA * err, (diff, err)
    for i in (0, 1, 2):
        true, dt = example.halves_truth(d, s, plus, i)
        rep, dr = s["bins"][i]["response"], s["bins"][i]["response_error"]
        assert abs(true - rep) < RESPONSE_VS_INJECTION_SIGMA * np.hypot(dt, dr), (i, true, rep)

    # other settings are refused (a rerun that reads the blocks back is the next test's)
    capsys.readouterr()
    assert main(argv[:-2] + ["--n-boot", "10", "--out", str(out), "--no-progress"]) == 2
    assert "n_boot: 40 on disk, 10 now" in capsys.readouterr().err


@pytest.mark.slow
def test_learned_estimator_on_a_population_it_has_never_seen(tmp_path):
    """The required acceptance, by examples/kappa_measurement.py: on the independent mock
    (not the package's generator), the learned estimator's reported response matches the
    true one of its own calibration, two-sided injection into the same unlensed galaxies,
    within 3 times the two errors combined in every informative bin (no allowance added:
    the truth's error is a few per cent, not the hidden halves' 7-24%), and its
    sigma_kappa_effective is within 25% above that population's true-model bound (its exact
    score) in the two lowest bins, and below it by no more than its own error allows."""
    result = example.main("blanton-shen", area=300.0, seed=3, workdir=tmp_path)
    s, rows = result["summary"], result["rows"]
    assert s["estimator"] == "learned" and s["population_model"]["n_components"] >= 1
    informative = [i for i, b in enumerate(s["bins"]) if b["informative"]]
    assert informative[:2] == [0, 1]
    for i in informative:
        assert rows[i]["diff_over_allowance"] < 1.0, (i, rows[i])
    for i in (0, 1):
        ratio = rows[i]["sigma_kappa_effective"] / rows[i]["bound"]
        # not below the bound (Cramer-Rao) by more than 3 of the ratio's own error, which is
        # the response's fractional error (the scatter's is ~1/sqrt(2N), far smaller)
        floor = 1.0 - 3.0 * rows[i]["response_error"] / abs(rows[i]["response"])
        assert floor < ratio < 1.25, (i, ratio, floor)


def test_the_size_measurers_response_enters_the_response_and_its_error(small_run, tmp_path):
    """--size-response m: the de-magnification moves the measured sizes by 1 - m k. The
    response is linear in m (eta = eta_F + m eta_S, to first order in the step): the run at
    m = 0.5 with an error splits eta into its flux and size parts, whose sum is the run at
    m = 1 (within 1e-2 of eta: the polynomial's extrapolation is not exactly linear in the
    data); the paper estimator R / <R> - 1 has eta_S = <R / <R>> = 1 (to 5%: the cells'
    means over the galaxies that stay selected); its response_error adds |eta_S| sigma_m to
    the bootstrap's in quadrature; and a run at the default leaves the measurer out of its
    settings (older runs resume)."""
    cat, _, _, _ = small_run
    base = dict(catalogue="in memory", estimator="paper", n_boot=4)
    one = run_kappa(KappaConfig(**base), tmp_path / "one", catalogue=cat)
    half = run_kappa(
        KappaConfig(**base, size_response=0.5, size_response_error=0.1),
        tmp_path / "half",
        catalogue=cat,
    )
    assert "size_response" not in json.loads((tmp_path / "one" / "kappa_run.json").read_text())
    assert half["size_measurer_response"] == {**half["size_measurer_response"], "value": 0.5}
    for b1, bh in zip(one["bins"][:2], half["bins"][:2]):
        flux, size = bh["response_flux_part"], bh["response_size_part"]
        assert bh["response"] == pytest.approx(flux + 0.5 * size, rel=1e-9)
        assert b1["response"] == pytest.approx(flux + size, abs=1e-2 * abs(size))
        assert size == pytest.approx(1.0, abs=0.05)
        want = np.hypot(bh["response_error_bootstrap"], abs(size) * 0.1)
        assert bh["response_error"] == pytest.approx(want, rel=1e-12)
    assert one["bins"][0]["response_error_size_measurer"] == 0.0


def test_a_surveys_own_cut_is_reapplied_to_every_demagnified_catalogue(tmp_path):
    """--cut 'r_half_arcsec > 1.5' (a size cut, which a magnification moves galaxies across):
    the run's response is paired_response's data response with the same cut re-applied
    (the plumbing, to 1e-10), and that response agrees with two-sided injection into the
    same galaxies with the cut re-applied, within RESPONSE_VS_INJECTION_SIGMA paired errors
    in the three lowest bins (invariant estimator, 60 deg^2 past the limit); the cut moves
    the injected response of the lowest bin by more than three of its errors, so a cut the
    calibration forgot would be seen. Cuts it cannot re-apply are refused by name."""
    from jaxdipole.errors import ConfigError
    from jaxdipole.sizes.estimators.calibrated import ESTIMATORS

    deep = deep_mock(60.0)
    est = ESTIMATORS["invariant"]
    cut = ("r_half_arcsec > 1.5",)
    run = run_kappa(
        KappaConfig(catalogue="deep", estimator="invariant", n_boot=4, cuts=cut),
        tmp_path / "cut",
        catalogue=deep,
    )
    assert run["catalogue"]["selection"][-1] == "r_half_arcsec > 1.5"
    res = {}
    for c in ((), cut):
        calib = est.calibrate(deep.take(selected_mask(deep, Z_EDGES, 19.5, c)), Z_EDGES)
        res[c] = paired_response(deep, Z_EDGES, est, calib, cuts=c, n_boot=50)
    reported = np.array([b["response"] for b in run["bins"]])
    np.testing.assert_allclose(reported, res[cut].data, rtol=1e-10)
    assert np.all(np.abs(res[cut].pull[:3]) < RESPONSE_VS_INJECTION_SIGMA), res[cut].pull
    moved = res[()].truth[0] - res[cut].truth[0]
    assert abs(moved) > 3 * np.hypot(res[()].truth_error[0], res[cut].truth_error[0]), moved
    for bad in ("maskbits < 1", "r_half_arcsec >", "2 < mag_r < 1"):
        with pytest.raises(ConfigError, match="'cuts'"):
            KappaConfig(catalogue="deep", cuts=(bad,))
