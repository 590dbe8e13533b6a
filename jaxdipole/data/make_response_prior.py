"""The learned estimator's response prior: the whole calibration's spread and its validated floor.

    python -m jaxdipole.data.make_response_prior [--draws 8] [--area 300] [--floor-area 600]
                                                [--workdir DIR]

A survey divides kappa_hat by the response it measures from its own catalogue (docs/sizes.md,
"The response from the data"); the Fisher matrices free an amplitude A_i per bin with a
Gaussian prior (docs/fisher.md). Its width has two parts (survey.response_prior_frac):

- **statistical, the whole calibration**: ``--draws`` independent draws of the built-in mock
  (data/bgs_mock.toml, r < 19.5) over ``--area`` deg^2, each run through ``jaxdipole kappa``
  as a survey would (its population refitted, its response measured from its own
  catalogue). The spread of the reported responses over the draws, std / |mean| per bin,
  includes the refit of the population, which the run's own bootstrap (calibration held
  fixed) leaves out. It falls as 1 / sqrt(area): a survey of area A has
  spread x sqrt(area / A).
- **the floor, what the planted checks verify**: on a deep draw (r < 19.8) over
  ``--floor-area`` deg^2 of each mock family (the built-in mock and the independent
  blanton-shen mock, galaxies/independent.py, whose population the estimator was not
  built from), the learned calibration is fitted to the observed sample and its data
  response compared with two-sided injection of +-0.02 into the same galaxies
  (sizes/calibration.paired_response; the intrinsic scatter cancels). The floor per bin is
  (|data - injection| + its paired error) / injection, the larger of the two families:
  the 1-sigma bound on the method's bias that the checks can give. It does not fall with
  area.

Writes data/response_prior.json (every draw's responses, each family's check and the two
parts); the preset desi-bgs-lsst-y1 holds its numbers (response_error_frac at
response_area_deg2, response_floor_frac), and tests/test_survey.py checks that it does.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from importlib import resources
from pathlib import Path

import numpy as np

from jaxdipole.data.make_kappa_noise import Z_EDGES, learned_mock_run

TABLE = "data/response_prior.json"
DRAWS = 8
AREA_DEG2 = 300.0
FLOOR_AREA_DEG2 = 600.0
FIRST_SEED = 101  # the draws' seeds: FIRST_SEED + k (the preset's own run is seed 11)
FLOOR_SEED = 7
FAMILIES = ("bgs-mock", "independent-blanton-shen")


def spread_draw(seed: int, area_deg2: float, workdir) -> list[float]:
    """The learned estimator's reported response per bin on one draw of the built-in mock
    (data/make_kappa_noise.learned_mock_run: its own population fit, its own data)."""
    # the draws' spread is the error; the run's own bootstrap is not used
    summary = learned_mock_run(seed, area_deg2, Path(workdir) / f"draw_{seed}", n_boot=2)
    return [float(b["response"]) for b in summary["bins"]]


def deep_draw(family: str, seed: int, area_deg2: float):
    """A draw of ``family`` past the flux limit (r < 19.8), so that +-0.02 of
    magnification moves galaxies across r = 19.5 both ways."""
    if family == "bgs-mock":
        from jaxdipole.galaxies.mock import bgs_mock, load_mock_params

        params = load_mock_params()
        params["sample"] = {**params["sample"], "r_max": 19.8, "area_deg2": area_deg2}
        return bgs_mock(seed=seed, params=params)
    from jaxdipole.galaxies.independent import independent_mock

    return independent_mock(family.removeprefix("independent-"), seed=seed, area_deg2=area_deg2)


def planted_check(family: str, seed: int, area_deg2: float) -> dict:
    """The learned calibration fitted to the observed sample of a deep draw, its data
    response against paired two-sided injection into the same galaxies."""
    from jaxdipole.sizes.estimators.calibration import paired_response
    from jaxdipole.sizes.estimators.learned import fit_population, learned_estimator
    from jaxdipole.sizes.estimators.response import selected_mask

    deep = deep_draw(family, seed, area_deg2)
    z = np.asarray(Z_EDGES)
    base = deep.take(selected_mask(deep, z))
    est = learned_estimator(seed=seed)
    calib = est.calibrate(base, z, model=fit_population(base, seed=seed))
    res = paired_response(deep, z, est, calib)
    diff = np.abs(res.data - res.truth)
    return {
        "family": family,
        "seed": seed,
        "area_deg2": area_deg2,
        "n_selected": int(len(base)),
        "data_response": res.data.tolist(),
        "injected_response": res.truth.tolist(),
        "difference_error": res.difference_error.tolist(),
        "floor_frac": ((diff + res.difference_error) / np.abs(res.truth)).tolist(),
    }


def make_table(draws=DRAWS, area_deg2=AREA_DEG2, floor_area_deg2=FLOOR_AREA_DEG2, workdir=None):
    """The table data/response_prior.json holds (module docstring)."""
    workdir = Path(workdir or tempfile.mkdtemp(prefix="make_response_prior_"))
    seeds = [FIRST_SEED + k for k in range(draws)]
    responses = np.array([spread_draw(s, area_deg2, workdir) for s in seeds])
    spread = responses.std(axis=0, ddof=1) / np.abs(responses.mean(axis=0))
    checks = [planted_check(f, FLOOR_SEED, floor_area_deg2) for f in FAMILIES]
    floor = np.max([c["floor_frac"] for c in checks], axis=0)
    return {
        "what": "the learned estimator's response prior: the whole calibration's spread over "
        "independent mock draws (at area_deg2; it falls as 1/sqrt(area)) and the floor "
        "the planted checks verify (data/make_response_prior.py)",
        "made_by": "python -m jaxdipole.data.make_response_prior "
        f"--draws {draws} --area {area_deg2:g} --floor-area {floor_area_deg2:g}",
        "z_edges": list(Z_EDGES),
        "spread": {
            "area_deg2": area_deg2,
            "seeds": seeds,
            "responses": responses.tolist(),
            "response_error_frac": [round(float(x), 4) for x in spread],
            # the spread's own relative uncertainty, 1 / sqrt(2 (n - 1)) for Gaussian draws
            "relative_uncertainty": round(1.0 / np.sqrt(2 * (draws - 1)), 3),
        },
        "checks": checks,
        "response_floor_frac": [round(float(x), 4) for x in floor],
    }


def stored_table() -> dict:
    return json.loads(resources.files("jaxdipole").joinpath(TABLE).read_text())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--draws", type=int, default=DRAWS)
    ap.add_argument("--area", type=float, default=AREA_DEG2)
    ap.add_argument("--floor-area", type=float, default=FLOOR_AREA_DEG2)
    ap.add_argument("--workdir", default=None)
    a = ap.parse_args(argv)
    table = make_table(a.draws, a.area, a.floor_area, a.workdir)
    path = Path(str(resources.files("jaxdipole").joinpath(TABLE)))
    path.write_text(json.dumps(table, indent=1) + "\n")
    s = table["spread"]
    print(f"response_area_deg2 = {s['area_deg2']:g}")
    print("response_error_frac = [" + ", ".join(f"{x:.4f}" for x in s["response_error_frac"]) + "]")
    print(
        "response_floor_frac = ["
        + ", ".join(f"{x:.4f}" for x in table["response_floor_frac"])
        + "]"
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
