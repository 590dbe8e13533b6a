"""The Doppler magnification dipole xi_dip(d, z), paper Eq. (xi_dipole).

Substituting the paper's Eqs. (G) and (Pk_relation) into Eqs. (lambda) and (nu), every
factor of D, Omega_m and H0 cancels and (docs/physics.md section 1)

    xi_dip(d) = (1/(2 pi^2)) (1 - 1/(calH r)) f calH (b + 3f/5) I_nu(d),
    I_nu(d)   = int dk k P_m(k, z) j1(k d),

the standard linear-theory result (velocity v = i f calH delta k/k^2, Kaiser term for
Delta). The printed equations carry an extra (10/9)^2 from mixing a matter-era and a
primordial potential normalisation; it is not applied (N = 1, see docs/physics.md).
xi_dip < 0 for z < 0.5, where 1 - 1/(calH r) < 0.

With depth 'slab' (the default) the estimator counts only the pairs that fit in the bin's
radial extent, and its mean takes a share of the octupole (depth.py, docs/physics.md
section 9):

    xi_hat = xi_1 + xi_3 <mu L3 W> / <mu^2 W>,
    xi_3   = -(1/(2 pi^2)) (1 - 1/(calH r)) f calH (b I_b3 + f I_f3),

xi(d, mu) = xi_1 L1(mu) + xi_3 L3(mu); the minus is i^(l+1) of l = 3 against l = 1 in the
plane-wave expansion, and in linear theory I_b3 = 0, I_f3 = (2/5) int dk k P_m j3(kd).
"""

from __future__ import annotations

import numpy as np

from jaxdipole.dipole.depth import octupole_leakage
from jaxdipole.dipole.doppler import doppler_coefficient
from jaxdipole.dipole.kernels import ForecastIntegrals
from jaxdipole.survey import SurveyNumbers


def doppler_prefactor(integ: ForecastIntegrals, numbers: SurveyNumbers):
    """1 - 1/(calH r) - epsilon_z (1 + z) per bin (dimensionless; negative at low z).

    The first two terms are -kappa_v / V.n of the paper's Eq. (kappa_v); the last is the
    kappa estimator's response to the observed redshift, which a galaxy's velocity also
    moves: kappa_hat / eta = (1/(r calH) - 1 + epsilon_z (1 + z)) V.n
    (sizes/estimators/velocity.py; docs/physics.md section 1). ``numbers.doppler_z_term``
    holds epsilon_z (1 + z), zero unless the forecast's doppler_response is 'velocity'."""
    return doppler_coefficient(integ.calH_h_mpc, integ.r_mpc_h, numbers.doppler_z_term)


def xi_dipole(numbers: SurveyNumbers, integ: ForecastIntegrals):
    """xi_dip(d) per bin, shape [n_bins, n_d] (dimensionless), as the counted estimator
    measures it (with the octupole leakage for depth 'slab'). Linear in b.

    (b I_b + f I_f) with the integrals of kernels.py: in linear theory I_b = I_nu and
    I_f = (3/5) I_nu, the Kaiser factor b + 3f/5; with other spectra I_b carries P_dt and
    I_f P_tt, each damped once by the fingers of god (docs/physics.md section 6).
    """
    amp = doppler_prefactor(integ, numbers) * numbers.f * integ.calH_h_mpc
    b, f = numbers.b[:, None], numbers.f[:, None]
    if integ.sky == "full":
        # wide_angle.py; the coefficients hold the window. i_oct[:, 0] is nonzero only with
        # fingers of god: it takes the octupole's coefficient, which is its flat-sky leakage
        # in the flat limit (the damping itself is a plane-parallel model)
        xi = b * (integ.sky_b * integ.i_nu[:, 0] + integ.sky_f3 * integ.i_oct[:, 0]) + f * (
            integ.sky_f1 * integ.i_nu[:, 1] + integ.sky_f3 * integ.i_oct[:, 1]
        )
        return amp[:, None] * xi / (2.0 * np.pi**2)
    xi = b * integ.i_nu[:, 0] + f * integ.i_nu[:, 1]
    if integ.depth == "slab":
        x = integ.d_eff_mpc_h[None, :] / integ.depth_mpc_h[:, None]
        xi = xi - octupole_leakage(x) * (b * integ.i_oct[:, 0] + f * integ.i_oct[:, 1])
    return amp[:, None] * xi / (2.0 * np.pi**2)
