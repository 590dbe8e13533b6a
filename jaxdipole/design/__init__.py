"""Survey design by gradients: optax over the magnitude limit (area from a fixed number of
spectra), the cell size and the redshift bin edges, checked against a vmap grid scan."""
