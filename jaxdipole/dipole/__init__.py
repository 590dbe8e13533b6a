"""The forecast stage: the preparation step, k-integrals, the dipole signal (paper Eq.
(xi_dipole)), its Gaussian covariance (Eqs. (cov)-(cov3)), S/N, reports and figures."""
