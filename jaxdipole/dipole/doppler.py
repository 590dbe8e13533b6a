"""The coefficient of the Doppler convergence in kappa_hat: one law for the forecast's
signal and covariance and for the pair-by-pair expectation of a measurement.

A galaxy at comoving distance r with line-of-sight velocity V.n has the Doppler
convergence kappa_v = (1/(r calH) - 1) V.n (the paper's Eq. kappa_v; Bonvin 2008). Its
observed redshift moves by (1 + z) V.n as well, and a kappa estimator built on the
population at the observed redshift answers that with eta_z = d<kappa_hat>/dz_obs
(sizes/estimators/velocity.py), so

    kappa_hat / eta = -(1 - 1/(calH r) - epsilon_z (1 + z)) V.n,   epsilon_z = eta_z / eta

(docs/sizes.md, 'The response to a peculiar velocity'). The bracket is the coefficient;
epsilon_z (1 + z) is the redshift term, 0 for a response to a magnification alone.
"""

from __future__ import annotations


def doppler_coefficient(calh_h_mpc, r_mpc_h, z_term=0.0):
    """1 - 1/(calH r) - z_term (dimensionless; negative at low z), z_term = epsilon_z (1 + z)
    (module docstring); calH in h/Mpc, r in Mpc/h, any broadcastable arrays (NumPy or JAX)."""
    return 1.0 - 1.0 / (calh_h_mpc * r_mpc_h) - z_term
