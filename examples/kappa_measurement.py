"""``jaxdipole kappa`` on a catalogue whose galaxies carry hidden convergences, from a
population the package's estimators were not built from (docs/sizes.md, "Per-galaxy kappa
from a catalogue").

    python examples/kappa_measurement.py [--variant blanton-shen] [--area 300] [--seed 3]
                                         [--estimator learned] [--workdir DIR]

A deep draw (r < 19.8) of the independent mock is written as a CSV in which a random half
of the galaxies is seen through kappa = +0.02 and the rest through -0.02. The command is
not told which: it fits its population to the catalogue's selected sample, measures the
response from the same sample and writes kappa_hat / response per galaxy. The truth is
two-sided injection of +-0.02 into the unlensed deep draw with the run's own calibration
(the same galaxies magnified both ways: the intrinsic scatter cancels, an error of 1-6%);
the hidden halves' mean kappa_hat difference over 0.04 (times the reported response) is
printed beside it, with the halves' own noise (7-24%). The bound is 1 / sqrt(<s^2>) of the
population's exact score on the unlensed selection.
"""

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from jaxdipole.cli import main as cli
from jaxdipole.galaxies import COLUMNS, independent_mock, true_scores
from jaxdipole.sizes import bin_means, injection_response_fixed, magnify, selected_mask

KAPPA = 0.02
Z_EDGES = np.array([0.1, 0.2, 0.3, 0.4, 0.5])


def write_catalogue(columns, path, bad_rows=()):
    """Write ``columns`` (a Catalogue, or [n, 5] values in COLUMNS order) to ``path`` (CSV,
    identity columns); rows ``bad_rows`` get a negative radius."""
    if not isinstance(columns, np.ndarray):
        columns = np.column_stack([getattr(columns, c) for c in COLUMNS])
    data = np.array(columns, dtype=float)
    data[list(bad_rows), COLUMNS.index("r_half_arcsec")] = -1.0
    np.savetxt(path, data, delimiter=",", header=",".join(COLUMNS), comments="", fmt="%.9g")


def halves_catalogue(deep, path, seed, bad_rows=()):
    """Write ``deep`` with a random half magnified by +KAPPA and the rest by -KAPPA to
    ``path`` (:func:`write_catalogue`). Returns the mask of the +KAPPA half."""
    plus = np.random.default_rng(seed).random(len(deep)) < 0.5
    a, b = magnify(deep, KAPPA), magnify(deep, -KAPPA)
    write_catalogue(
        np.column_stack([np.where(plus, getattr(a, c), getattr(b, c)) for c in COLUMNS]),
        path,
        bad_rows,
    )
    return plus


def read_output(out):
    out = Path(out)
    d = np.genfromtxt(out / "kappa.csv", delimiter=",", names=True)
    return d, json.loads((out / "kappa.json").read_text())


def halves_truth(d, summary, plus, i):
    """Bin ``i``: (the true response from the hidden halves, its error), from kappa.csv's
    kappa_hat (already divided by the reported response, so times it here)."""
    rep = summary["bins"][i]["response"]
    m = (d["bin"] == i) & np.isfinite(d["kappa_hat"])
    kp, km = d["kappa_hat"][m & plus], d["kappa_hat"][m & ~plus]
    ratio = (kp.mean() - km.mean()) / (2 * KAPPA)
    err = np.sqrt(kp.var() / len(kp) + km.var() / len(km)) / (2 * KAPPA)
    return ratio * rep, err * abs(rep)


def injected_truth(path, out, deep, estimator, n_boot=100):
    """The true response of the run's own calibration: two-sided injection of +-KAPPA into
    the unlensed deep draw (the same galaxies magnified both ways, so their intrinsic
    scatter cancels; sizes/calibration.injection_response_fixed), with the calibration the
    run made on the catalogue it was given (its fitted population read back)."""
    from jaxdipole.galaxies import bad_rows, read_catalogue
    from jaxdipole.sizes import KappaConfig, estimator_of, load_population

    seen = read_catalogue(path)
    seen = seen.take(~bad_rows(seen)[0])
    base = seen.take(selected_mask(seen, Z_EDGES))
    est = estimator_of(KappaConfig(catalogue=str(path), estimator=estimator))
    if estimator == "learned":
        calib = est.calibrate(
            base, Z_EDGES, model=load_population(Path(out) / "work" / "population.npz")
        )
    else:
        calib = est.calibrate(base, Z_EDGES)
    return injection_response_fixed(deep, Z_EDGES, est, calib, kappa=KAPPA, n_boot=n_boot)


def main(variant="blanton-shen", area=300.0, seed=3, estimator="learned", workdir=None):
    workdir = Path(workdir or tempfile.mkdtemp(prefix="kappa_measurement_"))
    workdir.mkdir(parents=True, exist_ok=True)
    deep = independent_mock(variant, seed=seed, area_deg2=area)
    path = workdir / f"{variant}_halves.csv"
    plus = halves_catalogue(deep, path, seed=seed + 100)
    out = workdir / f"kappa_{estimator}"
    t = time.time()
    argv = ["kappa", "--catalogue", str(path), "--estimator", estimator, "--out", str(out)]
    if cli(argv + ["--no-progress"]) != 0:
        raise SystemExit("jaxdipole kappa failed")
    seconds = time.time() - t
    d, s = read_output(out)
    base = deep.take(selected_mask(deep, Z_EDGES))
    info, _, _ = bin_means(true_scores(variant, base) ** 2, base.z, Z_EDGES)
    truth = injected_truth(path, out, deep, estimator)
    rows = []
    print(f"\n{variant}, {area:g} deg^2, {len(deep)} rows, jaxdipole kappa in {seconds:.0f} s")
    print(
        "z bin      reported response  true (injection)  |diff|/3 sig  true (hidden halves)"
        "  sigma_eff  bound"
    )
    for i, b in enumerate(s["bins"]):
        halves, dh = halves_truth(d, s, plus, i) if b["informative"] else (np.nan, np.nan)
        row = {
            "response": b["response"],
            "response_error": b["response_error"],
            "true_response": float(truth.eta[i]),
            "true_response_error": float(truth.eta_error[i]),
            "diff_over_allowance": abs(truth.eta[i] - b["response"])
            / (3 * np.hypot(truth.eta_error[i], b["response_error"])),
            "halves_response": halves,
            "halves_response_error": dh,
            "sigma_kappa_effective": b["sigma_kappa_effective"],
            "bound": 1.0 / np.sqrt(info[i]),
        }
        rows.append(row)
        eff = "-" if row["sigma_kappa_effective"] is None else f"{row['sigma_kappa_effective']:.3f}"
        print(
            f"{b['z_min']:.1f}-{b['z_max']:.1f}    {b['response']:.3f} +- {b['response_error']:.3f}"
            f"      {row['true_response']:.3f} +- {row['true_response_error']:.3f}"
            f"    {row['diff_over_allowance']:.2f}        {halves:.3f} +- {dh:.3f}"
            f"      {eff}      {row['bound']:.3f}"
        )
    return {"summary": s, "rows": rows, "seconds": seconds}


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--variant", default="blanton-shen")
    ap.add_argument("--area", type=float, default=300.0)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--estimator", default="learned")
    ap.add_argument("--workdir", default=None)
    a = ap.parse_args()
    main(a.variant, a.area, a.seed, a.estimator, a.workdir)
