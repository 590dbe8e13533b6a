"""The size-noise stage: intrinsic size scatter, LSST Y1 GalSim stamps, size measurers
(jaxfit, HSM, galight), and the resumable run that writes sigma_kappa per bin."""
