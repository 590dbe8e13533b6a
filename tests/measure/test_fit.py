"""The fit (measure/fit.py, measure/fit_run.py, jaxdipole fit): generalised least squares
against an independent solver, A_D recovered from data drawn about a known template with a
known covariance, the velocity template against the forecast's Doppler coefficient, and the
command line from measure --jackknife to fit.json."""

import contextlib
import io
import json

import numpy as np
import pytest
from test_catalogue_estimator import _patch

from jaxdipole.cli import main
from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.dipole.doppler import doppler_coefficient
from jaxdipole.errors import ConfigError
from jaxdipole.measure.estimator import MeasureConfig
from jaxdipole.measure.expectation import b0_bias, footprint_expectation
from jaxdipole.measure.fit import FitConfig, fit_amplitudes, gls_amplitude
from jaxdipole.sky.geometry import background_table


def _spd(rng, p):
    a = rng.normal(size=(p, p))
    return a @ a.T + p * np.eye(p)


def test_gls_is_the_whitened_least_squares_solution():
    """A_D, its error and chi^2 against numpy's lstsq on the Cholesky-whitened system."""
    rng = np.random.default_rng(0)
    p = 7
    cov = _spd(rng, p)
    t, xi = rng.normal(size=p), rng.normal(size=p)
    got = gls_amplitude(xi, t, np.linalg.inv(cov))
    w = np.linalg.inv(np.linalg.cholesky(cov))
    (a,), res, _, _ = np.linalg.lstsq((w @ t)[:, None], w @ xi, rcond=None)
    assert got["A_D"] == pytest.approx(a, rel=1e-12)
    assert got["chi2"] == pytest.approx(res[0], rel=1e-10)
    assert got["A_D_error"] == pytest.approx(1 / np.linalg.norm(w @ t), rel=1e-12)
    assert got["dof"] == p - 1


def test_amplitudes_from_data_drawn_about_a_known_template():
    """xi = 0.7 t + n, n drawn from C: over 400 draws the per-bin and combined A_D average
    to 0.7 within 3 standard errors, their scatter is the reported error within 10% (the
    spread of a standard deviation from 400 draws is 3.5%), and chi^2 averages to dof."""
    rng = np.random.default_rng(1)
    nb, p = 3, 5
    covs = [_spd(rng, p) * 1e-2 for _ in range(nb)]
    joint = np.zeros((nb * p, nb * p))
    for i, c in enumerate(covs):
        joint[i * p : (i + 1) * p, i * p : (i + 1) * p] = c
    cov = {"per_bin": covs, "joint": joint, "hartlap_per_bin": 1.0, "hartlap_joint": 1.0}
    t = rng.normal(size=(nb, p))
    fits = []
    for _ in range(400):
        noise = np.concatenate([rng.multivariate_normal(np.zeros(p), c) for c in covs])
        fits.append(fit_amplitudes(0.7 * t + noise.reshape(nb, p), t, cov, [0.1, 0.2, 0.3, 0.4]))
    comb = np.array([f["combined"]["A_D"] for f in fits])
    err = fits[0]["combined"]["A_D_error"]
    assert abs(comb.mean() - 0.7) < 3 * err / np.sqrt(400)
    assert comb.std() == pytest.approx(err, rel=0.1)
    for i in range(nb):
        a = np.array([f["bins"][i]["A_D"] for f in fits])
        e = fits[0]["bins"][i]["A_D_error"]
        assert abs(a.mean() - 0.7) < 3 * e / np.sqrt(400)
        assert a.std() == pytest.approx(e, rel=0.1)
    chi2 = np.array([f["combined"]["chi2"] for f in fits])
    assert chi2.mean() == pytest.approx(nb * p - 1, rel=0.1)


def test_velocity_template_scales_by_the_forecasts_doppler_coefficient():
    """The template with epsilon_z over the one without, in a thin bin: the ratio of the
    Doppler coefficients (dipole/doppler.py, the forecast's law) at the bin's middle, to
    0.5% (the coefficient varies across the bin and the kappa positions' spread; the same
    subsamples enter both, so their Monte Carlo noise cancels)."""
    rng = np.random.default_rng(2)
    randoms = _patch(rng, 20000, z_lo=0.24, z_hi=0.26, ra=(140.0, 200.0), dec=(-10.0, 30.0))
    config = MeasureConfig(z_edges=(0.24, 0.26), d_mpc_h=(20.0, 40.0), width_mpc_h=20.0)
    power = lambda k: 2e4 * (k / 0.02) / (1 + (k / 0.02) ** 2.5)  # noqa: E731
    args = (randoms, PLANCK18_PAPER, config, b0_bias(1.3, PLANCK18_PAPER), power)
    kw = dict(n_numbers=600, n_kappa=6000)
    base = footprint_expectation(*args, **kw)
    vel = footprint_expectation(*args, **kw, redshift_response=[-1.3])
    bg = background_table(PLANCK18_PAPER, 0.3)
    r, calh = (np.interp(0.25, bg["z"], bg[k]) for k in ("r", "calH"))
    want = doppler_coefficient(calh, r, -1.3 * 1.25) / doppler_coefficient(calh, r)
    np.testing.assert_allclose(vel / base, want, rtol=5e-3)
    assert want < 0.6  # a negative epsilon_z lowers the Doppler term at z = 0.25


