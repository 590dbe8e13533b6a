"""Survey optimisation: the fiducial design is the preset, gradients against finite
differences, the optimiser against a brute-force vmap grid scan, refused artefacts."""

import jax
import numpy as np
import pytest

import jaxdipole as jd
from jaxdipole.design.optimise import (
    OptimiseConfig,
    grid_scan,
    make_problem,
    objective_at_design,
    optimise,
)
from jaxdipole.dipole.options import ForecastOptions
from jaxdipole.dipole.pipeline import run_prepared
from jaxdipole.dipole.prepare import prepare
from jaxdipole.errors import ConfigError
from jaxdipole.survey import load_preset


@pytest.fixture(scope="module")
def small():
    """The preset as it is: its default preparation is the one the forecast tests compile
    (loaded from the store when they ran first)."""
    cosmo = jd.PLANCK18_PAPER
    survey = load_preset("desi-bgs-lsst-y1", cosmo)
    prep = prepare(survey, cosmo)
    return prep, survey, cosmo, prep.numbers, prep.integ, run_prepared(prep).snr_all


# slow: two optimiser set-ups (43 s cold); tests/dipole/test_prepare.py checks the objective is the forecast
@pytest.mark.slow
def test_fiducial_design_is_the_preset_forecast(small):
    """S/N and sigma(f)/f at r < 19.5 are the preset forecast's and jaxdipole fisher's."""
    from jaxdipole.fisher.matrix import (
        FisherSetup,
        add_priors,
        fisher_per_bin,
        invert_fisher,
        parameter_names,
    )

    prep, survey, cosmo, nums, integ, snr = small
    prob = make_problem(prep, OptimiseConfig())
    np.testing.assert_allclose(
        -float(objective_at_design(19.5, survey.l_p_mpc_h, prob)), snr, rtol=1e-10
    )
    prob = make_problem(prep, OptimiseConfig(objective="sigma_f", f_bin=1))
    names = parameter_names(4, growth="f", bias=True)
    theta = np.concatenate([np.asarray(nums.f), np.asarray(nums.b)])
    f = np.asarray(
        fisher_per_bin(
            theta,
            FisherSetup(names=names, probe="dipole"),
            cosmo,
            nums,
            np.asarray(survey.z_edges),
            integ,
            None,
        )
    ).sum(0)
    errs = invert_fisher(
        add_priors(f, names, {f"b_{i}": 0.1 * float(nums.b[i]) for i in range(4)}), names
    )
    # without the response's amplitudes: the explicit matrix above
    prob = make_problem(
        prep, OptimiseConfig(objective="sigma_f", f_bin=1, response_calibration=False)
    )
    np.testing.assert_allclose(
        float(objective_at_design(19.5, survey.l_p_mpc_h, prob)),
        errs.marginal[1] / float(nums.f[1]),
        rtol=1e-8,
    )
    # with them (the default): `jaxdipole fisher`'s dipole set, A_i and their priors included
    from jaxdipole.fisher.run import run_fisher

    got = run_fisher(prep, probes=("dipole",), growths=("f",))["sets"]["f_dipole"]
    assert "A_1" in got["names"]
    prob = make_problem(prep, OptimiseConfig(objective="sigma_f", f_bin=1))
    np.testing.assert_allclose(
        float(objective_at_design(19.5, survey.l_p_mpc_h, prob)),
        got["marginal"][1] / float(nums.f[1]),
        rtol=1e-8,
    )
    assert float(objective_at_design(19.5, survey.l_p_mpc_h, prob)) > errs.marginal[1] / float(
        nums.f[1]
    )


