"""The one preparation step: every stage sees the forecast options the user chose.

A CAMB table or a shell width used to be dropped where Fisher and the optimiser rebuilt
their integrals; here each stage's numbers are compared with the forecast's own for the
same options (exact to rounding), and with the defaults (they must differ).
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import tolerances as tol

from jaxdipole.design.optimise import OptimiseConfig, make_problem, objective_at_design
from jaxdipole.dipole.covariance import covariance_terms
from jaxdipole.dipole.options import ForecastOptions, Nonlinear
from jaxdipole.dipole.pipeline import run_prepared
from jaxdipole.dipole.prepare import prepare, resolve_shells
from jaxdipole.dipole.signal import xi_dipole
from jaxdipole.errors import ConfigError, FisherError
from jaxdipole.fisher.matrix import (
    FisherSetup,
    fiducial_values,
    fisher_per_bin,
    model,
    parameter_names,
)
from jaxdipole.fisher.run import run_fisher

OPTIONS = {
    "default": ForecastOptions(),
    "shell": ForecastOptions(shells="paper"),
    "camb": ForecastOptions(power="camb"),
    "bel": ForecastOptions(nonlinear=Nonlinear(spectra="bel2019", fog_sigma_v_mpc_h=3.0)),
}


class _Lazy(dict):
    """Each option set prepared when a test first asks for it: the Bel et al. one costs a
    halofit compile that only the slow tests need."""

    def __init__(self, make):
        super().__init__()
        self._make = make

    def __missing__(self, name):
        self[name] = self._make(name)
        return self[name]

    def items(self):
        return [(name, self[name]) for name in OPTIONS]


@pytest.fixture(scope="module")
def prepared(preset, cosmo):
    # the preset's own separations: its default preparation is the one the CLI and
    # jd.forecast tests compile, loaded here from the store when they ran first
    return _Lazy(lambda name: prepare(preset, cosmo, OPTIONS[name]))


# slow: 14 s (three forecasts); the same prepared options meet the optimiser and the Fisher
# matrices in the default run
@pytest.mark.slow
def test_options_change_the_forecast(prepared):
    # (the Bel et al. spectra's change: tests/test_spectra.py, in every bin)
    snr = {k: run_prepared(prepared[k]).snr_all for k in ("default", "shell", "camb")}
    assert abs(snr["shell"] / snr["default"] - 1) > 1e-3
    assert abs(snr["camb"] / snr["default"] - 1) > 1e-4
    assert (
        prepared["camb"].options.power == "camb" and prepared["camb"].tables.power_table is not None
    )


@pytest.mark.parametrize(
    "name",
    [
        "default",
        pytest.param("shell", marks=pytest.mark.slow),
        pytest.param("camb", marks=pytest.mark.slow),
        pytest.param("bel", marks=pytest.mark.slow),
    ],
)
def test_optimiser_objective_is_the_forecast_with_the_same_options(prepared, name):
    prep = prepared[name]
    prob = make_problem(prep, OptimiseConfig())
    got = -float(objective_at_design(19.5, prep.survey.l_p_mpc_h, prob))
    np.testing.assert_allclose(got, run_prepared(prep).snr_all, rtol=tol.EXACT)


# shell slow (10 s): the CAMB table exercises the same path by default, and the shells'
# width reaches the Fisher model's rebuilt integrals in the next test's default case
@pytest.mark.parametrize(
    "name",
    [
        pytest.param("shell", marks=pytest.mark.slow),
        "camb",
        pytest.param("bel", marks=pytest.mark.slow),
    ],
)
def test_fisher_is_built_on_the_forecast_with_the_same_options(prepared, name):
    """F_f,b of the dipole equals J^T C^-1 J from the forecast's own xi and covariance of
    the same prepared survey (J by autodiff of xi_dipole), and differs from the default's."""
    prep = prepared[name]
    # the (f, b) block: the response amplitudes are the other test's (test_fisher.py)
    res = run_fisher(prep, growths=("f",), probes=("dipole",), response_calibration=False)
    n = prep.survey.n_bins
    names = parameter_names(n, "f")

    def xi_of(theta):
        nums = dataclasses.replace(prep.numbers, f=theta[:n], b=theta[n:])
        return xi_dipole(nums, prep.integ)

    theta = jnp.concatenate([prep.numbers.f, prep.numbers.b])
    jac = jax.jacfwd(xi_of)(theta)  # [n_bins, n_d, n_par]
    cov = covariance_terms(prep.numbers, prep.integ, prep.options.noise).total(
        prep.options.kappa_shot
    )
    direct = sum(
        np.asarray(jac[i]).T @ np.linalg.solve(np.asarray(cov[i]), np.asarray(jac[i]))
        for i in range(n)
    )
    got = np.asarray(res["sets"]["f_dipole"]["fisher_per_bin"]).sum(0)
    np.testing.assert_allclose(got, direct, rtol=1e-9, atol=1e-12 * np.abs(direct).max())
    assert res["forecast_options"] == prep.options.as_dict()
    base = run_fisher(
        prepared["default"], growths=("f",), probes=("dipole",), response_calibration=False
    )
    base = np.asarray(base["sets"]["f_dipole"]["fisher_per_bin"]).sum(0)
    diag = np.diag(got) / np.diag(base) - 1
    assert np.max(np.abs(diag)) > 1e-4
    assert list(res["sets"]["f_dipole"]["names"]) == list(names)


