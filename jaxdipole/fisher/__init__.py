"""Fisher forecasts on the growth rate: the clustering multipoles, Fisher matrices of the
dipole, the multipoles and both by autodiff, and vmap / sharded survey sweeps."""