def _write(path, cat, kappa=False):
    cols = [cat.ra_deg, cat.dec_deg, cat.z] + ([cat.kappa_hat] if kappa else [])
    names = "ra_deg,dec_deg,z" + (",kappa_hat" if kappa else "")
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=names, comments="")


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def test_measure_with_jackknife_then_fit_writes_fit_json(tmp_path):
    """measure --jackknife 12 then fit --covariance jackknife: fit.json carries the
    contract's keys, its combined A_D is the GLS solution of its own template and
    covariance, a second fit with --d-min reuses the template (no second computation);
    refusals name the option: no redshift response for 'velocity', no noise covariance."""
    rng = np.random.default_rng(3)
    ra, dec = (150.0, 175.0), (0.0, 15.0)
    numbers, randoms = _patch(rng, 2500, ra=ra, dec=dec), _patch(rng, 10000, ra=ra, dec=dec)
    kappa = _patch(rng, 2500, ra=ra, dec=dec, kappa=rng.normal(scale=0.3, size=2500))
    paths = {k: tmp_path / f"{k}.csv" for k in ("numbers", "randoms", "kappa")}
    _write(paths["numbers"], numbers)
    _write(paths["randoms"], randoms)
    _write(paths["kappa"], kappa, kappa=True)
    m = tmp_path / "m"
    argv = ["measure", *sum([[f"--{k}", str(p)] for k, p in paths.items()], [])]
    argv += ["--z-edges", "0.1,0.2", "--separations", "20,40,60", "--width", "20"]
    argv += ["--method", "pairs", "--jackknife", "12", "--out", str(m), "--no-progress"]
    code, printed, _ = _run(argv)
    assert code == 0, printed
    summary = json.loads((m / "measure.json").read_text())
    assert summary["jackknife_regions"]["n_regions"] == 12
    assert len(summary["bins"][0]["xi_jackknife"]) == 12
    assert "xi_jackknife_err" in (m / "measure.csv").read_text().splitlines()[0]

    fit = ["fit", "--measurement", str(m), "--n-numbers", "300", "--n-kappa", "2000"]
    code, printed, err = _run(fit)
    assert code == 2 and "'redshift_response'" in err and "(--redshift-response)" in err
    code, printed, err = _run(fit + ["--covariance", "noise", "--redshift-response", "-1"])
    assert code == 2 and "no noise covariance" in err and "(--covariance)" in err
    code, printed, err = _run(fit + ["--redshift-response", "-1.2"])
    assert code == 0, err
    assert "computing the template" in err and "combined" in printed
    res = json.loads((m / "fit.json").read_text())
    row = res["fit"]["bins"][0]
    assert set(row) >= {"z_lo", "z_hi", "A_D", "A_D_error", "chi2", "dof"}
    assert set(res["fit"]["combined"]) >= {"A_D", "A_D_error"}
    assert res["covariance"]["kind"] == "jackknife" and res["template"]["redshift_response"] == [
        -1.2
    ]
    t = np.asarray(res["template"]["xi"])
    c = np.asarray(res["covariance"]["per_bin"][0])
    h = res["covariance"]["hartlap_factor_per_bin"]
    assert h == pytest.approx((12 - 3 - 2) / 11)
    xi = np.asarray(summary["bins"][0]["xi"])
    want = gls_amplitude(xi, t[0], h * np.linalg.inv(c))
    assert row["A_D"] == pytest.approx(want["A_D"], rel=1e-12)
    code, printed, err = _run(fit + ["--redshift-response", "-1.2", "--d-min", "30"])
    assert code == 0 and "computing the template" not in err
    assert json.loads((m / "fit.json").read_text())["template"]["d_mpc_h"] == [40.0, 60.0]
    # a covariance from elsewhere (e.g. mocks): the same GLS, the Hartlap factor of its
    # sample count, the shape and the option pairing refused by name
    np.save(tmp_path / "cov.npy", 2.0 * c[None])
    args = fit + ["--redshift-response", "-1.2", "--covariance", "file"]
    code, printed, err = _run(args + ["--covariance-file", str(tmp_path / "cov.npy")])
    assert code == 0 and "computing the template" not in err, err
    res = json.loads((m / "fit.json").read_text())
    want = gls_amplitude(xi, t[0], np.linalg.inv(2.0 * c))
    assert res["fit"]["bins"][0]["A_D"] == pytest.approx(want["A_D"], rel=1e-12)
    assert res["fit"]["bins"][0]["A_D_error"] == pytest.approx(want["A_D_error"], rel=1e-12)
    code, _, err = _run(
        args + ["--covariance-file", str(tmp_path / "cov.npy"), "--covariance-samples", "40"]
    )
    assert json.loads((m / "fit.json").read_text())["covariance"][
        "hartlap_factor_per_bin"
    ] == pytest.approx(35 / 39)
    np.save(tmp_path / "bad.npy", np.eye(4))
    code, _, err = _run(args + ["--covariance-file", str(tmp_path / "bad.npy")])
    assert code == 2 and "shape [4, 4]" in err and "(--covariance-file)" in err
    code, _, err = _run(args)
    assert code == 2 and "needs 'covariance_file'" in err
    with pytest.raises(ConfigError, match="'doppler_response' = 'velocity' needs"):
        FitConfig(bias_b0=1.3)
