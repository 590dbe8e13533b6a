"""The preset's kappa noise per galaxy and its response calibration.

    python -m jaxdipole.data.make_kappa_noise [--bound] [--area 2000] [--seed 11] [--workdir DIR]

Default: the ``learned`` estimator (sizes/estimators/learned.py), as a survey would run it:
``jaxdipole kappa`` (sizes/kappa_run.py) on the built-in mock (data/bgs_mock.toml, r < 19.5)
drawn over ``--area`` deg^2, its population and its response learned from that catalogue
alone. Per bin, sigma_kappa,effective = sqrt(scatter^2 + measured^2) / abs(response), with
the paper's LSST Y1 measurement noise (its Table 2); the same run gives the environment
bias and the redshift response epsilon_z = eta_z / eta (sizes/estimators/velocity.py). The run's own bootstrap error of the
response (its calibration held fixed) is printed, scaled to the preset's 5,900 deg^2, for
comparison only: the preset's response prior is the whole calibration's spread over
independent draws and the floor the planted checks verify (data/make_response_prior.py).

``--bound``: the known-model likelihood estimator (``optimal``) instead, sqrt(1/<F> +
measured^2) from the galaxy model itself: the bound on this mock, and the default preset
before the learned estimator existed.

Prints the lines of desi-bgs-lsst-y1.toml that it makes; tests/test_survey.py checks that
the preset still holds them.
"""

import argparse
import math
import tempfile

import numpy as np

from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.mock import load_mock_params
from jaxdipole.sizes.estimators.optimal import effective_sigma_kappa

Z_EDGES = (0.1, 0.2, 0.3, 0.4, 0.5)
MEASURED = (0.027, 0.032, 0.032, 0.029)  # Ye et al. 2025, Table 2, sigma_kappa,measured
PRESET_AREA_DEG2 = 5900.0
LEARNED_AREA_DEG2 = 2000.0
LEARNED_SEED = 11


def preset_sigma_kappa(estimator: str = "optimal") -> np.ndarray:
    """The known-model estimator's sigma_kappa,effective ('optimal' or 'optimal-sigma-v')."""
    p = sel.model_arrays(load_mock_params())
    return np.asarray(
        effective_sigma_kappa(
            p,
            PLANCK18_PAPER,
            np.asarray(Z_EDGES),
            19.5,
            np.asarray(MEASURED),
            with_sigma_v=estimator == "optimal-sigma-v",
        )
    )


def total_sigma_kappa(scatter, response, measured=MEASURED) -> np.ndarray:
    """sigma_kappa,effective per bin with the measurement noise: sqrt(scatter^2 +
    measured^2) / abs(response). The measurement noise adds to kappa_hat before the response
    divides it out, so it is divided too (the preset, examples/headline_band.py)."""
    return np.sqrt(np.square(scatter) + np.square(measured)) / np.abs(response)


def learned_mock_run(seed: int, area_deg2: float, out, n_boot: int | None = None) -> dict:
    """kappa.json's content of `jaxdipole kappa` with the learned estimator on a draw of
    the built-in mock (r < 19.5) over ``area_deg2``, run through its library entry point as
    a survey would run it: its population fitted and its response measured from that
    catalogue alone. ``n_boot``: the response's bootstraps (None: the command's default)."""
    from jaxdipole.galaxies.mock import bgs_mock
    from jaxdipole.sizes.kappa_run import KappaConfig, run_kappa

    cat = bgs_mock(seed=seed, area_deg2=area_deg2)
    extra = {} if n_boot is None else {"n_boot": n_boot}
    config = KappaConfig(
        catalogue=f"built-in mock, seed {seed}, {area_deg2:g} deg^2",
        estimator="learned",
        z_edges=Z_EDGES,
        seed=seed,
        **extra,
    )
    return run_kappa(config, out, catalogue=cat)


def learned_kappa_noise(area_deg2=LEARNED_AREA_DEG2, seed=LEARNED_SEED, workdir=None):
    """(sigma_kappa_effective, response_error_frac at the preset's area, kappa.json's
    content) of the learned estimator on the built-in mock over ``area_deg2``; kappa.json's
    ``environment`` holds b_kappa / b and its slope (sizes/estimators/environment.py)."""
    out = workdir or tempfile.mkdtemp(prefix="make_kappa_noise_")
    summary = learned_mock_run(seed, area_deg2, out)
    bins = summary["bins"]
    eta = np.array([b["response"] for b in bins])
    scatter = np.array([b["scatter"] for b in bins])
    err = np.array([b["response_error"] for b in bins])
    sigma = total_sigma_kappa(scatter, eta)
    frac = err / np.abs(eta) * math.sqrt(area_deg2 / PRESET_AREA_DEG2)
    return sigma, frac, summary


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--bound", action="store_true", help="the known-model estimator instead")
    ap.add_argument("--area", type=float, default=LEARNED_AREA_DEG2)
    ap.add_argument("--seed", type=int, default=LEARNED_SEED)
    ap.add_argument("--workdir", default=None)
    a = ap.parse_args()
    if a.bound:
        print('kappa_estimator = "optimal"')
        print("sigma_kappa = [" + ", ".join(f"{s:.4f}" for s in preset_sigma_kappa()) + "]")
    else:
        sig, frac, s = learned_kappa_noise(a.area, a.seed, a.workdir)
        print('kappa_estimator = "learned"')
        print("sigma_kappa = [" + ", ".join(f"{x:.4f}" for x in sig) + "]")
        print(
            "# the run's bootstrap response error (calibration fixed), at 5,900 deg^2: "
            + ", ".join(f"{x:.4f}" for x in frac)
        )
        print("# responses " + ", ".join(f"{b['response']:.4f}" for b in s["bins"]))
        env = s["environment"]
        print("b_kappa_over_b = [" + ", ".join(f"{x:.4f}" for x in env["b_kappa_over_b"]) + "]")
        print(
            "db_kappa_over_b_dz = ["
            + ", ".join(f"{x:.4f}" for x in env["db_kappa_over_b_dz"])
            + "]"
        )
        print("# slope errors " + ", ".join(f"{x:.4f}" for x in env["db_kappa_over_b_dz_error"]))
        # epsilon_z = eta_z / eta, the estimator's response to the observed redshift over its
        # response to a magnification (sizes/estimators/velocity.py), from the same run
        eps = [b["redshift_response"] for b in s["bins"]]
        print("redshift_response = [" + ", ".join(f"{x:.3f}" for x in eps) + "]")
        print(
            "# its errors "
            + ", ".join(f"{b['redshift_response_error']:.3f}" for b in s["bins"])
            + "; eta_z "
            + ", ".join(f"{b['eta_z']:.3f}" for b in s["bins"])
        )
    print("sigma_kappa_measured = [" + ", ".join(f"{m}" for m in MEASURED) + "]")
