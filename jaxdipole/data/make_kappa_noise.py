"""The preset's sigma_kappa: the likelihood ('optimal') kappa estimator's effective noise per
galaxy, sqrt(1/<F> + sigma_measured^2), from the built-in galaxy model (data/bgs_mock.toml)
for r < 19.5 in the preset's bins, with the paper's LSST Y1 measurement noise (its Table 2).

    python -m jaxdipole.data.make_kappa_noise

prints the lines of desi-bgs-lsst-y1.toml that it makes; tests/test_survey.py checks that
the preset still holds them.
"""

import numpy as np

from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.mock import load_mock_params
from jaxdipole.sizes.optimal import effective_sigma_kappa

Z_EDGES = (0.1, 0.2, 0.3, 0.4, 0.5)
MEASURED = (0.027, 0.032, 0.032, 0.029)  # Ye et al. 2025, Table 2, sigma_kappa,measured
ESTIMATOR = "optimal"


def preset_sigma_kappa(estimator: str = ESTIMATOR) -> np.ndarray:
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


if __name__ == "__main__":
    sig = preset_sigma_kappa()
    print(f'kappa_estimator = "{ESTIMATOR}"')
    print("sigma_kappa = [" + ", ".join(f"{s:.4f}" for s in sig) + "]")
    print("sigma_kappa_measured = [" + ", ".join(f"{m}" for m in MEASURED) + "]")
