"""The kappa response calibrated from the observed catalogue, and the learned likelihood
estimator, on three populations: the built-in mock and the two variants of the
independent mock (docs/sizes.md, "The response from the data").

    python examples/kappa_calibration.py [--n-boot 40] [--families mock,blanton-shen,...]

For each population a deep draw (r < 19.8) is the truth; the survey sees its r < 19.5
selection only. Per estimator and bin: the response from the data alone (one-sided
de-magnification, sizes/estimators/calibration.py), the true response (two-sided injection of
kappa = +-0.02 into the deep draw with the same calibration), the pull between them (in the
error of their difference from one paired bootstrap, sizes/calibration.paired_response), the
scatter of kappa_hat and sigma_kappa,effective = scatter / |data response|; and the bound:
1/sqrt(<s^2>) of the population's own exact score (the independent mock's
``true_scores``; the galaxy model's score on the built-in mock).
"""

import argparse
import json
import time

import numpy as np

from jaxdipole.galaxies import VARIANTS, bgs_mock_past_limit, independent_mock, true_scores
from jaxdipole.sizes import (
    ESTIMATORS,
    ScoreEstimator,
    data_response,
    injection_response_fixed,
    known_model_estimator,
    learned_estimator,
    paired_response,
    selected_mask,
)

Z_EDGES = np.array([0.1, 0.2, 0.3, 0.4, 0.5])


def true_score_estimator(variant):
    return ScoreEstimator(
        "true score", fit=lambda base, z: variant, score=lambda v, cat: true_scores(v, cat)
    )


def family(name, seed):
    if name == "mock":
        return bgs_mock_past_limit(seed=seed), known_model_estimator()
    return independent_mock(name, seed=seed), true_score_estimator(name)


def main(families, n_boot=40, seed=1, out=None):
    results = {}
    for fam in families:
        deep, bound = family(fam, seed)
        base = deep.take(selected_mask(deep, Z_EDGES))
        rows = {}
        for est in (
            ESTIMATORS["paper"],
            ESTIMATORS["invariant"],
            learned_estimator(seed=seed),
            bound,
        ):
            t = time.time()
            calib = est.calibrate(base, Z_EDGES)
            data = data_response(base, Z_EDGES, est, calib=calib, n_boot=n_boot, seed=seed)
            truth = injection_response_fixed(deep, Z_EDGES, est, calib, n_boot=n_boot, seed=seed)
            # the pull in the error of the difference from one paired bootstrap: the two
            # responses share the selected galaxies
            pull = paired_response(
                deep, Z_EDGES, est, calib, n_boot=max(n_boot, 50), seed=seed
            ).pull
            rows[est.name] = {
                "data_response": data.eta.tolist(),
                "data_response_error": data.eta_error.tolist(),
                "true_response": truth.eta.tolist(),
                "true_response_error": truth.eta_error.tolist(),
                "pull": pull.tolist(),
                "scatter": truth.scatter.tolist(),
                "sigma_kappa_effective": (truth.scatter / np.abs(data.eta)).tolist(),
                "seconds": time.time() - t,
            }
            if hasattr(calib, "model") and hasattr(calib.model, "identity"):
                rows[est.name]["population_model"] = calib.model.identity()
        results[fam] = rows
        print(f"\n{fam}: {len(base)} selected galaxies (deep draw {len(deep)})")
        print(
            "estimator      quantity          "
            + "  ".join(f"z {a:.1f}-{b:.1f}" for a, b in zip(Z_EDGES[:-1], Z_EDGES[1:]))
        )
        for name, r in rows.items():
            for q, fmt in (
                ("data_response", "{:+9.3f}"),
                ("data_response_error", "{:9.3f}"),
                ("true_response", "{:+9.3f}"),
                ("pull", "{:+9.2f}"),
                ("sigma_kappa_effective", "{:9.3f}"),
            ):
                print(f"{name:14s} {q:17s} " + "  ".join(fmt.format(x) for x in r[q]))
        if out:
            with open(out, "w") as fh:
                json.dump(results, fh, indent=1)
    return results


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--n-boot", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--families", default=",".join(("mock",) + VARIANTS))
    ap.add_argument("--out", default=None, help="write the numbers as JSON")
    a = ap.parse_args()
    main(a.families.split(","), a.n_boot, a.seed, a.out)
