"""Null tests (measure/nulls.py, jaxdipole nulls): the shuffles' chi^2 on pure noise follows
its distribution, a mark equal to kappa_hat is kappa_hat's own measurement with beta = 1,
and the command line writes nulls.json and names what it refuses."""

import dataclasses
import json

import numpy as np
import pytest
from scipy.stats import chi2 as chi2_dist
from test_catalogue_estimator import _patch
from test_fit import _run

from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.errors import ConfigError
from jaxdipole.measure.estimator import MeasureConfig, measure_dipole
from jaxdipole.measure.nulls import NullConfig, mark_null, shuffle_nulls

CONFIG = MeasureConfig(
    z_edges=(0.1, 0.2), d_mpc_h=(20.0, 40.0, 60.0), width_mpc_h=20.0, noise_errors=True
)


def _catalogues(rng):
    numbers, randoms = _patch(rng, 1500), _patch(rng, 6000)
    kappa = _patch(rng, 1500, kappa=rng.normal(scale=0.3, size=1500))
    return numbers, randoms, kappa


def test_shuffles_of_pure_noise_follow_the_chi2_distribution():
    """Unclustered numbers, kappa pure noise: the 12 shuffles' summed chi^2 (36 dof) lies
    within the distribution's 0.1%-99.9% quantiles, each shuffle keeps the number counts'
    redshifts (the same values, permuted) and the same seed gives the same shuffles."""
    numbers, randoms, kappa = _catalogues(np.random.default_rng(31))
    config = NullConfig(shuffles=12, seed=4)
    runs = shuffle_nulls(numbers, randoms, kappa, PLANCK18_PAPER, CONFIG, config)
    total, dof = sum(r["chi2"] for r in runs), sum(r["dof"] for r in runs)
    assert dof == 36
    assert chi2_dist.ppf(1e-3, dof) < total < chi2_dist.ppf(1 - 1e-3, dof), total
    assert all(0 <= r["p_value"] <= 1 for r in runs)
    again = shuffle_nulls(numbers, randoms, kappa, PLANCK18_PAPER, CONFIG, config)
    assert [r["chi2"] for r in again] == [r["chi2"] for r in runs]
    assert len({r["chi2"] for r in runs}) == 12  # each shuffle its own permutation


def test_a_mark_equal_to_kappa_hat_is_its_own_measurement():
    """mark = kappa_hat: beta = 1, xi_mark = the measurement of kappa_hat less its mean in
    the bin, chi^2 = that measurement's against its noise covariance, leak = xi_mark."""
    numbers, randoms, kappa = _catalogues(np.random.default_rng(32))
    res = mark_null(numbers, randoms, kappa, kappa.kappa_hat, PLANCK18_PAPER, CONFIG)
    assert res["beta"] == [pytest.approx(1.0, rel=1e-12)]
    centred = dataclasses.replace(kappa, kappa_hat=kappa.kappa_hat - kappa.kappa_hat.mean())
    want = measure_dipole(numbers, randoms, centred, PLANCK18_PAPER, CONFIG)[0]
    np.testing.assert_allclose(res["xi"][0], want["xi"], rtol=1e-12)
    np.testing.assert_allclose(res["leak"][0], want["xi"], rtol=1e-12)
    chi2 = want["xi"] @ np.linalg.solve(want["noise_cov"], want["xi"])
    assert res["chi2"] == pytest.approx(chi2, rel=1e-10) and res["dof"] == 3


def test_nulls_command_writes_nulls_json_and_names_a_bad_mark(tmp_path):
    """measure then nulls --shuffles 2 --mark psf (a column of the kappa file): nulls.json
    holds both tests with their p-values; a mark that is not a column, and a negative
    number of shuffles, are refused naming the option."""
    rng = np.random.default_rng(33)
    numbers, randoms, kappa = _catalogues(rng)
    paths = {k: tmp_path / f"{k}.csv" for k in ("numbers", "randoms", "kappa")}
    for kind, cat in (("numbers", numbers), ("randoms", randoms)):
        np.savetxt(
            paths[kind],
            np.column_stack([cat.ra_deg, cat.dec_deg, cat.z]),
            delimiter=",",
            header="ra_deg,dec_deg,z",
            comments="",
        )
    psf = rng.normal(1.0, 0.1, len(kappa.z))
    np.savetxt(
        paths["kappa"],
        np.column_stack([kappa.ra_deg, kappa.dec_deg, kappa.z, kappa.kappa_hat, psf]),
        delimiter=",",
        header="ra_deg,dec_deg,z,kappa_hat,psf",
        comments="",
    )
    m = tmp_path / "m"
    argv = ["measure", *sum([[f"--{k}", str(p)] for k, p in paths.items()], [])]
    argv += ["--z-edges", "0.1,0.2", "--separations", "20,40,60", "--width", "20"]
    code, printed, err = _run([*argv, "--noise-errors", "--out", str(m), "--no-progress"])
    assert code == 0, err
    code, printed, err = _run(
        ["nulls", "--measurement", str(m), "--shuffles", "2", "--mark", "psf"]
    )
    assert code == 0, err
    res = json.loads((m / "nulls.json").read_text())
    assert len(res["shuffles"]["runs"]) == 2 and 0 <= res["shuffles"]["p_value"] <= 1
    assert set(res["marks"]["psf"]) >= {"chi2", "dof", "p_value", "beta", "leak", "xi"}
    assert res["measure_config"]["noise_errors"] is True and "all 2 shuffles" in printed
    code, _, err = _run(["nulls", "--measurement", str(m), "--shuffles", "0", "--mark", "nope"])
    assert code == 2 and "'marks' (--mark)" in err and "nope" in err, err
    code, _, err = _run(["nulls", "--measurement", str(m), "--shuffles", "-1"])
    assert code == 2 and "'shuffles' (--shuffles)" in err, err
    with pytest.raises(ConfigError, match="'marks'"):
        NullConfig(marks=("",))
    # a split needs the measurement's fit (its options fit each half)
    split = ["nulls", "--measurement", str(m), "--shuffles", "0", "--split", "psf"]
    code, _, err = _run(split)
    assert code == 2 and "'splits' (--split)" in err and "no fit.json" in err, err
    fit = ["fit", "--measurement", str(m), "--covariance", "noise", "--n-numbers", "300"]
    fit += ["--n-kappa", "1000", "--doppler-response", "magnification"]
    code, _, err = _run(fit)
    assert code == 0, err
    code, printed, err = _run(split)
    assert code == 0, err
    res = json.loads((m / "nulls.json").read_text())["splits"]["psf"]
    assert set(res) >= {"rule", "halves", "z", "p_value"} and 0 <= res["p_value"] <= 1
    assert "split psf: A_D" in printed and "median" in res["rule"][0]