@pytest.mark.parametrize("name", ["shell", pytest.param("bel", marks=pytest.mark.slow)])
def test_fisher_rebuilds_integrals_with_the_users_options(prepared, name):
    """With a cosmological parameter free the integrals are rebuilt inside the model: at the
    fiducial point that rebuild is the forecast's own signal, shells and spectra included."""
    prep = prepared[name]
    names = parameter_names(prep.survey.n_bins, "f", bias=True, cosmology=("h",))
    setup = FisherSetup(names=names, probe="dipole")
    theta = jnp.asarray(
        fiducial_values(names, prep.cosmo, prep.numbers, np.asarray(prep.survey.z_mid))
    )
    x, cov = model(
        theta, setup, prep.cosmo, prep.numbers, prep.z_edges, prep.integ, None, prep.tables, None
    )
    fc = run_prepared(prep)
    np.testing.assert_allclose(np.asarray(x), np.asarray(fc.result.xi), rtol=1e-10)
    np.testing.assert_allclose(np.asarray(cov), np.asarray(fc.result.cov), rtol=1e-10)


def test_fisher_refuses_cosmology_with_a_tabulated_spectrum(prepared):
    prep = prepared["camb"]
    names = parameter_names(prep.survey.n_bins, "f", bias=True, cosmology=("sigma8",))
    theta = jnp.asarray(
        fiducial_values(names, prep.cosmo, prep.numbers, np.asarray(prep.survey.z_mid))
    )
    with pytest.raises(FisherError, match="tabulated P"):
        fisher_per_bin(
            theta,
            FisherSetup(names=names, probe="dipole"),
            prep.cosmo,
            prep.numbers,
            prep.z_edges,
            prep.integ,
            None,
            prep.tables,
            None,
        )


def test_bad_options_name_the_field():
    with pytest.raises(ConfigError, match="'shell_width_mpc_h' = -1"):
        ForecastOptions(shell_width_mpc_h=-1.0)
    with pytest.raises(ConfigError, match="'power' .* 'ccl'"):
        ForecastOptions(power="ccl")
    with pytest.raises(ConfigError, match="'noise'"):
        ForecastOptions(noise="pixel")
    with pytest.raises(ConfigError, match="'spectra' = 'halo'"):
        Nonlinear(spectra="halo")
    with pytest.raises(ConfigError, match="'fog' = 'cauchy'"):
        Nonlinear(fog="cauchy")
    with pytest.raises(ConfigError, match="fog_sigma_v_mpc_h.*-1") as exc:
        ForecastOptions.from_flat({"fog_sigma_v_mpc_h": -1.0})
    # the option is named by field; the command line adds its flag (cli/flags.py)
    assert exc.value.fields == ("fog_sigma_v_mpc_h",)
    with pytest.raises(ConfigError, match="paper.s shells have width l_p"):
        ForecastOptions(shells="paper", shell_width_mpc_h=10.0)
    with pytest.raises(ConfigError, match="'sky' = 'round'"):
        ForecastOptions(sky="round")


def test_power_and_sky_refusals(preset, cosmo):
    """Tables that carry another P(k) than the options name, and separations that would put
    the full-sky kappa galaxy at the observer, are refused with the cause named."""
    from jaxdipole.dipole.prepare import make_tables, resolve_shells

    # refused before any integral is compiled
    emu_tables = make_tables(cosmo, resolve_shells(ForecastOptions(), preset))
    with pytest.raises(ConfigError, match="'power' = 'eh'.*PowerEmulator"):
        prepare(preset, cosmo, ForecastOptions(power="eh"), tables=emu_tables)
    near = preset.replace(z_edges=(0.03, 0.2, 0.3, 0.4, 0.5))
    with pytest.raises(ConfigError, match="separations_mpc_h.*'sky' 'flat'"):
        prepare(near, cosmo)


def test_contiguous_shells_need_even_separations(preset, cosmo):
    sv = preset.replace(separations_mpc_h=(10.0, 20.0, 40.0))
    with pytest.raises(ConfigError, match="uneven.*'shells' 'paper'"):
        prepare(sv, cosmo)
    # the width prepare() records (resolve_shells, what it calls first; no integrals built)
    assert resolve_shells(ForecastOptions(shells="paper"), sv).shell_width_mpc_h is None
    wide = preset.replace(separations_mpc_h=(10.0, 40.0, 70.0))
    with pytest.raises(ConfigError, match=r"\[l_p, 2 d_min\]"):
        prepare(wide, cosmo)
    assert resolve_shells(ForecastOptions(), preset).shell_width_mpc_h == 10.0


@pytest.mark.parametrize("probe", ["dipole", pytest.param("clustering", marks=pytest.mark.slow)])
def test_fisher_scale_cut_is_the_fisher_of_the_kept_separations(prepared, probe):
    """Masking the data vector below d_min (each probe its own cut) gives the Fisher matrix
    of the survey whose separations start there."""
    prep = prepared["default"]
    cut = prep.with_survey(
        prep.survey.replace(
            separations_mpc_h=tuple(d for d in prep.survey.separations_mpc_h if d >= 50)
        )
    )
    probes = (probe,)
    kw = dict(growths=("f",), probes=probes)
    masked = run_fisher(prep, d_min_dipole_mpc_h=50.0, d_min_clustering_mpc_h=50.0, **kw)
    direct = run_fisher(cut, **kw)
    for key in (f"f_{p}" for p in probes):
        np.testing.assert_allclose(
            masked["sets"][key]["fisher"], direct["sets"][key]["fisher"], rtol=1e-8
        )
    assert masked["d_min_dipole_mpc_h"] == 50.0
