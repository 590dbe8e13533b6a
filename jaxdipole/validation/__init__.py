"""The simulation check: Gaussian boxes with cell or Poisson-galaxy noise, the dipole
estimator by FFT, exact lattice theory, and the resumable runner that compares them."""
