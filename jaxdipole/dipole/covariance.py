"""Gaussian covariance of the dipole estimator, paper Eqs. (cov)-(cov3).

With the two typos of the printed equations corrected (docs/physics.md section 2: Xi_1
carries f^2 calH^2, Xi_2 integrates k^2 P_m, not k^2 P_m^2), the terms are the flat-sky
Gaussian covariance of the l = 1 coefficient of the Delta-kappa cross-correlation,

    C(d, d') = (9/V) int d^3k/(2 pi)^3 j1(kd) j1(kd') < mu^2 [P_DD P_kk + |P_Dk|^2] >_mu,
    P_DD = (b + f mu^2)^2 P_m + 1/nbar,   P_kk = A^2 mu^2 P_m / k^2 + N_kappa,
    A = (1 - 1/(calH r)) f calH,

split into
    Xi_1 (cosmic variance)       = (9/V) A^2 (b^2/5 + 2bf/7 + f^2/9) (1/pi^2) int dk P_m^2 j1 j1
    Xi_2 (kappa noise x Delta)   = (9/(2 pi^2 V)) N_kappa (b^2/3 + 2bf/5 + f^2/7) int dk k^2 P_m j1 j1
    Xi_3 (kappa noise x shot)    = 3 N_kappa / (4 pi V nbar d^2 w) delta_dd'  [paper shells;
                                   d^2 w -> (d_hi^3 - d_lo^3)/3 for contiguous ones]
    Xi_4 (kappa signal x shot)   = (9/(2 pi^2 V)) A^2 / (5 nbar) int dk P_m j1 j1   [dropped by the paper]
in linear theory. With nonlinear spectra and fingers of god (spectra.py, fog.py) the mu
averages become k-dependent weights inside the integrals, still one coefficient per b^2,
bf and f^2 (kernels.py, docs/physics.md section 6). Xi_3 uses
int dk k^2 j1(kd) j1(kd') = pi/(2 d^2) delta_D(d - d') averaged over
separation shells of width w (w = l_p in the paper's convention, which reproduces its
Eq. (cov3)).

Kappa noise power N_kappa, the modelling choice of docs/physics.md section 2:
    'cell'   : sigma_kappa^2 l_p^3 (paper: one kappa measurement per grid cell)
    'galaxy' : sigma_kappa^2 / nbar_kappa (a field sampled by galaxies of density nbar_kappa)
They agree when nbar_kappa l_p^3 = 1.

With depth 'slab' (the default) every term is multiplied by the pair-count window factor
wbar(max(x, x')) / (wbar(x) wbar(x')), x = d / L (depth.py, docs/physics.md section 9):
exact for Xi_3, the aligned-pair approximation for the others. With a footprint (option
``footprint``) the same factor is built from the footprint's measured pair-count window K(d)
in place of wbar (sky/window.py, docs/physics.md section 13), except on Xi_1 by default
(footprint_xi1_window 'volume': its modes are coherent over the pairs an edge removes, so
the lost pairs do not raise it; checked on the light cone's lattice, section 13) and with
Xi_2's kept-shell correction added (footprint_window 'shells').
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole._pytree import pytree_dataclass
from jaxdipole.dipole.depth import covariance_window
from jaxdipole.dipole.kernels import ForecastIntegrals
from jaxdipole.dipole.quadrature import shell_measure
from jaxdipole.dipole.signal import doppler_prefactor
from jaxdipole.errors import ConfigError
from jaxdipole.survey import SurveyNumbers

NOISE_MODELS = ("cell", "galaxy")


@pytree_dataclass
class CovarianceTerms:
    """The terms of the covariance, each [n_bins, n_d, n_d] (dimensionless)."""

    xi1: jax.Array
    xi2: jax.Array
    xi3: jax.Array
    xi4: jax.Array

    def total(self, kappa_shot: bool = False):
        """Xi_1 + Xi_2 + Xi_3 (paper Eq. cov), plus Xi_4 if ``kappa_shot``."""
        total = self.xi1 + self.xi2 + self.xi3
        return total + self.xi4 if kappa_shot else total


def check_noise_model(noise: str) -> None:
    if noise not in NOISE_MODELS:
        raise ConfigError(f"noise model {noise!r}: must be one of {', '.join(NOISE_MODELS)}")


def kappa_noise_power(numbers: SurveyNumbers, noise: str):
    """N_kappa per bin in (Mpc/h)^3 for the noise model ``noise``."""
    check_noise_model(noise)
    if noise == "cell":
        return numbers.sigma_kappa**2 * numbers.l_p_mpc_h**3
    return numbers.sigma_kappa**2 / numbers.nbar_kappa_h3_mpc3


def covariance_terms(
    numbers: SurveyNumbers, integ: ForecastIntegrals, noise: str = "cell"
) -> CovarianceTerms:
    """Xi_1..Xi_4 per bin (module docstring; paper Eqs. cov1-cov3)."""
    b, f = numbers.b, numbers.f
    vol = integ.vol_per_deg2_mpc3_h3 * numbers.area_deg2
    amp2 = (doppler_prefactor(integ, numbers) * f * integ.calH_h_mpc) ** 2
    n_kappa = kappa_noise_power(numbers, noise)
    bcol = lambda x: x[:, None, None]  # noqa: E731

    def bf(i):  # b^2 i[:, 0] + b f i[:, 1] + f^2 i[:, 2], the mu-averages inside i (kernels.py)
        return bcol(b**2) * i[:, 0] + bcol(b * f) * i[:, 1] + bcol(f**2) * i[:, 2]

    xi1 = bcol(9.0 / (2 * np.pi**2 * vol) * amp2) * bf(integ.i_pp)
    xi2 = bcol(9.0 / (2 * np.pi**2 * vol) * n_kappa) * bf(integ.i_k2p)
    paper = integ.shell_width_mpc_h is None
    width = numbers.l_p_mpc_h if paper else integ.shell_width_mpc_h
    d = integ.d_mpc_h
    diag = 3.0 / (4.0 * np.pi * shell_measure(d, width, not paper))  # [n_d]
    xi3 = bcol(n_kappa / (vol * numbers.nbar_h3_mpc3)) * (diag[:, None] * np.eye(d.shape[0]))[None]
    xi4 = bcol(9.0 / (2 * np.pi**2 * vol) * amp2 / (5.0 * numbers.nbar_h3_mpc3)) * integ.i_p
    win = covariance_window(integ)
    if win is not None:
        xi2_inf = jnp.diagonal(xi2, axis1=-2, axis2=-1)
        xi2, xi3, xi4 = (win * t for t in (xi2, xi3, xi4))
        if integ.xi1_window == "aligned-pair":
            xi1 = win * xi1
        if integ.xi2_window_correction is not None:
            # the footprint's Xi_2 from each kappa object's kept shell (shell_window.py)
            scale = jnp.sqrt(xi2_inf[..., :, None] * xi2_inf[..., None, :])
            xi2 = xi2 + scale * integ.xi2_window_correction
    return CovarianceTerms(xi1=xi1, xi2=xi2, xi3=xi3, xi4=xi4)