@pytest.mark.parametrize(
    "objective",
    # slow: 52 s cold for snr; jacfwd vs FD of the forecast stays in the default run
    [pytest.param("snr", marks=pytest.mark.slow), pytest.param("sigma_f", marks=pytest.mark.slow)],
)  # sigma_gamma differs from sigma_f only in its parameter list
def test_objective_gradient_matches_finite_differences(small, objective):
    _, survey, cosmo, _, _, _ = small
    prep = prepare(survey, cosmo, ForecastOptions(shells="paper"))  # l_p is Xi_3's width there
    prob = make_problem(
        prep, OptimiseConfig(objective=objective, free_lp=True, lp_bounds_mpc_h=(2.0, 10.0))
    )
    g = jax.grad(lambda x: objective_at_design(x[0], x[1], prob))(np.array([19.3, 5.0]))
    h = np.array([1e-3, 1e-3])
    fd = [
        (
            float(objective_at_design(19.3 + h[0] * (i == 0), 5.0 + h[1] * (i == 1), prob))
            - float(objective_at_design(19.3 - h[0] * (i == 0), 5.0 - h[1] * (i == 1), prob))
        )
        / (2 * h[i])
        for i in range(2)
    ]
    np.testing.assert_allclose(np.asarray(g), fd, rtol=1e-5)


@pytest.mark.slow
def test_optimiser_lands_on_the_grid_scan_optimum(small):
    """A bound of 9000 deg^2. The optimum sits at
    the area bound (wider wins), approached through the sigmoid: within one spacing
    (13 grid points over the allowed limits)."""
    prep, survey, cosmo, nums, integ, snr = small
    prob = make_problem(prep, OptimiseConfig(area_max_deg2=9000.0, steps=40, learning_rate=0.2))
    _, hist = optimise(prob)
    grid = np.linspace(prob.m_lo, prob.m_hi, 13)
    scan = grid_scan(prob, grid)
    assert abs(hist.m_lim[-1] - grid[np.argmin(scan)]) <= grid[1] - grid[0]
    assert -hist.objective[-1] > snr and abs(-hist.objective[-1] - (-scan.min())) < 0.01 * snr
    # the grid scan by vmap equals point-by-point evaluation
    np.testing.assert_allclose(
        scan[[0, 6, 12]],
        [float(objective_at_design(m, survey.l_p_mpc_h, prob)) for m in grid[[0, 6, 12]]],
        rtol=1e-10,
    )


# slow: two optimiser runs (33 s cold)
@pytest.mark.slow
def test_area_follows_the_cost(small):
    from jaxdipole.design.optimise import numbers_for_design
    from jaxdipole.galaxies import selection

    prep, survey, cosmo, nums, integ, _ = small
    prob = make_problem(prep, OptimiseConfig())
    for m in (19.0, 20.0):
        n = numbers_for_design(m, 4.0, prob)
        counts = float(
            np.sum(
                selection.bin_statistics(
                    prob.model, cosmo, np.asarray(survey.z_edges), m
                ).counts_per_deg2
            )
        )
        np.testing.assert_allclose(float(n.area_deg2) * counts, prob.n_spec, rtol=1e-12)


def test_refuses_the_cell_model_lp_artefact_and_bad_fields(small):
    prep = small[0]
    cell = prepare(prep.survey, prep.cosmo, ForecastOptions(noise="cell"), tables=prep.tables)
    with pytest.raises(ConfigError, match="without bound"):
        make_problem(cell, OptimiseConfig(free_lp=True))
    with pytest.raises(ConfigError, match="contiguous separation shells.*'shells' 'paper'"):
        make_problem(prep, OptimiseConfig(free_lp=True))
    with pytest.raises(ConfigError, match="'objective' = 'chi2': must be one of") as exc:
        OptimiseConfig(objective="chi2")
    assert exc.value.fields == ("objective",)
    with pytest.raises(ConfigError, match="'free_lp' = 1: must be true or false"):
        OptimiseConfig(free_lp=1)
    with pytest.raises(ConfigError, match="'learning_rate' = 0: must be a finite number > 0"):
        OptimiseConfig(learning_rate=0)
    with pytest.raises(ConfigError, match=r"'m_max' = 22"):
        OptimiseConfig(m_max=22.0)
    with pytest.raises(ConfigError, match="'f_bin' = -1"):
        OptimiseConfig(f_bin=-1)