def test_split_halves_take_two_values_by_value_and_others_at_the_weighted_median():
    """A 0/1 column splits by value; a continuous one at the weighted median (each half
    about half the weight); a column constant in a bin is refused, naming the option."""
    from jaxdipole.measure.nulls import split_halves

    rng = np.random.default_rng(34)
    kappa = _patch(rng, 2000, kappa=rng.normal(size=2000))
    kappa = dataclasses.replace(kappa, weight=rng.uniform(0.5, 2.0, 2000))
    flag = (rng.random(2000) < 0.3).astype(float)
    high, rules = split_halves(flag, kappa, (0.1, 0.2))
    np.testing.assert_array_equal(high, flag == 1)
    assert "two values" in rules[0]
    depth = rng.normal(size=2000)
    high, rules = split_halves(depth, kappa, (0.1, 0.2))
    share = kappa.weight[high].sum() / kappa.weight.sum()
    assert abs(share - 0.5) < 2.0 / 2000 * 2.0 and "median" in rules[0]
    assert depth[high].min() >= depth[~high].max()
    with pytest.raises(ConfigError, match="'splits'"):
        split_halves(np.ones(2000), kappa, (0.1, 0.2))


def _planted_dipole(numbers, kappa, radius_mpc_h=60.0):
    """Per kappa object, sum over the number counts within ``radius`` of (r_n - r_k) / d:
    a kappa field that leans towards the number counts behind it, a dipole along the line
    of sight (sky/geometry positions)."""
    from scipy.spatial import cKDTree

    from jaxdipole.sky.geometry import distance_table, positions_mpc_h

    table = distance_table(PLANCK18_PAPER, 0.25)
    xn, _ = positions_mpc_h(numbers, table)
    xk, _ = positions_mpc_h(kappa, table)
    rn, rk = np.linalg.norm(xn, axis=1), np.linalg.norm(xk, axis=1)
    out = np.zeros(len(xk))
    for k, near in enumerate(cKDTree(xn).query_ball_point(xk, radius_mpc_h)):
        near = np.asarray(near, dtype=int)
        d = np.linalg.norm(xn[near] - xk[k], axis=1)
        ok = d > 1.0
        out[k] = np.sum((rn[near][ok] - rk[k]) / d[ok])
    return out


def test_a_split_tells_a_signal_in_one_half_from_one_in_both():
    """A dipole planted in every kappa object: the halves of a random split agree (|z| < 3);
    planted only in the objects whose column is high: the low half's amplitude is zero
    within its error and the split's p-value is below 1e-3. The template is the full
    sample's measured xi (a split compares amplitudes; any template both halves share)."""
    from jaxdipole.measure.nulls import split_null

    rng = np.random.default_rng(35)
    numbers, randoms = _patch(rng, 3000), _patch(rng, 12000)
    kappa = _patch(rng, 3000, kappa=np.zeros(3000))
    planted = _planted_dipole(numbers, kappa)
    planted *= 1.0 / planted.std()
    noise = rng.normal(scale=1.0, size=3000)
    column = rng.random(3000)
    keep = np.ones(3, dtype=bool)

    def run(kappa_hat):
        cat = dataclasses.replace(kappa, kappa_hat=kappa_hat)
        t = np.array(
            [b["xi"] for b in measure_dipole(numbers, randoms, cat, PLANCK18_PAPER, CONFIG)]
        )
        return split_null(numbers, randoms, cat, column, PLANCK18_PAPER, CONFIG, lambda h: t, keep)

    both = run(noise + planted)
    assert abs(both["z"]) < 3.0, both["z"]
    assert both["halves"]["low"]["A_D"] / both["halves"]["low"]["A_D_error"] > 5
    one = run(noise + planted * (column >= np.median(column)))
    low = one["halves"]["low"]
    assert abs(low["A_D"]) < 3.0 * low["A_D_error"], low
    assert one["p_value"] < 1e-3 and one["z"] < 0, one["z"]
    assert sum(one["halves"]["low"]["n_kappa"]) + sum(one["halves"]["high"]["n_kappa"]) == 3000
