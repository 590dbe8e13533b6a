"""The paired design for a response check: the data response (the one-sided
de-magnification of the observed sample, sizes/calibration.py) against the two-sided
injection into the *same* galaxies, drawn past the flux limit, with one paired bootstrap.

Each galaxy of the deep catalogue gets its kappa_hat (the calibration held fixed) unlensed,
de-magnified by each step of the data method and magnified by +-kappa for the injection,
NaN wherever it is outside the selection. Both responses are then functions of which
galaxies are drawn, so one bootstrap over the deep galaxies resamples both together: the
scatter of their difference is the error of the difference, with the galaxies they share
counted once (two independent bootstraps combined in quadrature would count them twice).
"""

import numpy as np

from jaxdipole.sizes.calibration import _differences, extrapolate_to_zero
from jaxdipole.sizes.response import _bin_means, magnify, selected_mask


def _kappa_hats(deep, est, calib, z_edges, r_max, kappa):
    lensed = deep if kappa == 0 else magnify(deep, kappa)
    keep = selected_mask(lensed, z_edges, r_max)
    return np.where(keep, np.asarray(est.kappa_hat(lensed, calib), dtype=float), np.nan)


def paired_response(
    deep, est, calib, z_edges, steps, degree, r_max, kappa=0.02, n_boot=200, seed=1
):
    """Per bin: (the data response, the injected response, their difference's paired
    bootstrap error, the injected response's own bootstrap error)."""
    z_edges = np.asarray(z_edges, dtype=float)
    t0 = _kappa_hats(deep, est, calib, z_edges, r_max, 0.0)
    lensed = [_kappa_hats(deep, est, calib, z_edges, r_max, -k) for k in steps]
    plus = _kappa_hats(deep, est, calib, z_edges, r_max, kappa)
    minus = _kappa_hats(deep, est, calib, z_edges, r_max, -kappa)

    def both(idx):
        d, _, _ = _differences(t0, lensed, deep.z, z_edges, steps, idx)
        data = extrapolate_to_zero(steps, d, degree)
        z = deep.z[idx]
        truth = (_bin_means(plus[idx], z, z_edges)[0] - _bin_means(minus[idx], z, z_edges)[0]) / (
            2 * kappa
        )
        return data, truth

    data, truth = both(np.arange(len(deep)))
    rng = np.random.default_rng(seed)
    boot = np.array([both(rng.integers(0, len(deep), len(deep))) for _ in range(n_boot)])
    return (
        data,
        truth,
        np.std(boot[:, 0] - boot[:, 1], axis=0, ddof=1),
        np.std(boot[:, 1], axis=0, ddof=1),
    )