@pytest.mark.slow
def test_cli_optimise_runs_and_reports_errors(tmp_path, capsys):
    from jaxdipole.cli import main

    cfg = tmp_path / "s.toml"
    cfg.write_text(
        'preset = "desi-bgs-lsst-y1"\nseparations_mpc_h = { start = 10.0, stop = 150.0, step = 20.0 }\n'
    )
    out = tmp_path / "o"
    assert (
        main(
            [
                "optimise",
                "--config",
                str(cfg),
                "--steps",
                "3",
                "--grid",
                "3",
                "--no-figures",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert (out / "optimise.json").exists() and (out / "history.csv").read_text().count("\n") == 5
    assert (
        main(["optimise", "--config", str(cfg), "--noise", "cell", "--free-lp", "--out", str(out)])
        == 2
    )
    assert "without bound" in capsys.readouterr().err


@pytest.mark.slow
def test_free_edges_fiducial_gradient_and_grid(small):
    """With moved bin edges nbar, b, f and the k-integrals are rebuilt from z: at the
    preset's edges that is the preset forecast again; the gradient in an inner edge matches
    central differences; the grid scan marks out-of-order edges NaN and equals pointwise
    evaluation elsewhere."""
    import jax.numpy as jnp

    prep, survey, cosmo, nums, integ, snr = small
    prob = make_problem(prep, OptimiseConfig(free_edges=True))
    z = np.asarray(survey.z_edges)
    np.testing.assert_allclose(
        -float(objective_at_design(19.5, 4.0, prob, jnp.asarray(z))), snr, rtol=1e-9
    )
    z1 = np.array([0.1, 0.22, 0.31, 0.4, 0.5])
    g = np.asarray(jax.grad(lambda e: objective_at_design(19.5, 4.0, prob, e))(jnp.asarray(z1)))
    e, h = np.eye(5)[2], 1e-4
    fd = (
        float(objective_at_design(19.5, 4.0, prob, jnp.asarray(z1 + h * e)))
        - float(objective_at_design(19.5, 4.0, prob, jnp.asarray(z1 - h * e)))
    ) / (2 * h)
    np.testing.assert_allclose(g[2], fd, rtol=1e-5)
    edge_grid = np.array([0.15, 0.25, 0.35, 0.45])
    scan = grid_scan(prob, [19.5], edge_grid=edge_grid, batch_size=4)
    assert (
        scan.shape == (1, 4, 4, 4) and np.isnan(scan[0, 1, 0, 2]) and np.sum(np.isfinite(scan)) == 4
    )
    np.testing.assert_allclose(
        scan[0, 0, 1, 2],
        float(objective_at_design(19.5, 4.0, prob, jnp.asarray([0.1, 0.15, 0.25, 0.35, 0.5]))),
        rtol=1e-10,
    )


def test_free_edges_refuses_a_survey_without_a_redshift_law(small):
    prep, survey, cosmo, nums, integ, _ = small
    other = survey.replace(nbar_h3_mpc3=tuple(2 * x for x in survey.nbar_h3_mpc3))
    with pytest.raises(
        ConfigError, match="free_edges: needs a survey whose nbar comes from the DESI FDR"
    ):
        make_problem(prep.with_survey(other), OptimiseConfig(free_edges=True))


@pytest.mark.slow  # 10-30 s of compilation on 2 cores (default run <= 4 min)
def test_limit_for_counts_compiles_once_for_every_problem(small):
    """The Newton solve for the area bound takes the galaxy model, cosmology and edges as
    traced arguments: a second problem with another bound reuses the compiled step."""
    from jaxdipole.design import optimise as opt

    prep = small[0]
    first = make_problem(prep, OptimiseConfig(area_max_deg2=12000.0))
    size = opt._log_counts_and_slope._cache_size()
    second = make_problem(prep, OptimiseConfig(area_max_deg2=15000.0))
    assert opt._log_counts_and_slope._cache_size() == size
    assert second.m_lo < first.m_lo  # a larger area at fixed spectra needs a brighter limit


# slow: 12 s cold
@pytest.mark.slow
def test_kappa_noise_follows_the_survey_estimator(small):
    """The preset (kappa_estimator 'learned') follows the likelihood estimator's noise, as
    'optimal' does (the same ratio g(m)/g(19.5)); the paper's set-up ('eta1') the intrinsic
    scatter of the paper's cells, as before; an estimator known only by injection is refused
    with the field named."""
    from jaxdipole.design.optimise import numbers_for_design
    from jaxdipole.galaxies import selection

    prep, survey, cosmo, *_ = small
    prob = make_problem(prep, OptimiseConfig())
    assert survey.kappa_estimator == "learned"
    up = np.asarray(numbers_for_design(20.5, 4.0, prob).sigma_kappa) / np.asarray(
        survey.sigma_kappa
    )
    bound = prepare(survey.replace(kappa_estimator="optimal"), cosmo)
    np.testing.assert_allclose(
        np.asarray(numbers_for_design(20.5, 4.0, make_problem(bound, OptimiseConfig())).sigma_kappa)
        / np.asarray(survey.sigma_kappa),
        up,
        rtol=1e-12,
    )
    paper = prepare(load_preset("ye2025", cosmo).replace(separations_mpc_h=(10.0, 30.0)), cosmo)
    prob1 = make_problem(paper, OptimiseConfig())
    st = [
        selection.bin_statistics(prob1.model, cosmo, np.asarray(survey.z_edges), m)
        for m in (20.5, 19.5)
    ]
    np.testing.assert_allclose(
        np.asarray(numbers_for_design(20.5, 4.0, prob1).sigma_kappa),
        np.asarray(paper.survey.sigma_kappa)
        * np.asarray(st[0].sigma_kappa_intrinsic / st[1].sigma_kappa_intrinsic),
        rtol=1e-12,
    )
    # a fainter limit adds smaller, fainter galaxies: the likelihood noise per galaxy grows
    assert np.all(up > 1.0)
    with pytest.raises(ConfigError, match="kappa_estimator = 'paper'"):
        make_problem(prepare(survey.replace(kappa_estimator="paper"), cosmo), OptimiseConfig())


@pytest.mark.slow
def test_coarse_kappa_noise_ratios_match_the_default_quadrature():
    """The optimiser's coarse information quadrature against the default one, as ratios to
    r < 19.5 (what it uses): within the tolerances stated at SIGMA_QUADRATURE."""
    from jaxdipole.design.optimise import SIGMA_QUADRATURE
    from jaxdipole.galaxies import selection
    from jaxdipole.galaxies.mock import load_mock_params
    from jaxdipole.sizes.estimators.optimal import effective_sigma_kappa

    p = selection.model_arrays(load_mock_params())
    z, meas = np.array([0.1, 0.2, 0.3, 0.4, 0.5]), np.array([0.027, 0.032, 0.032, 0.029])

    def ratio(m, **q):
        c = jd.PLANCK18_PAPER
        return np.asarray(effective_sigma_kappa(p, c, z, m, meas, **q)) / np.asarray(
            effective_sigma_kappa(p, c, z, 19.5, meas, **q)
        )

    for m in (19.0, 20.0, 21.0):
        err = np.abs(ratio(m, **SIGMA_QUADRATURE) / ratio(m) - 1)
        assert np.all(err < [1e-2, 3e-3, 4e-3, 2e-2]), (m, err)


def test_no_response_calibration_reaches_the_optimiser(monkeypatch, tmp_path):
    """`optimise --no-response-calibration` takes the response as exact in the sigma
    objectives (OptimiseConfig.response_calibration), as `fisher`'s flag does; by default
    the amplitudes are freed."""
    import jaxdipole.cli.optimise as cmd
    from jaxdipole.cli import main

    class Reached(Exception):
        pass

    seen = []

    def capture(prep, config, out, **kw):
        seen.append(config.response_calibration)
        raise Reached  # the configuration is what this test is about, not the run

    monkeypatch.setattr(cmd, "run_optimise", capture)
    argv = ["optimise", "--objective", "sigma_f", "--out", str(tmp_path), "--no-figures"]
    for extra in ([], ["--no-response-calibration"]):
        with pytest.raises(Reached):
            main(argv + extra)
    assert seen == [True, False]
